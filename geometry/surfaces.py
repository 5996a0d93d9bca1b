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
