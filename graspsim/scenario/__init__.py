"""Scenario files: one TOML file describes one sweep (object, measure settings, contacts, sweep, plot).

The format is documented in docs/scenarios.md; :func:`load_scenario` reads and
validates a file into a frozen :class:`Scenario`.
"""

from graspsim.scenario.loader import RESERVED_SECTIONS, load_scenario, parse_scenario, register_section
from graspsim.scenario.schema import (
    SCHEMA_VERSION,
    ContactSpec,
    MeasureSpec,
    ObjectSpec,
    PathSpec,
    PlotSpec,
    Scenario,
    SweepParameter,
    SweepSpec,
)

__all__ = [
    "RESERVED_SECTIONS",
    "SCHEMA_VERSION",
    "ContactSpec",
    "MeasureSpec",
    "ObjectSpec",
    "PathSpec",
    "PlotSpec",
    "Scenario",
    "SweepParameter",
    "SweepSpec",
    "load_scenario",
    "parse_scenario",
    "register_section",
]

# Readers of the [robot], [palm] and [grasp] sections register themselves on import.
from graspsim.scenario import robot_sections as _robot_sections  # noqa: E402,F401
