"""Recordings for the rerun viewer: the resistibility map, the fatal spot, contacts and the robot, per step.

The only package importing rerun. Pipeline: a sweep step hands its ``last_state()``
(:mod:`graspsim.record.state`) to a :class:`Recorder` (``begin`` / ``log_step`` / ``end``),
which writes a ``.rrd`` file headless and a PNG of the coloured object
(:mod:`graspsim.record.png`), and streams live where asked (:mod:`graspsim.record.live`:
``--spawn``, ``--connect``, ``--serve``). :mod:`graspsim.record.viewer` finds recordings and
opens them, and refuses to start a viewer that cannot open a window.
See docs/recording.md.
"""

from graspsim.record.recorder import Recorder, RecordingError, background_available, timeline_name
from graspsim.record.single import record_grasp
from graspsim.record.state import StepState, normalise_state, step_state
from graspsim.record.viewer import resolve_recordings, rerun_executable, spawn_viewer

__all__ = [
    "Recorder", "RecordingError", "StepState", "background_available", "normalise_state", "record_grasp", "rerun_executable", "resolve_recordings",
    "spawn_viewer", "step_state", "timeline_name",
]
