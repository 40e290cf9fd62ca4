"""Simulation settings of the physical check (one frozen dataclass, SI units).

The defaults are the ones documented in docs/physics.md: elliptic cones, stiff
contacts (penetration well under 1 mm at the forces of this hand), a 0.5 ms
timestep, gravity off (the measure ignores it), position-servo fingers whose
torque is clipped at the joint's torque limit.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from graspsim.errors import InvalidInputError


@dataclass(frozen=True)
class SimSettings:
    """How the grasp is simulated.

    timestep : [s]. gravity : apply world gravity (-9.81 m/s^2 along world z) or not.
    impratio, noslip_iterations : MuJoCo solver options (see docs/physics.md).
    solref, solimp : contact softness, MuJoCo's (timeconst [s], dampratio) and
        (dmin, dmax, width [m], midpoint, power).
    density : [kg/m^3] of the object (mass and inertia from the mesh).
    kp : [N m/rad] position-servo stiffness of every finger joint; kv : [N m s/rad].
    squeeze : set point of finger i is offset so that, at the IK pose, its joints
        ask for ``squeeze * J_i^T(-F_i n_i)``: ``squeeze = 1`` presses with F_i.
    settle_s : [s] settle time before the push; ramp_s, hold_s : [s] the push rises
        linearly over ``ramp_s`` then stays for ``hold_s``.
    slip_distance : [m] and slip_angle : [rad]: the push slipped when, during the hold,
        the object moved (relative to the palm) by more than these, or when its total
        displacement exceeds ``10 x`` them.
    collision : "auto" (hull for convex meshes, else patches), "hull" (MuJoCo collides
        the mesh's convex hull) or "patches" (one small convex patch of the true
        surface around each contact, see graspsim.physics.scene).
    patch_radius : [m] radius of the surface patch around each contact.
    """

    timestep: float = 0.0005
    gravity: bool = False
    impratio: float = 10.0
    noslip_iterations: int = 20
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.0005, 0.5, 2.0)
    density: float = 500.0
    kp: float = 50.0
    kv: float = 0.5
    squeeze: float = 1.0
    settle_s: float = 0.3
    ramp_s: float = 0.1
    hold_s: float = 0.3
    slip_distance: float = 0.0005
    slip_angle: float = 0.01
    collision: str = "auto"
    patch_radius: float = 0.008
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        positive = ("timestep", "density", "kp", "hold_s", "slip_distance", "slip_angle", "patch_radius")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0):
                raise InvalidInputError(f"SimSettings.{name} must be a positive number, got {v!r}")
        for name in ("kv", "settle_s", "ramp_s", "squeeze"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise InvalidInputError(f"SimSettings.{name} must be a number >= 0, got {v!r}")
        if self.collision not in ("auto", "hull", "patches"):
            raise InvalidInputError(
                f"SimSettings.collision must be 'auto', 'hull' or 'patches', got {self.collision!r}"
            )

    def with_(self, **changes) -> "SimSettings":
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)
