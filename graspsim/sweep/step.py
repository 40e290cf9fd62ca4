"""What one sweep step computes: the :class:`Step` protocol and the registry choosing a step for a scenario.

A sweep calls its step once per point of the parameter grid with the
parameter values (``{"offset": 0.002}``) and writes the returned mapping as
one CSV row. Each kind of step registers itself with :func:`register_step` from
the module that implements it (this module imports none of them): the planar /
mesh grasp measure (:mod:`graspsim.sweep.measure_step`, kind ``measure``) and the
robot grasp (:mod:`graspsim.sweep.robot_step`, kind ``robot``), both imported by
:mod:`graspsim.sweep`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol, runtime_checkable

from graspsim.errors import ScenarioError
from graspsim.scenario.schema import Scenario

Value = float | int | bool | str | None


@runtime_checkable
class Step(Protocol):
    """One step of a sweep.

    columns : the result columns in order (the runner adds ``step`` and the
        sweep parameters in front); a row may leave a column out (written empty).
    units : column -> unit string for plot axes (``"N"``, ``"m"``, ``"ms"``, ``""``).
    ``step(params)`` : parameter name -> value for this step; returns column -> value.
    """

    columns: tuple[str, ...]
    units: Mapping[str, str]

    def __call__(self, params: Mapping[str, float]) -> Mapping[str, Value]: ...


#: ``factory(scenario) -> Step | None``; None means "this scenario is not mine".
StepFactory = Callable[[Scenario], "Step | None"]
_FACTORIES: list[tuple[str, StepFactory]] = []


def register_step(kind: str, factory: StepFactory) -> None:
    """Add a step factory; factories registered later are asked first. Re-registering ``kind`` replaces it."""
    _FACTORIES[:] = [(k, f) for k, f in _FACTORIES if k != kind]
    _FACTORIES.append((kind, factory))


def registered_steps() -> tuple[str, ...]:
    """Kinds of step known, in the order they are asked."""
    return tuple(k for k, _ in reversed(_FACTORIES))


def make_step(scenario: Scenario) -> tuple[str, Step]:
    """The (kind, step) for ``scenario``: the first registered factory that accepts it."""
    for kind, factory in reversed(_FACTORIES):
        step = factory(scenario)
        if step is not None:
            return kind, step
    raise ScenarioError(
        f"{scenario.source or scenario.name}: no step kind handles this scenario; known kinds: "
        f"{', '.join(registered_steps())}"
    )

