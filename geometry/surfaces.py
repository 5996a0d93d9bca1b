"""Reference embeddings X0(ξ) of surfaces of revolution over planar charts.

Each function returns a map ``f(x) -> X`` from chart points (numpy array of
shape (≥2, N), as dolfinx's ``interpolate`` passes them) to 3D points of
shape (3, N). The maps are conformal, so a chart mesh with size ∝ (chart
radius)·h/r gives isotropic elements of size ≈ h on the surface (model.md §3),
and the chart's counter-clockwise orientation gives the normal
n = a1×a2/|a1×a2| pointing away from the axis of revolution (and up on a
flat patch).
"""
from __future__ import annotations

import numpy as np


def flat_patch():
    """Identity embedding X0 = (ξ¹, ξ², 0): the chart is the flat patch (normal +z)."""

    def embed(x):
        return np.vstack([x[0], x[1], np.zeros_like(x[0])])

    return embed


def hemisphere(radius: float):
    """Upper hemisphere of ``radius`` over the unit disk chart, by stereographic projection.

    Chart radius ρ = tan(φ/2), φ the polar angle from the north pole:
    X0 = R (sin φ cos θ, sin φ sin θ, cos φ), with sin φ = 2ρ/(1+ρ²) and
    cos φ = (1−ρ²)/(1+ρ²). ρ = 1 is the equator. Conformal, smooth at the pole;
    a1×a2 points outward (away from the centre).
    """

    def embed(x):
        rho2 = x[0] ** 2 + x[1] ** 2
        d = 1.0 + rho2
        return radius * np.vstack([2 * x[0] / d, 2 * x[1] / d, (1.0 - rho2) / d])

    return embed


def cylinder(radius: float, inner_chart_radius: float):
    """Cylinder of ``radius`` over an annulus chart by the logarithmic (conformal) map.

    z = R ln(ρ/ρ_in), (x, y) = R (cos θ, sin θ): the annulus ρ_in < ρ < ρ_in·e^{L/R}
    gives a cylinder of length L (see :func:`cylinder_length_to_chart`). z decreases
    with ρ, z = −R ln(ρ/ρ_in), so that a1×a2 points along +e_r (away from the axis).
    """

    def embed(x):
        rho = np.sqrt(x[0] ** 2 + x[1] ** 2)
        return np.vstack([radius * x[0] / rho, radius * x[1] / rho,
                          -radius * np.log(rho / inner_chart_radius)])

    return embed


def cylinder_length_to_chart(length: float, radius: float, inner_chart_radius: float) -> float:
    """Outer chart radius whose annulus maps to a cylinder of ``length`` (see :func:`cylinder`)."""
    return inner_chart_radius * float(np.exp(length / radius))


class RevolvedProfile:
    """A surface of revolution given by its meridian (r(s), z(s)), s the arc length from the first edge,
    with its conformal chart.

    The chart is the annulus 1 ≤ ρ ≤ ρ_out with

        ρ(s) = exp(t(S) − t(s)),   t(s) = ∫₀ˢ ds'/r(s'),

    so the first edge (s = 0) is the chart's OUTER edge and the last (s = S)
    its INNER edge, and the embedding X0(ρ, θ) = (r cos θ, r sin θ, z) is
    conformal: a chart element of size ρ·h/r(s) is an element of size ≈ h on
    the surface (model.md §3). ρ grows against s, so the chart's
    counter-clockwise orientation gives the normal (sin ψ, −cos ψ) of the
    axisymmetric model (away from the axis on a tube).

    Parameters
    ----------
    s, r, z : samples of the meridian (nm), s increasing from 0, r > 0; they are
        interpolated by cubic splines (exact for a straight or a quadratic meridian).
    """

    def __init__(self, s, r, z):
        from scipy.interpolate import CubicSpline

        s, r, z = (np.asarray(a, float) for a in (s, r, z))
        if s.ndim != 1 or s.size < 4 or not np.all(np.diff(s) > 0) or s[0] != 0.0:
            raise ValueError("profile needs ≥ 4 samples with s increasing from 0")
        if not np.all(r > 0):
            raise ValueError("profile radius must be > 0 everywhere (an annulus chart; no pole)")
        self.length = float(s[-1])
        self._r = CubicSpline(s, r)
        self._z = CubicSpline(s, z)
        fine = np.linspace(0.0, self.length, max(20 * s.size, 4001))
        inv_r = 1.0 / self._r(fine)
        t = np.concatenate([[0.0], np.cumsum(0.5 * (inv_r[1:] + inv_r[:-1]) * np.diff(fine))])
        self._fine_s, self._fine_t = fine, t
        self.outer_chart_radius = float(np.exp(t[-1]))

    @classmethod
    def cylinder(cls, radius: float, length: float, samples: int = 9):
        """The cylinder r = R, z = s, 0 ≤ s ≤ L."""
        s = np.linspace(0.0, length, samples)
        return cls(s, np.full_like(s, radius), s)

    def radius(self, s):
        return self._r(s)

    def height(self, s):
        return self._z(s)

    def arclength(self, rho):
        """s at chart radius ρ (inverse of ρ(s))."""
        t = self._fine_t[-1] - np.log(np.asarray(rho, float))
        return np.interp(t, self._fine_t, self._fine_s)

    def arclength_at_height(self, z):
        """s at height z, for a meridian whose height increases along s (a tube's)."""
        heights = self._z(self._fine_s)
        if np.any(np.diff(heights) <= 0.0):
            raise ValueError("arclength_at_height needs a meridian whose height increases along s")
        return np.interp(z, heights, self._fine_s)

    def chart_radius(self, s):
        """ρ(s)."""
        return np.exp(self._fine_t[-1] - np.interp(s, self._fine_s, self._fine_t))

    def chart_size(self, size):
        """The chart size function ρ ↦ ρ·h(s(ρ))/r(s(ρ)) for a 3D size function ``size(s)`` (nm)."""
        def chart(rho):
            s = self.arclength(rho)
            return rho * size(s) / self._r(s)
        return chart

    def embedding(self):
        """X0(ξ): chart points (≥2, N) → surface points (3, N)."""
        def embed(x):
            rho = np.hypot(x[0], x[1])
            s = self.arclength(rho)
            r = self._r(s)
            return np.vstack([r * x[0] / rho, r * x[1] / rho, self._z(s)])
        return embed

    def coordinate(self):
        """The reference arc length s(ξ) as a function of chart points (for a scalar interpolation)."""
        def coord(x):
            return self.arclength(np.hypot(x[0], x[1]))
        return coord
