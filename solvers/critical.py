"""Where a path loses stability: bisection of the verdict, and the test function's secant (physics-free).

Between two converged states of one path, the last stable one (load a) and the first unstable one (load b),
the critical load is bracketed by bisection: each midpoint is solved from the stable end (one step, the
problem's own predictor) and probed (stable or not, and the test function θ: the constrained eigenvalue
nearest zero, which changes sign at a simple critical point). After ``halvings`` halvings the critical load is
the zero of θ's secant across the last bracket, and every recorded quantity is interpolated to it with the
same weight; if θ does not change sign across the bracket (another mode is nearest zero at one end) the
bracket's midpoint is taken, and the estimate says so.

The problem needs ``save()``, ``restore(snapshot)``, ``predict(load, history)`` and ``solve_at(load)``
(:class:`solvers.continuation.SteppedProblem`); ``probe()`` returns a :class:`Probe` of its current state.
The problem is left at the unstable end the caller gave.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import Callable

log = logging.getLogger(__name__)

__all__ = ["Probe", "CriticalPoint", "locate_critical"]


@dataclass
class Probe:
    """The stability of one state: the verdict, the test function θ, and what to interpolate (``record``:
    numbers by name) and to report (``mode``: e.g. the mode's azimuthal number); ``known``: whatever the
    caller wants to keep of the check (not read here)."""

    stable: bool
    theta: float
    record: dict
    mode: dict = field(default_factory=dict)
    known: object = None


@dataclass
class CriticalPoint:
    """The critical load's bracket [``unstable_load``, ``stable_load``] (in the path's order), its estimate
    ``load`` ("secant of θ" or "bracket midpoint": ``estimate``), the records interpolated to it, the two
    probes at the bracket's ends, and how many midpoints failed to converge (the bracket stays)."""

    load: float
    estimate: str
    stable_load: float
    unstable_load: float
    record: dict
    stable_end: Probe
    unstable_end: Probe
    solves: int
    failed_solves: int

    def summary(self) -> dict:
        """Plain numbers for a summary file."""
        return {"load": self.load, "estimate": self.estimate, "bracket": [self.unstable_load, self.stable_load],
                "theta_at_bracket": [self.unstable_end.theta, self.stable_end.theta], **self.record,
                "mode_at_unstable_end": self.unstable_end.mode, "mode_at_stable_end": self.stable_end.mode,
                "solves": self.solves, "failed_solves": self.failed_solves}


def locate_critical(problem, stable: tuple[float, object], unstable: tuple[float, object],
                    probe: Callable[[], Probe], halvings: int = 4, stable_probe: Probe | None = None,
                    unstable_probe: Probe | None = None) -> CriticalPoint:
    """Bisect the verdict between ``stable`` = (load, snapshot) and ``unstable`` = (load, snapshot) of the same
    problem (module docstring); ``stable_probe``/``unstable_probe``: the ends' probes if the caller has them
    (else each end is restored and probed). A midpoint that does not converge ends the bisection (the bracket
    stays: near a critical point the tangent is nearly singular). Leaves the problem at ``unstable``."""
    (a, state_a), (b, state_b) = stable, unstable
    if stable_probe is None:
        problem.restore(state_a)
        stable_probe = probe()
    if unstable_probe is None:
        problem.restore(state_b)
        unstable_probe = probe()
    if not stable_probe.stable or unstable_probe.stable:
        raise ValueError("locate_critical needs a stable and an unstable end "
                         f"(got {stable_probe.stable} at {a:g} and {unstable_probe.stable} at {b:g})")
    solves = failed = 0
    for _ in range(halvings):
        mid = 0.5 * (a + b)
        problem.restore(state_a)
        problem.predict(mid, [(a, state_a)])
        result = problem.solve_at(mid)
        solves += 1
        if not result.converged:
            failed += 1
            log.info("critical point: no state at %.6g (%s); the bracket [%.6g, %.6g] stays", mid,
                     getattr(result, "reason_name", "diverged"), b, a)
            break
        here = probe()
        log.info("critical point: %.6g is %s (θ = %.3e)", mid, "stable" if here.stable else "unstable", here.theta)
        if here.stable:
            a, state_a, stable_probe = mid, problem.save(), here
        else:
            b, state_b, unstable_probe = mid, problem.save(), here
    t_a, t_b = stable_probe.theta, unstable_probe.theta
    if t_a > 0.0 > t_b:
        weight, estimate = t_a / (t_a - t_b), "secant of θ"
    else:
        weight, estimate = 0.5, "bracket midpoint"
    record = {key: (1 - weight) * stable_probe.record[key] + weight * unstable_probe.record[key]
              for key in stable_probe.record if key in unstable_probe.record}
    problem.restore(unstable[1])
    return CriticalPoint((1 - weight) * a + weight * b, estimate, a, b, record, stable_probe, unstable_probe,
                         solves, failed)
