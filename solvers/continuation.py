"""Continuation of solution curves, physics-free: natural-parameter stepping and pseudo-arc-length.

One module for both models (the axisymmetric BVPs and the 3D FEM problems),
with one set of step rules (:class:`StepRules`) and one
:class:`ContinuationError`. Neither algorithm knows the physics: a problem
(natural parameter) or a corrector (arc length) does the solving, and
reports whether it converged; a failed solve is never recorded.

Step rules (both algorithms): after an *easy* converged step (the solver
says so: few Newton iterations) the step grows by ``grow`` up to ``max``;
after a failed step it shrinks by ``shrink`` and is retried from the last
converged point; :class:`ContinuationError` ends the curve when
``max_failures`` steps in a row have failed or the next step would be
below ``min``.

:func:`natural_parameter`
    The load parameter t goes from ``start`` to exactly ``stop``; each step
    asks the problem to predict and solve at t + Δt (3D tube pulling).
:func:`pseudo_arclength`
    Keller's pseudo-arc-length method with a secant tangent (Allgower & Georg,
    *Introduction to Numerical Continuation Methods*, ch. 2), in a small space
    of *continuation coordinates* ``x`` (for example ``(height, force)``, each
    scaled to order one); each point also carries an opaque ``payload`` (the
    full solution) that only the caller's corrector understands. The
    corrector must return the point ``x_{k+1}`` of the curve on the
    hyperplane ``τ · (x − x_k) = Δs``, τ the unit secant of the last two
    points; a step that turns the curve by more than ``max_turn`` radians
    counts as failed. Passes folds of either coordinate.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterator, List, Optional, Protocol, Sequence, Tuple

import numpy as np

logger = logging.getLogger(__name__)

DEFAULT_GROW = 1.5
DEFAULT_SHRINK = 0.5
DEFAULT_MAX_FAILURES = 9      # failed steps in a row that end a pseudo-arc-length curve
DEFAULT_MAX_TURN = math.radians(45.0)
DEFAULT_MAX_POINTS = 100_000


class CorrectionFailed(Exception):
    """Raised by a corrector when it cannot converge to the curve."""


class ContinuationError(RuntimeError):
    """Continuation got stuck; ``points`` holds the converged points so far (arc length)."""

    def __init__(self, message: str, points: Sequence["CurvePoint"] = ()):
        super().__init__(message)
        self.points = list(points)


@dataclass(frozen=True)
class StepRules:
    """Step-size rules shared by both algorithms (units of the load or of the arc length).

    initial, min, max : first, smallest and largest step.
    max_failures : failed steps in a row that end the curve.
    grow, shrink : factors after an easy step / after a failed one.
    """

    initial: float
    min: float
    max: float
    max_failures: int = DEFAULT_MAX_FAILURES
    grow: float = DEFAULT_GROW
    shrink: float = DEFAULT_SHRINK

    def __post_init__(self):
        if not 0.0 < self.min <= self.max:
            raise ValueError("need 0 < min step <= max step")
        if not (self.grow >= 1.0 and 0.0 < self.shrink < 1.0):
            raise ValueError("need grow >= 1 and 0 < shrink < 1")
        if self.max_failures < 1:
            raise ValueError("need max_failures >= 1")

    def first(self) -> float:
        return min(max(self.initial, self.min), self.max)

    def after_success(self, step: float, easy: bool) -> float:
        return min(step * self.grow, self.max) if easy else step

    def after_failure(self, step: float, failures: int, where: str, reason: str) -> float:
        """The shorter step to retry with; raises :class:`ContinuationError` (a message saying
        where and why) when ``failures`` reached ``max_failures`` or it would be below ``min``."""
        if failures >= self.max_failures:
            raise ContinuationError(f"{where}: {failures} consecutive failed steps (max_failures); "
                                    f"the last failed: {reason}")
        shorter = step * self.shrink
        if shorter < self.min:
            raise ContinuationError(f"{where}: the step of {step:.3g} failed ({reason}) and a shorter "
                                    f"one would be below the minimum step {self.min:.3g}")
        return shorter


# ---------------------------------------------------------------------------
# natural-parameter continuation
# ---------------------------------------------------------------------------
class SteppedProblem(Protocol):
    """What :func:`natural_parameter` needs from a problem."""

    def save(self) -> object: ...           # snapshot of the state (solution vector)
    def restore(self, snapshot) -> None: ...
    def predict(self, t_new: float, history) -> None: ...  # set the initial guess at t_new
    def solve_at(self, t: float): ...        # returns an object with .converged, .iterations


@dataclass
class Step:
    """A converged step of :func:`natural_parameter`."""

    index: int
    load: float
    step_size: float
    iterations: int
    solve: object


def reached(load: float, stop: float, direction: float = 1.0) -> bool:
    """Whether a path going in ``direction`` (±1) has reached ``stop`` at ``load`` (to 1e-12 relative): the
    end of :func:`natural_parameter`."""
    return direction * (stop - load) <= 1e-12 * max(1.0, abs(stop))


def natural_parameter(problem: SteppedProblem, start: float, stop: float, rules: StepRules,
                      easy_iterations: int = 4, after_step: Callable[[Step], bool] | None = None) -> Iterator[Step]:
    """Yield converged steps from ``start`` to exactly ``stop``.

    A step is easy when its solve took at most ``easy_iterations`` iterations.
    A failed step restores the last converged state before it is retried; the
    state is the last converged one when :class:`ContinuationError` is raised.
    ``after_step(step)``, called on each converged step before it is yielded,
    may move the problem to another converged state at the same load (another
    branch: e.g. a stable state in place of a saddle) and then returns True:
    that state becomes the last converged one, and the predictor's history
    starts again from it (a secant across two branches predicts nothing).
    """
    direction = 1.0 if stop >= start else -1.0
    t = start
    dt = rules.first()
    history: list[tuple[float, object]] = [(t, problem.save())]
    failures = 0
    index = 0
    while not reached(t, stop, direction):
        dt = min(dt, abs(stop - t))
        t_new = t + direction * dt
        problem.predict(t_new, history)
        result = problem.solve_at(t_new)
        if result.converged:
            failures = 0
            index += 1
            t = t_new
            step = Step(index, t, dt, result.iterations, result)
            moved = after_step(step) if after_step is not None else False
            history = [(t, problem.save())] if moved else (history + [(t, problem.save())])[-2:]
            yield step
            dt = rules.after_success(dt, result.iterations <= easy_iterations)
            continue
        failures += 1
        problem.restore(history[-1][1])
        reason = getattr(result, "reason_name", "diverged")
        dt = rules.after_failure(dt, failures, f"continuation stopped at load {t:.6g} (target {stop:.6g}); "
                                 f"step to {t_new:.6g}", reason)
        logger.info("step to %.6g failed (%s); retrying with step %.3g", t_new, reason, dt)


# ---------------------------------------------------------------------------
# pseudo-arc-length continuation
# ---------------------------------------------------------------------------


@dataclass
class CurvePoint:
    """A converged point of the curve: coordinates and the caller's payload."""

    coords: np.ndarray
    payload: Any = None


