"""Pseudo-arc-length continuation of a one-parameter solution curve.

Physics-free helper.  A solution curve is followed in a small space of
*continuation coordinates* ``x`` (for example ``(height, force)``, each scaled
to order one); each point also carries an opaque ``payload`` (the full
solution) that only the caller's corrector understands.

Predictor–corrector scheme (Keller's pseudo-arc-length method with a secant
tangent; see e.g. Allgower & Georg, *Introduction to Numerical Continuation
Methods*, ch. 2):

* tangent ``τ = (x_k − x_{k−1}) / |x_k − x_{k−1}|`` (secant of the last two
  converged points);
* the corrector must return the point ``x_{k+1}`` of the curve on the
  hyperplane ``τ · (x − x_k) = Δs``; it is free to build its own predictor for
  the payload (typically a secant extrapolation of the last two payloads);
* adaptive step: after an *easy* correction (the corrector says so) ``Δs`` is
  multiplied by ``grow`` (capped at ``step_max``); after a failed correction,
  or a step that turns the curve by more than ``max_turn`` radians, ``Δs`` is
  multiplied by ``shrink`` and the step is retried; after ``max_failures``
  consecutive failures, or when ``Δs`` falls below ``step_min``,
  :class:`ContinuationError` is raised.  A failed correction is never
  recorded.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Any, Callable, List, Optional, Sequence, Tuple

import numpy as np

logger = logging.getLogger(__name__)

DEFAULT_GROW = 1.5
DEFAULT_SHRINK = 0.5
DEFAULT_MAX_FAILURES = 8
DEFAULT_MAX_TURN = math.radians(45.0)
DEFAULT_MAX_POINTS = 100_000


class CorrectionFailed(Exception):
    """Raised by a corrector when it cannot converge to the curve."""


class ContinuationError(RuntimeError):
    """Continuation got stuck; ``points`` holds the converged points so far."""

    def __init__(self, message: str, points: Sequence["CurvePoint"]):
        super().__init__(message)
        self.points = list(points)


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
    step, step_min, step_max : initial, smallest and largest arc-length step
        (in continuation coordinates).
    grow, shrink : step factors after an easy step / after a failure.
    max_failures : consecutive failures tolerated before giving up.
    max_turn : largest accepted angle (rad) between the tangent and the new
        chord; a sharper turn is treated as a failure (step too long).
    max_points : safety cap on the number of points.
    on_point : optional callback on each accepted point.

    Returns the list of points, start points included.  Raises
    :class:`ContinuationError` (with the points so far) if stuck.
    """
    if len(start) < 2:
        raise ValueError("pseudo_arclength needs two start points")
    if not (0.0 < step_min <= step_max):
        raise ValueError("need 0 < step_min <= step_max")
    if not (grow >= 1.0 and 0.0 < shrink < 1.0):
        raise ValueError("need grow >= 1 and 0 < shrink < 1")
    points = list(start)
    step = min(max(step, step_min), step_max)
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
            step *= shrink
            logger.debug("continuation step failed (%s); step -> %.3g", exc, step)
            if failures > max_failures or step < step_min:
                raise ContinuationError(
                    f"continuation stuck at coords {np.asarray(last.coords).tolist()} after "
                    f"{failures} consecutive failures (last: {exc}); step {step:.3g}", points) from exc
            continue
        failures = 0
        points.append(new)
        if on_point is not None:
            on_point(new)
        if easy:
            step = min(step * grow, step_max)
    return points
