"""The breaking push: bisection on k of a push k * M at the fatal spot.

Two probes first (``0.9 M`` and ``1.1 M``, the ones the report counts), then the
bracket is widened (halving k, or raising it by 25 %) until one push holds and one slips,
then bisected down to ``tol`` in k. Assumes that a push that slips at k slips at
every larger k; each probe is recorded, and a held push above a slipped one is
flagged (``monotone = False``). Every probe is held for :func:`resolving_hold`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.physics.harness import PushOutcome, Settled, push
from graspsim.physics.scene import SimScene
from graspsim.physics.settings import SimSettings


@dataclass(frozen=True)
class BreakingPush:
    """Result of the search.

    measure : [N] the M used as unit. k_hold : largest k that held (0 if none);
    k_slip : smallest k that slipped (inf if none up to ``k_max``). force : [N]
    breaking push estimate ``(k_hold + k_slip) / 2 * M`` (k_hold * M when nothing
    slipped, 0 when nothing held). ratio : force / M. held_09, slipped_11 : the two
    probes. monotone : no probe held above one that slipped. probes : (k, outcome).
    hold_s : [s] how long each probe was held.
    """

    measure: float
    k_hold: float
    k_slip: float
    force: float
    ratio: float
    held_09: bool
    slipped_11: bool
    monotone: bool
    probes: tuple[tuple[float, PushOutcome], ...]
    hold_s: float = float("nan")


def resolving_hold(mass: float, unit: float, settings: SimSettings) -> float:
    """Hold time [s] of a probe: at least ``settings.hold_s``, and long enough that an
    unbalanced force ``settings.resolution x unit`` [N] on the free object of ``mass`` [kg]
    (slowed by the force controller's linear object damper) moves it by
    ``4 x slip_distance``; at most ``settings.max_hold_s``."""
    if settings.resolution <= 0 or unit <= 0 or mass <= 0:
        return settings.hold_s
    df = settings.resolution * unit
    c = settings.during_push()[0] if settings.controller == "force" else 0.0
    target = 4.0 * settings.slip_distance

    def moved(t: float) -> float:
        if c <= 0:
            return 0.5 * df / mass * t * t
        tau = mass / c
        return df / c * (t - tau * (1.0 - np.exp(-t / tau)))

    lo, hi = 0.0, settings.max_hold_s
    if moved(hi) < target:
        return settings.max_hold_s
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if moved(mid) < target else (lo, mid)
    return float(min(max(settings.hold_s, hi), settings.max_hold_s))


class _Decided(Exception):
    """Raised inside :func:`breaking_push` once its ``decide`` question is answered."""


def breaking_push(scene: SimScene, settled: Settled, point, direction, measure: float,
                  settings: SimSettings, *, tol: float = 0.02, k_min: float = 0.05,
                  k_max: float = 8.0, decide: float | None = None) -> BreakingPush:
    """Search the breaking push at ``point`` along ``direction`` (object frame) in units
    of ``measure`` [N] > 0.

    decide : only answer whether the estimate (``ratio``) is at least ``decide``: each probe
    stops at its first sample over the strict test's thresholds (same verdicts), and the
    search stops as soon as its answer is settled (:func:`_settled`). ``ratio >= decide`` of
    the returned search is exactly the full search's answer; its other figures are the
    bracket at the stop.
    """
    probes: dict[float, PushOutcome] = {}
    hold = resolving_hold(float(scene.info.get("mass", 0.0)), float(measure), settings)
    settings = settings.with_(hold_s=hold)

    def probe(k: float) -> bool:
        if k not in probes:
            probes[k] = push(scene, settled, point, direction, k * measure, settings, stop_early=decide is not None)
            if decide is not None and _settled(probes, decide) is not None:
                raise _Decided
        return probes[k].held

    try:
        return _search(probe, probes, measure, hold, tol, k_min, k_max)
    except _Decided:
        held = [k for k, o in probes.items() if o.held]
        slipped = [k for k, o in probes.items() if not o.held]
        lo, hi = max(held, default=0.0), min(slipped, default=float("inf"))
        ratio = lo if hi == float("inf") else (0.0 if lo == 0.0 else 0.5 * (lo + hi))
        return BreakingPush(
            measure=float(measure), k_hold=float(lo), k_slip=float(hi), force=ratio * measure, ratio=ratio,
            held_09=bool(probes[0.9].held), slipped_11=bool(1.1 in probes and not probes[1.1].held),
            monotone=not held or not slipped or max(held) < min(slipped),
            probes=tuple(sorted(probes.items())), hold_s=hold)


def _settled(probes: dict, decide: float) -> bool | None:
    """Whether the full search's estimate will be at least ``decide``, when the probes so far
    settle it (None when not yet). The search keeps lo = the largest held k and hi = the
    smallest slipped k; once it has probed 0.9 and 1.1 it only narrows [lo, hi] (every later
    probe lies inside it, or below 0.9 while nothing held, or above 1.1 while nothing slipped),
    and its estimate lies in [lo, hi) (lo when nothing slips), or is the midpoint at once
    where a push held above one that slipped."""
    if 0.9 not in probes:
        return None
    if 1.1 not in probes:  # 0.9 held: every later bracket lies above 0.9
        return True if probes[0.9].held and decide <= 0.9 else None
    held = [k for k, o in probes.items() if o.held]
    slipped = [k for k, o in probes.items() if not o.held]
    lo, hi = max(held, default=0.0), min(slipped, default=float("inf"))
    if 0.0 < lo and hi <= lo:  # not monotone: the search ends with the midpoint
        return 0.5 * (lo + hi) >= decide
    if lo > 0.0 and decide <= lo:
        return True
    if hi <= decide:
        return False
    return None


def _search(probe, probes: dict, measure: float, hold: float, tol: float, k_min: float,
            k_max: float) -> BreakingPush:
    held_09 = probe(0.9)
    slipped_11 = not probe(1.1)
    lo = max((k for k, o in probes.items() if o.held), default=0.0)
    hi = min((k for k, o in probes.items() if not o.held), default=float("inf"))
    k = 0.9
    while lo == 0.0 and k > k_min:
        k /= 2
        if probe(k):
            lo = k
        else:
            hi = min(hi, k)
    k = 1.1
    while hi == float("inf") and k < k_max:
        k *= 1.25  # a grasp that beats its reference usually does so by little
        if probe(k):
            lo = max(lo, k)
        else:
            hi = k
    if lo > 0 and hi < float("inf"):
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if probe(mid):
                lo = mid
            else:
                hi = mid
    held = [k for k, o in probes.items() if o.held]
    slipped = [k for k, o in probes.items() if not o.held]
    monotone = not held or not slipped or max(held) < min(slipped)
    if lo == 0.0:
        ratio = 0.0
    elif hi == float("inf"):
        ratio = lo
    else:
        ratio = 0.5 * (lo + hi)
    return BreakingPush(
        measure=float(measure), k_hold=float(lo), k_slip=float(hi), force=ratio * measure, ratio=ratio,
        held_09=held_09, slipped_11=slipped_11, monotone=monotone,
        probes=tuple(sorted(probes.items())), hold_s=hold,
    )
