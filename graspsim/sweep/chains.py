"""Warm-start chains: the rule that makes a sweep's numbers independent of how it is scheduled.

A step that carries state from one call to the next (the robot step starts
each IK from the previous step's joint angles) declares ``chain_length`` L
and a ``start_chain()`` method that forgets that state. A scenario's steps
are cut into fixed chains of L consecutive steps, ``[0, L)``, ``[L, 2L)``, ...
(step k is in chain ``k // L``); ``start_chain()`` is called before the first
step of every chain and a chain's steps always run in order in one process.
Step k's numbers then depend on steps ``L * (k // L) .. k`` only, never on the
worker count, the executor, the chunking or a kill-and-resume history:
``graspsim run`` (one process) and ``graspsim sweep`` (any number of workers,
local or Ray, resumed any number of times) give the same numbers. A sweep
resumed in the middle of a chain recomputes the chain from its first step
(the rows already stored are not stored again). Steps without
``chain_length`` are stateless: chains of one step.

A step may also score a chain's steps together: given ``score_chain(points)``, it gets
the parameter values of every step of the chain (all of them, from its first step, also
when a resumed sweep stores only some) right after ``start_chain()``. The measure step
scores each chain of :data:`graspsim.sweep.measure_step.BATCH` steps with one
:func:`graspsim.grasp_quality_many` call; as the chain is fixed by the step indices, so
is every batch, and the numbers stay independent of scheduling.
"""

from __future__ import annotations

from graspsim.errors import ScenarioError


def chain_length(step) -> int:
    """The step's ``chain_length`` (1 when it declares none): steps per warm-start chain."""
    n = getattr(step, "chain_length", 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ScenarioError(f"{type(step).__name__}.chain_length must be an integer >= 1, got {n!r}")
    return n


def chain_start(k: int, length: int) -> int:
    """First step of the chain holding step ``k``."""
    return k - k % length


def start_chain(step, sweep=None, first: int = 0) -> None:
    """Tell ``step`` a new chain begins (it forgets any warm start); a no-op for stateless steps.

    sweep, first : the scenario's sweep and the chain's first step; a step with
    ``score_chain`` then gets the parameter values of the chain's steps (module docstring).
    """
    begin = getattr(step, "start_chain", None)
    if callable(begin):
        begin()
    score = getattr(step, "score_chain", None)
    if sweep is not None and callable(score):
        length = chain_length(step)
        if first % length:
            raise ValueError(f"step {first} does not start a chain of {length} steps")
        score([sweep.point(k) for k in range(first, min(first + length, len(sweep)))])
