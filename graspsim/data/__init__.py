"""Built-in data of an installed wheel: ``scenarios/``, ``assets/objects/`` and ``models/``.

In a wheel this package holds copies of the repository's top-level folders of those
names (``setup.py`` maps them in at build time); in a source checkout it is empty and
the checkout's folders are used. Look data up through :mod:`graspsim.resources`, never here.
"""
