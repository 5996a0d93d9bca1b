"""The 3D neck constriction on the generic shell model (solvers/shell3d.py, studies/neck3d.py).

Checks: the conformal chart of a profile, the ring's Fourier analysis, the
unpinched tube as a discrete equilibrium, radius control (bordered Newton)
against pressure control at the same state, and the 3D line load against
the axisymmetric model of the same problem (area-fixed tube, material band).
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from constrict.config import load_config
from geometry import surfaces
from solvers import shell3d


def test_fourier_amplitudes_of_a_known_ring():
    """r(θ) = 5 (1 + 0.01 cos 2θ + 0.003 sin 5θ) on unevenly spaced angles: the amplitudes come back."""
    rng = np.random.default_rng(1)
    theta = np.sort(rng.uniform(-math.pi, math.pi, 2000))
    r = 5.0 * (1 + 0.01 * np.cos(2 * theta) + 0.003 * np.sin(5 * theta))
    amp = shell3d.fourier_amplitudes(theta, r)
    assert amp[2] == pytest.approx(0.005, rel=1e-3)      # |c_n|/c_0 with r = c_0 + Σ c_n e^{inθ}: half the cosine
    assert amp[5] == pytest.approx(0.0015, rel=1e-3)
    for n in (1, 3, 4, 6):
        assert amp[n] < 1e-5


def test_revolved_profile_chart_is_conformal_and_invertible():
    """On the cylinder ρ = exp((L − s)/R): the chart radius and its inverse, and X0 on the surface."""
    R, L = 20.0, 100.0
    prof = surfaces.RevolvedProfile.cylinder(R, L)
    s = np.linspace(0.0, L, 11)
    assert np.allclose(prof.chart_radius(s), np.exp((L - s) / R), rtol=1e-10)
    assert np.allclose(prof.arclength(prof.chart_radius(s)), s, atol=1e-9)
    rho = prof.chart_radius(np.array([10.0, 50.0]))
    pts = np.vstack([rho * np.cos(0.3), rho * np.sin(0.3)])
    X = prof.embedding()(pts)
    assert np.allclose(np.hypot(X[0], X[1]), R) and np.allclose(X[2], [10.0, 50.0])
    # chart size for a 3D size h: ρ h / R on the cylinder
    assert prof.chart_size(lambda s: 0.5)(rho[1]) == pytest.approx(rho[1] * 0.5 / R)


@pytest.fixture(scope="module")
def quick_tube():
    """The quick tube (coarse mesh), solved at zero load with its shear relaxation."""
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick")
    model = neck3d.build_model(cfg)
    first = model.solve_at(0.0)
    assert first.converged, first.reason_name
    return cfg, model, model.save()


def test_unpinched_tube_is_an_equilibrium(quick_tube):
    """At zero collar load the start state is converged (‖F‖ below the Newton tolerance) and is the
    cylinder: collar radius within 0.01 % of R, no azimuthal modes, no area error."""
    cfg, model, start = quick_tube
    model.restore(start)
    assert model.residual_norm() < cfg.fem.newton_atol
    rec = model.record()
    assert rec["collar_radius_nm"] == pytest.approx(cfg.geometry.radius, rel=1e-4)
    assert max(rec[f"mode{n}_amplitude"] for n in range(1, 7)) < 1e-8
    assert abs(rec["area_error"]) < 1e-8
    # the axial force of the exact tube, πκ/R + 2πσR = 50.27 pN
    assert rec["axial_force_pN"] == pytest.approx(50.265, rel=2e-3)


def test_radius_and_pressure_control_land_on_the_same_state(quick_tube):
    """Radius control to r_c = 19 nm gives a pressure; pressure control at that pressure gives r_c = 19 nm."""
    cfg, model, start = quick_tube
    model.restore(start)
    model.set_control("radius")
    result = model.solve_at(19.0)
    assert result.converged, result.reason_name
    pressure = float(model.collar.pressure.value)
    by_radius = model.positions().copy()
    model.restore(start)
    model.set_control("pressure")
    result = model.solve_at(pressure)
    assert result.converged, result.reason_name
    assert model.ring_radius() == pytest.approx(19.0, abs=2e-4)
    assert np.abs(model.positions() - by_radius).max() < 1e-3     # nm
