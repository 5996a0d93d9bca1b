"""Adaptive load stepping (natural-parameter continuation), physics-free.

The load parameter t goes from ``start`` to ``stop``. Each step asks the
problem to solve at t + Δt from a predictor; a converged step is recorded and
Δt grows when Newton was easy, a failed step restores the last converged
state and halves Δt. After ``max_failures`` consecutive failures, or when Δt
falls below ``min_step``, :class:`ContinuationError` is raised with the load
reached: an unconverged state is never recorded.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Iterator, Protocol

log = logging.getLogger(__name__)


class ContinuationError(RuntimeError):
    """Continuation could not proceed (repeated Newton failure)."""


class SteppedProblem(Protocol):
    """What :func:`step_load` needs from a problem."""

    def save(self) -> object: ...           # snapshot of the state (solution vector)
    def restore(self, snapshot) -> None: ...
    def predict(self, t_new: float, history) -> None: ...  # set the initial guess at t_new
    def solve_at(self, t: float): ...        # returns an object with .converged, .iterations


@dataclass
class StepControl:
    """Step-size rules (units of the load parameter)."""

    initial_step: float
    min_step: float
    max_step: float
    max_failures: int = 6
    easy_iterations: int = 4    # grow Δt when Newton took at most this many iterations
    growth: float = 1.5
    cut: float = 0.5


@dataclass
class Step:
    """A converged step."""

    index: int
    load: float
    step_size: float
    iterations: int
    solve: object


def step_load(problem: SteppedProblem, start: float, stop: float,
              control: StepControl) -> Iterator[Step]:
    """Yield converged steps from ``start`` to exactly ``stop``."""
    direction = 1.0 if stop >= start else -1.0
    t = start
    dt = min(control.initial_step, control.max_step)
    history: list[tuple[float, object]] = [(t, problem.save())]
    failures = 0
    index = 0
    while direction * (stop - t) > 1e-12 * max(1.0, abs(stop)):
        dt = min(dt, abs(stop - t))
        t_new = t + direction * dt
        problem.predict(t_new, history)
        result = problem.solve_at(t_new)
        if result.converged:
            failures = 0
            index += 1
            t = t_new
            history = (history + [(t, problem.save())])[-2:]
            yield Step(index, t, dt, result.iterations, result)
            if result.iterations <= control.easy_iterations:
                dt = min(dt * control.growth, control.max_step)
            continue
        failures += 1
        problem.restore(history[-1][1])
        reason = getattr(result, "reason_name", "diverged")
        log.info("step to %.6g failed (%s); retrying with step %.3g", t_new, reason, dt * control.cut)
        if failures >= control.max_failures:
            raise ContinuationError(
                f"continuation stopped at load {t:.6g} (target {stop:.6g}): {failures} consecutive "
                f"failed steps (max_failures); the last, to {t_new:.6g}, failed: {reason}")
        if dt * control.cut < control.min_step:
            raise ContinuationError(
                f"continuation stopped at load {t:.6g} (target {stop:.6g}): the step to {t_new:.6g} "
                f"failed ({reason}) and a shorter one would be below min_step = {control.min_step:.3g}")
        dt *= control.cut
