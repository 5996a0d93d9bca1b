"""Collar force densities: smooth tanh bands, shared by the axisymmetric and 3D models (numpy only).

A collar is a pressure P (pN/nm²) times a dimensionless band φ(x) ∈ [0, 1]
of a coordinate x along the meridian: the height z, the arc length s, or the
area a measured from the first edge (da = 2π r ds).  One band shape serves
all three,

    φ(x) = ½ [tanh((x − e₀)/w) − tanh((x − e₁)/w)],   e₁ − e₀ = width,

with the edges e₀ < e₁ placed relative to the pinch point x_p by ``side``:

* ``"centred"``: e₀ = x_p − width/2, e₁ = x_p + width/2 (the project's strip);
* ``"below"``:   e₀ = x_p − width,   e₁ = x_p (the band ends at the pinch
  point, on the side of smaller x: the study's SI f_pinch,
  ½[tanh(g(α − (α_bp − α_radial))) − tanh(g(α − α_bp))] with w = 1/g);
* ``"above"``:   e₀ = x_p,           e₁ = x_p + width.

For any w, ∫_{−∞}^{∞} φ dx = width exactly (:func:`band_integral` gives the
closed form on a finite interval, from ∫ tanh(u/w) du = w log cosh(u/w)).

Units are the caller's: x, width and w in the same unit (nm, nm or nm²).
The study's g is in its non-dimensional area α = a/(2π R0²); in nm² the
tanh width is w = 2π R0²/g (:func:`study_width`).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["SIDES", "edges", "band", "band_ufl", "band_slope", "band_integral", "study_width", "study_area"]

SIDES = ("centred", "below", "above")


def edges(width: float, side: str = "centred") -> tuple[float, float]:
    """(e₀, e₁) of the band relative to the pinch point."""
    if side == "centred":
        return -0.5 * width, 0.5 * width
    if side == "below":
        return -width, 0.0
    if side == "above":
        return 0.0, width
    raise ValueError(f"band side must be one of {SIDES}, got {side!r}")


def band(d, width: float, w: float, side: str = "centred"):
    """φ(d), d = x − x_p: ½[tanh((d − e₀)/w) − tanh((d − e₁)/w)]."""
    e0, e1 = edges(width, side)
    d = np.asarray(d, float)
    return 0.5 * (np.tanh((d - e0) / w) - np.tanh((d - e1) / w))


#: |argument| beyond which band_ufl's tanh is ±1 (tanh 20 is 1 in double precision; sech² 20 = 1.7e-17)
TANH_CLIP = 20.0


def band_ufl(d, width, w, side: str = "centred"):
    """The same φ(d) as a UFL expression (the 3D model's collar density in its forms).

    ``d`` is a UFL expression of the coordinate minus the pinch point (e.g. the
    reference height Z0 − z_p); ``width`` and ``w`` may be numbers or
    ``dolfinx.fem.Constant`` s, so moving or resizing the collar recompiles nothing.

    Each tanh's argument is clipped to ±TANH_CLIP (tanh(±20) is ±1 to the last bit, and sech² there 2e-17):
    the same values in double precision, and no overflow in the derivatives. Why: UFL differentiates tanh
    through sech y = 2 cosh y / (cosh 2y + 1), whose own derivative (the Jacobian of the collar's energy) is
    inf/inf = nan once |2y| > 710, i.e. more than 355 w from a band edge (89 nm for w = 0.25 nm): the 3D
    tubule with its collar at the tip, 90 nm above the flat edge, had a nan Jacobian there.
    """
    import ufl

    e0, e1 = edges(1.0, side)          # edges per unit width

    def tanh(y):
        return ufl.tanh(ufl.max_value(ufl.min_value(y, TANH_CLIP), -TANH_CLIP))
    return 0.5 * (tanh((d - e0 * width) / w) - tanh((d - e1 * width) / w))


def band_slope(d, width: float, w: float, side: str = "centred"):
    """dφ/dd."""
    e0, e1 = edges(width, side)
    d = np.asarray(d, float)
    return 0.5 / w * (1.0 / np.cosh((d - e0) / w) ** 2 - 1.0 / np.cosh((d - e1) / w) ** 2)


def _logcosh(u):
    u = np.abs(np.asarray(u, float))
    return u + np.log1p(np.exp(-2.0 * u)) - math.log(2.0)


def band_integral(lo: float, hi: float, width: float, w: float, side: str = "centred") -> float:
    """∫_lo^hi φ(d) dd in closed form: ½ w [log cosh((d − e₀)/w) − log cosh((d − e₁)/w)]_lo^hi."""
    e0, e1 = edges(width, side)

    def prim(d):
        return 0.5 * w * (_logcosh((d - e0) / w) - _logcosh((d - e1) / w))

    return float(prim(hi) - prim(lo))


def study_width(g: float, R0: float) -> float:
    """Tanh width (nm²) of the study's sharpness g in α = a/(2π R0²): w = 2π R0²/g."""
    return 2.0 * math.pi * R0 * R0 / g


def study_area(alpha: float, R0: float) -> float:
    """Area (nm²) of a non-dimensional area α: a = 2π R0² α."""
    return 2.0 * math.pi * R0 * R0 * alpha
