"""The four built-in objects of the paper (section 4.2) as implicit solids, in metres.

Each model is a :class:`Model`: a signed distance function of ``(n, 3)`` points
[m] and a box that contains the solid. Frames: the object rests on z = 0 where
it has a natural base (rook, lion), the dolphin and the boomerang are centred;
x is the object's long axis (dolphin and lion face +x).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from . import sdf as S


@dataclass(frozen=True)
class Model:
    """An implicit solid: ``sdf`` (n, 3) -> (n,) [m], inside the box ``lower``..``upper`` (3,) [m]."""

    name: str
    sdf: Callable[[np.ndarray], np.ndarray]
    lower: tuple[float, float, float]
    upper: tuple[float, float, float]
    step_fine: float  # marching cubes grid spacing [m] (model units) before decimation to the fine budget
    step_coarse: float  # grid spacing [m] (model units) before decimation to the coarse budget
    scale: float = 1.0  # the solid is built in model units and scaled by this into metres

    def distance(self, p: np.ndarray) -> np.ndarray:
        """Signed distance [m] of world points ``p`` (n, 3) [m] to the scaled solid."""
        return self.sdf(p / self.scale) * self.scale


def _frame(x_axis, thin_axis) -> np.ndarray:
    """(3, 3) rotation whose columns are local x (along ``x_axis``), y, z (along ``thin_axis``)."""
    x = np.asarray(x_axis, float)
    x /= np.linalg.norm(x)
    z = np.asarray(thin_axis, float)
    z = z - (z @ x) * x
    z /= np.linalg.norm(z)
    return np.column_stack([x, np.cross(z, x), z])


def _bezier(p0, p1, p2, n: int) -> np.ndarray:
    """(n, 2) points of the quadratic Bezier curve p0-p1-p2."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    p0, p1, p2 = (np.asarray(p, float) for p in (p0, p1, p2))
    return (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2


# ---------------------------------------------------------------- dolphin

_DORSAL = np.array([(0.016, 0.010), (0.004, 0.028), (-0.010, 0.041), (-0.021, 0.047),
                    (-0.019, 0.040), (-0.016, 0.028), (-0.020, 0.010)])
_FLUKE_HALF = [(-0.076, 0.0), (-0.086, 0.012), (-0.097, 0.027), (-0.106, 0.034),
               (-0.109, 0.029), (-0.104, 0.015), (-0.100, 0.004)]
_FLUKE = np.array(_FLUKE_HALF + [(-0.097, 0.0)] + [(x, -y) for x, y in reversed(_FLUKE_HALF[1:])])
# body of revolution about a slightly arched spine: radius [m] and spine height [m] at stations x [m]
_BODY_X = np.array([-0.096, -0.085, -0.070, -0.045, -0.015, 0.015, 0.040, 0.060, 0.074])
_BODY_R = PchipInterpolator(_BODY_X, [0.0, 0.0036, 0.0066, 0.0120, 0.0190, 0.0210, 0.0180, 0.0120, 0.0])
_BODY_Z = PchipInterpolator(_BODY_X, [0.004, 0.004, 0.004, 0.002, 0.0, 0.0, 0.0, -0.002, -0.003])


def _dolphin_body(p: np.ndarray) -> np.ndarray:
    x = np.clip(p[:, 0], _BODY_X[0], _BODY_X[-1])
    r = np.where((p[:, 0] < _BODY_X[0]) | (p[:, 0] > _BODY_X[-1]), -0.01, _BODY_R(x))
    return np.hypot(p[:, 1], p[:, 2] - _BODY_Z(x)) - r


def _dolphin(p: np.ndarray) -> np.ndarray:
    body = _dolphin_body(p)
    melon = S.ellipsoid(p, (0.060, 0, 0.003), (0.022, 0.0125, 0.0135))
    beak = S.capsule(p, (0.072, 0, -0.005), (0.094, 0, -0.006), 0.0062, 0.0042)
    dorsal = S.extrude(S.polygon2d(p[:, [0, 2]], _DORSAL), p[:, 1], 0.0022, 0.0016)
    fluke = S.extrude(S.polygon2d(p[:, :2], _FLUKE), p[:, 2] - 0.004, 0.0020, 0.0014)
    flippers = [
        S.ellipsoid(p, (0.030, s * 0.020, -0.014), (0.017, 0.0075, 0.0024),
                    _frame((-0.65, s * 0.45, -0.55), (0.25, s * 0.6, -0.55)))
        for s in (1.0, -1.0)
    ]
    d = S.union([body, melon], 0.008)
    d = S.smooth_union(d, beak, 0.004)
    d = S.smooth_union(d, dorsal, 0.005)
    d = S.smooth_union(d, fluke, 0.004)
    return S.union([d, *flippers], 0.004)


# ---------------------------------------------------------------- lion

_TAIL = np.array([(-0.050, 0, 0.066), (-0.066, 0, 0.062), (-0.078, 0, 0.048), (-0.082, 0, 0.033),
                  (-0.088, 0, 0.024), (-0.096, 0, 0.026)])
_TAIL_R = np.array([0.0042, 0.0036, 0.0032, 0.0030, 0.0028, 0.0028])


def _lion(p: np.ndarray) -> np.ndarray:
    torso = S.ellipsoid(p, (-0.008, 0, 0.060), (0.050, 0.020, 0.019))
    chest = S.ellipsoid(p, (0.030, 0, 0.062), (0.025, 0.023, 0.025))
    parts = [torso, chest]
    for x, thigh in ((0.030, (0.014, 0.010, 0.020)), (-0.040, (0.019, 0.010, 0.020))):
        for s in (1.0, -1.0):
            parts.append(S.ellipsoid(p, (x, s * 0.0125, 0.050), thigh))
            parts.append(S.capsule(p, (x, s * 0.0135, 0.048), (x + 0.002, s * 0.0135, 0.010), 0.0080, 0.0062))
            parts.append(S.ellipsoid(p, (x + 0.006, s * 0.0135, 0.0055), (0.0105, 0.0072, 0.0055)))
    body = S.union(parts, 0.006)
    # mane: a thick ruff around head and neck, scalloped by a ring of lumps
    mane = S.ellipsoid(p, (0.052, 0, 0.084), (0.022, 0.030, 0.031))
    lumps = [
        S.sphere(p, (0.050, 0.030 * np.cos(a), 0.084 + 0.031 * np.sin(a)), 0.0085)
        for a in np.arange(14) * (2 * np.pi / 14)
    ]
    mane = S.union([mane, *lumps], 0.004)
    head = S.ellipsoid(p, (0.068, 0, 0.086), (0.016, 0.0145, 0.016))
    muzzle = S.ellipsoid(p, (0.083, 0, 0.079), (0.0095, 0.0105, 0.0085))
    nose = S.sphere(p, (0.0915, 0, 0.0825), 0.0032)
    ears = [S.sphere(p, (0.064, s * 0.016, 0.103), 0.0045) for s in (1.0, -1.0)]
    face = S.union([head, muzzle, nose, *ears], 0.004)
    tail = S.tube(p, _TAIL, _TAIL_R)
    tuft = S.ellipsoid(p, (-0.100, 0, 0.028), (0.0075, 0.0055, 0.0060))
    d = S.smooth_union(body, mane, 0.008)
    d = S.smooth_union(d, face, 0.004)
    return S.union([d, tail, tuft], 0.004)


# ---------------------------------------------------------------- rook

_PROFILE = [(0.0250, 0.0000), (0.0250, 0.0050), (0.0232, 0.0068), (0.0238, 0.0095),
            (0.0212, 0.0125), (0.0180, 0.0150), (0.0160, 0.0200), (0.0138, 0.0450),
            (0.0138, 0.0545), (0.0172, 0.0575), (0.0172, 0.0610), (0.0148, 0.0635),
            (0.0158, 0.0680), (0.0192, 0.0750), (0.0192, 0.0900)]
_ROOK_POLY = np.array(_PROFILE + [(-r, z) for r, z in reversed(_PROFILE)])


def _rook(p: np.ndarray) -> np.ndarray:
    r = np.hypot(p[:, 0], p[:, 1])
    solid = S.polygon2d(np.column_stack([r, p[:, 2]]), _ROOK_POLY)
    # cup in the top, then six crenel slots through the rim
    cup = S.capsule(p, (0, 0, 0.0845), (0, 0, 0.12), 0.0132)
    solid = S.subtract(solid, cup)
    for k in range(6):
        a = k * np.pi / 3 + np.pi / 6
        slot = S.box(p, (0.020 * np.cos(a), 0.020 * np.sin(a), 0.0905), (0.012, 0.0034, 0.0065), S.rot_z(a))
        solid = S.subtract(solid, slot)
    return solid


# ---------------------------------------------------------------- boomerang

_ARM = _bezier((0.0, 0.038), (0.026, 0.034), (0.074, -0.028), 14)
_CENTRE = np.vstack([_ARM[::-1] * (-1, 1), _ARM[1:]])
_HALF_WIDTH = np.interp(np.abs(np.linspace(-1, 1, len(_CENTRE))), [0, 1], [0.0145, 0.0105])


def _boomerang(p: np.ndarray) -> np.ndarray:
    flat = np.column_stack([p[:, 0], p[:, 1], np.zeros(len(p))])
    centre3 = np.column_stack([_CENTRE, np.zeros(len(_CENTRE))])
    planform = S.tube(flat, centre3, _HALF_WIDTH)
    return S.extrude(planform, p[:, 2], 0.0045, 0.0032)


MODELS: dict[str, Model] = {
    "dolphin": Model("dolphin", _dolphin, (-0.115, -0.045, -0.032), (0.100, 0.045, 0.052), 0.0014, 0.0026, 0.8),
    "rook": Model("rook", _rook, (-0.027, -0.027, -0.002), (0.027, 0.027, 0.092), 0.0011, 0.0016),
    "boomerang": Model("boomerang", _boomerang, (-0.09, -0.042, -0.006), (0.09, 0.054, 0.006), 0.0011, 0.0016),
    "lion": Model("lion", _lion, (-0.112, -0.045, -0.001), (0.098, 0.045, 0.130), 0.0017, 0.0026, 0.8),
}
