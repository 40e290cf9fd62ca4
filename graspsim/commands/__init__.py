"""Sub-commands of the ``graspsim`` CLI, one module each (see :mod:`graspsim.cli`)."""
