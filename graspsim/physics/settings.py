"""Simulation settings of the physical check (one frozen dataclass, SI units).

The defaults are the ones documented in docs/physics.md: elliptic cones, stiff
contacts (penetration well under 1 mm at the forces of this hand), a 0.5 ms
timestep, gravity off (the measure ignores it), force-optimal fingers (torque
motors driven by :mod:`graspsim.physics.controller`; ``controller="servo"`` gives the
naive position-servo hand), the strict hold test.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from graspsim.errors import InvalidInputError


#: the finger controllers of the physical check (see graspsim.physics.controller)
CONTROLLERS = ("force", "servo")


@dataclass(frozen=True)
class SimSettings:
    """How the grasp is simulated.

    timestep : [s]. gravity : apply world gravity (-9.81 m/s^2 along world z) or not.
    impratio, noslip_iterations : MuJoCo solver options (see docs/physics.md).
    solref, solimp : contact softness, MuJoCo's (timeconst [s], dampratio) and
        (dmin, dmax, width [m], midpoint, power).
    density : [kg/m^3] of the object (mass and inertia from the mesh).
    controller : "force" (torque motors; at every control step the contact forces that
        resist the known disturbance with the largest friction margin, see
        graspsim.physics.controller) or "servo" (each finger joint a position servo).
    control_edges : facets of the controller's friction pyramids (inscribed in the cone).
    control_every : physics steps per control update (zero-order hold in between); the
        default 2 is a 1 kHz controller at the 0.5 ms timestep.
    object_damping : (N s/m, N m s/rad), force controller only: the fingers also resist
        ``-c_v v - c_w omega`` from the object's MEASURED velocity (stops the drift a pure
        torque-controlled grasp allows; a sensing assumption, stated in the outputs).
    damp_push : the whole damper acts during the pushes too (default: during the settle only, so
        that it cannot slow down a slip the hold test must see).
    push_damping : (N s/m, N m s/rad), force controller, without ``damp_push``: the damper the
        fingers realise during the pushes. Default: the settle's rotational part only (no linear
        part, so the hold time and a sliding slip are as without it). Without it the torque-
        controlled hand leaves a neutral mode in which object and fingers turn together: on a
        thin plate pinched along a line (the boomerang) a push well within the friction and
        torque capacity turned the object by 0.01 rad, by an amount that changed with the
        timestep and the ramp; with it, 0.0002-0.0005 rad (docs/plan.md).
    kp : [N m/rad] position-servo stiffness of every finger joint; kv : [N m s/rad].
    squeeze : servo only: set point of finger i is offset so that, at the IK pose, its
        joints ask for ``squeeze * J_i^T(-F_i n_i)``: ``squeeze = 1`` presses with F_i.
    settle_s : [s] settle time before the push; ramp_s, hold_s : [s] the push rises
        linearly over ``ramp_s`` then stays for ``hold_s``.
    slip_distance : [m] and slip_angle : [rad]: thresholds of the hold test.
    resolution : the breaking-push search holds each push at least long enough that a
        push exceeding what the grasp resists by ``resolution x`` the reference would move
        the object (free, against the object damper) by ``4 x slip_distance``: a light
        grasp of a heavy object is not "held" by inertia alone. 0 keeps ``hold_s``.
    max_hold_s : [s] upper limit of that hold.
    hold_test : "strict" (held when the object's motion relative to the palm, from the
        settled state, stays under the thresholds at EVERY sampled step of ramp and hold)
        or "hold" (the old, lenient test: motion during the hold under the thresholds and
        the final displacement under 10 x them; lets a slip-and-regrip in the ramp pass).
    trace_every : physics steps between samples of the motion trace.
    bound_tol : relative; the joint-torque bound "binds" (is the reference of the check)
        when the torque-bounded LP gives less than ``(1 - bound_tol) M``.
    collision : "auto" (hull for convex meshes, else surface), "hull" (MuJoCo collides
        the mesh's convex hull), "patches" (one small convex patch of the true
        surface around each contact) or "surface" (fingertips on exact convex pieces of
        the mesh, links and palm on its convex decomposition; see
        graspsim.physics.scene.add_free_object and docs/collision.md).
    patch_radius : [m] radius of the surface patch around each contact.
    """

    timestep: float = 0.0005
    gravity: bool = False
    impratio: float = 10.0
    noslip_iterations: int = 20
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.99, 0.999, 0.0005, 0.5, 2.0)
    density: float = 500.0
    controller: str = "force"
    control_edges: int = 32
    control_every: int = 2
    object_damping: tuple[float, float] = (5.0, 0.05)
    damp_push: bool = False
    push_damping: tuple[float, float] = (0.0, 0.05)
    kp: float = 50.0
    kv: float = 0.5
    squeeze: float = 1.0
    settle_s: float = 0.3
    ramp_s: float = 0.1
    hold_s: float = 0.3
    slip_distance: float = 0.0005
    slip_angle: float = 0.01
    hold_test: str = "strict"
    resolution: float = 0.05
    max_hold_s: float = 2.0
    trace_every: int = 1
    bound_tol: float = 0.01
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
        for name in ("control_edges", "control_every", "trace_every"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v >= 1):
                raise InvalidInputError(f"SimSettings.{name} must be an integer >= 1, got {v!r}")
        if self.control_edges < 3:
            raise InvalidInputError(f"SimSettings.control_edges must be >= 3, got {self.control_edges!r}")
        if self.controller not in CONTROLLERS:
            raise InvalidInputError(f"SimSettings.controller must be one of {CONTROLLERS}, got {self.controller!r}")
        if self.hold_test not in ("strict", "hold"):
            raise InvalidInputError(f"SimSettings.hold_test must be 'strict' or 'hold', got {self.hold_test!r}")
        for name in ("object_damping", "push_damping"):
            value = getattr(self, name)
            damp = tuple(value) if isinstance(value, (tuple, list)) else ()
            if len(damp) != 2 or not all(isinstance(v, (int, float)) and v >= 0 for v in damp):
                raise InvalidInputError(
                    f"SimSettings.{name} must be two numbers >= 0 (N s/m, N m s/rad), got {value!r}")
        if not (isinstance(self.resolution, (int, float)) and 0 <= self.resolution < 1):
            raise InvalidInputError(f"SimSettings.resolution must be in [0, 1), got {self.resolution!r}")
        if not (isinstance(self.max_hold_s, (int, float)) and self.max_hold_s >= self.hold_s):
            raise InvalidInputError(
                f"SimSettings.max_hold_s must be a number >= hold_s ({self.hold_s}), got {self.max_hold_s!r}")
        if not (isinstance(self.bound_tol, (int, float)) and 0 <= self.bound_tol < 1):
            raise InvalidInputError(f"SimSettings.bound_tol must be in [0, 1), got {self.bound_tol!r}")
        if self.collision not in ("auto", "hull", "patches", "surface"):
            raise InvalidInputError(
                f"SimSettings.collision must be 'auto', 'hull', 'patches' or 'surface', got {self.collision!r}"
            )

    def during_push(self) -> tuple[float, float]:
        """(N s/m, N m s/rad): the fingers' damper on the object during the pushes."""
        return tuple(float(v) for v in (self.object_damping if self.damp_push else self.push_damping))

    def with_(self, **changes) -> "SimSettings":
        """A copy with ``changes`` applied (validated again)."""
        return replace(self, **changes)