#: corrector(last, previous, tangent, step) -> (new point, easy)
Corrector = Callable[[CurvePoint, CurvePoint, np.ndarray, float], Tuple[CurvePoint, bool]]


def secant_tangent(last: CurvePoint, previous: CurvePoint) -> np.ndarray:
    """Unit secant ``(x_last − x_previous)/|x_last − x_previous|``."""
    chord = np.asarray(last.coords, float) - np.asarray(previous.coords, float)
    norm = float(np.linalg.norm(chord))
    if norm == 0.0:
        raise ValueError("the two start points of the continuation coincide")
    return chord / norm


def arclength_residual(coords: np.ndarray, last_coords: np.ndarray,
                       tangent: np.ndarray, step: float) -> float:
    """Pseudo-arc-length constraint ``τ·(x − x_last) − Δs`` (zero on the hyperplane)."""
    return float(np.dot(tangent, np.asarray(coords, float) - np.asarray(last_coords, float)) - step)


def _turn_angle(tangent: np.ndarray, chord: np.ndarray) -> float:
    norm = float(np.linalg.norm(chord))
    if norm == 0.0:
        return math.pi
    cosine = float(np.dot(tangent, chord)) / norm
    return math.acos(max(-1.0, min(1.0, cosine)))


def pseudo_arclength(start: Sequence[CurvePoint], correct: Corrector,
                     finished: Callable[[CurvePoint], bool], *,
                     step: float, step_min: float, step_max: float,
                     grow: float = DEFAULT_GROW, shrink: float = DEFAULT_SHRINK,
                     max_failures: int = DEFAULT_MAX_FAILURES,
                     max_turn: float = DEFAULT_MAX_TURN,
                     max_points: int = DEFAULT_MAX_POINTS,
                     on_point: Optional[Callable[[CurvePoint], None]] = None) -> List[CurvePoint]:
    """Follow a curve from two converged start points until ``finished(point)``.

    Parameters
    ----------
    start : two (or more) converged points, in curve order; the last two give
        the first secant tangent.
    correct : corrector ``(last, previous, tangent, step) -> (point, easy)``;
        raises :class:`CorrectionFailed` when it does not converge.
    finished : stop criterion, evaluated on each new converged point.
    step, step_min, step_max, grow, shrink, max_failures : the
        :class:`StepRules` (in continuation coordinates).
    max_turn : largest accepted angle (rad) between the tangent and the new
        chord; a sharper turn is treated as a failure (step too long).
    max_points : safety cap on the number of points.
    on_point : optional callback on each accepted point.

    Returns the list of points, start points included.  Raises
    :class:`ContinuationError` (with the points so far) if stuck.
    """
    if len(start) < 2:
        raise ValueError("pseudo_arclength needs two start points")
    rules = StepRules(step, step_min, step_max, max_failures=max_failures, grow=grow, shrink=shrink)
    points = list(start)
    step = rules.first()
    failures = 0
    while not finished(points[-1]):
        if len(points) >= max_points:
            raise ContinuationError(f"continuation reached max_points={max_points}", points)
        last, previous = points[-1], points[-2]
        tangent = secant_tangent(last, previous)
        try:
            new, easy = correct(last, previous, tangent, step)
            angle = _turn_angle(tangent, np.asarray(new.coords, float) - np.asarray(last.coords, float))
            if angle > max_turn:
                raise CorrectionFailed(f"step turns the curve by {math.degrees(angle):.1f} deg")
        except CorrectionFailed as exc:
            failures += 1
            try:
                step = rules.after_failure(step, failures,
                                           f"continuation stuck at coords {np.asarray(last.coords).tolist()}",
                                           str(exc))
            except ContinuationError as stuck:
                raise ContinuationError(str(stuck), points) from exc
            logger.debug("continuation step failed (%s); step -> %.3g", exc, step)
            continue
        failures = 0
        points.append(new)
        if on_point is not None:
            on_point(new)
        step = rules.after_success(step, easy)
    return points
