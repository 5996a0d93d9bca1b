"""The axisymmetric cap on a clamped rim (``NeckSetup(rim = "clamped")``, the 3D cap's twin) against an
independent Ritz minimisation of the same problem.

Problem: the hemisphere R = 20 nm, rim z = 0 clamped (r = R, ψ = π/2), the pole smooth (a 0.2 nm hole with
the regularity condition, whose effect is below 1e-5), no collar load, the area fixed at (1 + ε) × the
zone's. Its equilibria are bulged caps of tension Λ(ε) < 0.

Ritz model, written for this test: the surface of revolution in polar form ρ(θ) = R + w(θ), θ ∈ [0, π/2],
w = x² p(x), x = cos θ, p a Chebyshev series of degree 12 (so w = w' = 0 at the rim: the clamp; w a smooth
function of cos θ: the smooth pole). Its Helfrich energy (κ/2)∫(κ₁ + κ₂)² dA, κ₁ = (ρ² + 2ρ'² − ρρ'')/
(ρ² + ρ'²)^{3/2}, κ₂ = sin ψ / r, is minimised by SLSQP at fixed area on 400 Gauss points; Λ = −dE/dA along
the family. Measured (Debian 12): for ε = 5e-4 → 1e-3, Λ = −1.31505e-3 pN/nm (the shape-equation solver
−1.31469e-3), the radius at z = 10 nm grows by 4.785e-3 nm (4.785e-3), the pole rises by 1.3483e-2 nm
(1.3482e-2). The 3D cap (ALE, quick mesh) gave 4.689e-3 there with the collar ring held by k_r = 100 pN/nm,
9.536e-3/9.568e-3 of the twin's per 1e-3 with k_r = 1e4 (benchmarks/neck3d_cap.md).
"""
from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from numpy.polynomial import chebyshev as cheb
from scipy.optimize import brentq, minimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solvers.axisym_neck import Collar, NeckSetup, unpinched  # noqa: E402

R, KAPPA, Z_COLLAR = 20.0, 160.0, 10.0
THETA, WEIGHTS = (lambda x, w: (0.25 * math.pi * (x + 1.0), 0.25 * math.pi * w))(
    *np.polynomial.legendre.leggauss(400))


def _polar(a):
    """ρ, dρ/dθ, d²ρ/dθ² at the Gauss points for w = x² p(x), p = Σ a_k T_k(2x − 1)."""
    x, s = np.cos(THETA), np.sin(THETA)
    t = 2.0 * x - 1.0
    p, dp, ddp = cheb.chebval(t, a), 2.0 * cheb.chebval(t, cheb.chebder(a)), 4.0 * cheb.chebval(t, cheb.chebder(a, 2))
    wx, wxx = 2.0 * x * p + x * x * dp, 2.0 * p + 4.0 * x * dp + x * x * ddp
    return R + x * x * p, -s * wx, s * s * wxx - x * wx


def _energy_area(a):
    """(Helfrich energy (pN nm), area (nm²)) of the Ritz surface."""
    rho, d1, d2 = _polar(a)
    r = rho * np.sin(THETA)
    dz = d1 * np.cos(THETA) - rho * np.sin(THETA)
    speed = np.hypot(rho, d1)
    k1 = (rho ** 2 + 2.0 * d1 ** 2 - rho * d2) / speed ** 3
    k2 = -dz / (speed * r)
    dA = 2.0 * math.pi * r * speed * WEIGHTS
    return 0.5 * KAPPA * float(np.sum((k1 + k2) ** 2 * dA)), float(np.sum(dA))


def _radius_at(a, z):
    """r where the Ritz meridian crosses the height z (nm)."""
    def rho(t):
        x = math.cos(t)
        return R + x * x * cheb.chebval(2.0 * x - 1.0, a)
    t = brentq(lambda t: rho(t) * math.cos(t) - z, 1e-3, 0.5 * math.pi - 1e-9)
    return rho(t) * math.sin(t)


def _ritz(area, degree=12):
    """(energy, area, r(z = 10 nm), pole height) of the Ritz minimiser at the given area (nm²)."""
    sol = minimize(lambda a: _energy_area(a)[0], np.zeros(degree + 1), method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda a: _energy_area(a)[1] / area - 1.0}],
                   options=dict(ftol=1e-14, maxiter=2000))
    assert sol.success, sol.message
    energy, got = _energy_area(sol.x)
    return energy, got, _radius_at(sol.x, Z_COLLAR), R + cheb.chebval(1.0, sol.x)


def test_clamped_cap_area_response_matches_a_ritz_minimisation():
    hemisphere = 2.0 * math.pi * R * R
    energy, area, _, _ = _ritz(hemisphere)
    assert energy == pytest.approx(4.0 * math.pi * KAPPA, rel=1e-12)      # the Ritz model's own check
    assert area == pytest.approx(hemisphere, rel=1e-12)
    ritz = [_ritz(hemisphere * (1.0 + eps)) for eps in (5e-4, 1e-3)]
    tension_ritz = -(ritz[1][0] - ritz[0][0]) / (ritz[1][1] - ritz[0][1])

    collar = Collar(height=1.0, position=Z_COLLAR, measure="spatial", edge_width=0.25, direction="normal")
    setup = NeckSetup(case="cap", radius=R, kappa=KAPPA, hole_radius=0.2, tension="area", rim="clamped",
                      collar=collar)      # unloaded: the collar only marks z = 10 nm, where collar_radius is r
    zone = 2.0 * math.pi * R * math.sqrt(R * R - 0.2 ** 2)
    caps = [unpinched(replace(setup, total_area=zone * (1.0 + eps)), 1e-10)
            for eps in (5e-4, 1e-3)]
    assert 0.5 * (caps[0].edge_tension + caps[1].edge_tension) == pytest.approx(tension_ritz, rel=1e-3)
    for ritz_value, solver_value in ((ritz[1][2] - ritz[0][2], caps[1].collar_radius - caps[0].collar_radius),
                                     (ritz[1][3] - ritz[0][3], caps[1].height - caps[0].height)):
        assert solver_value == pytest.approx(ritz_value, rel=1e-3)
