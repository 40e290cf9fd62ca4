"""What a sweep step hands the recorder: the ``last_state()`` dictionary, checked and normalised.

A step that wants its steps drawn defines ``last_state() -> dict`` (or a
``last_state`` attribute holding the dict), valid right after its last call.
Keys (all optional; docs/recording.md has the table):

- ``ows`` : ``graspsim.ObjectWrenchSpace`` of the object (object frame).
- ``contacts`` : sequence of ``graspsim.Contact`` (object frame).
- ``quality`` : ``graspsim.Quality`` of those contacts, or None.
- ``edges`` : friction-pyramid edges used (default: the scenario's).
- ``resistibility`` : a ready ``graspsim.Resistibility`` (else the recorder computes it).
- ``model``, ``data`` : the posed ``mujoco.MjModel`` / ``mujoco.MjData`` of the arm and hand.
- ``object_pose`` : ``(R (3, 3), t (3,))`` object -> world [m] (default identity).
- ``forces`` : (n,) float [N] each finger's max force F_i (default: the contacts' ``max_force``).
- ``residuals`` : (n,) float [m] IK tip residuals.
- ``skip_geoms`` : geom names not drawn as robot (default ``("object",)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from graspsim.errors import InvalidInputError

KEYS = ("ows", "contacts", "quality", "edges", "resistibility", "model", "data", "object_pose",
        "forces", "residuals", "skip_geoms")


@dataclass(frozen=True)
class StepState:
    """The normalised ``last_state()`` of one step (see the module docstring for each field)."""

    ows: object = None
    contacts: tuple = ()
    quality: object = None
    edges: int | None = None
    resistibility: object = None
    model: object = None
    data: object = None
    object_pose: tuple[np.ndarray, np.ndarray] | None = None
    forces: np.ndarray | None = None
    residuals: np.ndarray | None = None
    skip_geoms: tuple[str, ...] = ("object",)


def step_state(step) -> Mapping | None:
    """The raw ``last_state`` of ``step`` (method or attribute), or None when it has none."""
    state = getattr(step, "last_state", None)
    if callable(state):
        state = state()
    return state


def normalise_state(extra: Mapping | None) -> StepState | None:
    """Check the keys and shapes of a ``last_state()`` dict; None stays None."""
    if extra is None:
        return None
    if not isinstance(extra, Mapping):
        raise InvalidInputError(f"a step's last_state() must be a dict, got {type(extra).__name__}")
    unknown = sorted(set(extra) - set(KEYS))
    if unknown:
        raise InvalidInputError(f"last_state(): unknown key(s) {unknown}; accepted: {', '.join(KEYS)}")
    kw = {k: extra[k] for k in KEYS if extra.get(k) is not None}
    kw["contacts"] = tuple(extra.get("contacts") or ())
    if "object_pose" in kw:
        R, t = kw["object_pose"]
        R, t = np.asarray(R, float), np.asarray(t, float)
        if R.shape != (3, 3) or t.shape != (3,):
            raise InvalidInputError(
                f"last_state(): object_pose must be (R (3, 3), t (3,)), got shapes {R.shape}, {t.shape}")
        kw["object_pose"] = (R, t)
    for k in ("forces", "residuals"):
        if k in kw:
            kw[k] = np.atleast_1d(np.asarray(kw[k], float))
    if "skip_geoms" in kw:
        kw["skip_geoms"] = tuple(kw["skip_geoms"])
    if ("model" in kw) != ("data" in kw):
        raise InvalidInputError("last_state(): give both 'model' and 'data' (the posed MuJoCo scene) or neither")
    return StepState(**kw)


@dataclass(frozen=True)
class PosedGeoms:
    """Stands in for ``model`` in a state handed to a child process (:mod:`graspsim.record.recorder`):
    the robot's drawable geoms (:func:`graspsim.record.robot_geoms.robot_geoms`), sent with the
    first step only (None after it: the writer keeps them)."""

    geoms: list | None


@dataclass(frozen=True)
class GeomPoses:
    """Stands in for ``data`` beside :class:`PosedGeoms`: the geoms' world poses at this step."""

    translations: np.ndarray  # (n, 3) [m]
    rotations: np.ndarray     # (n, 3, 3)
