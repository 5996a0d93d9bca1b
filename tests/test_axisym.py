"""Tests of solvers/axisym.py (axisymmetric tube pulling) and solvers/continuation.py.

Reference values: long-tether force f0 = 2π√(2σκ) and radius R0 = √(κ/2σ)
(Derényi, Jülicher & Prost, PRL 88, 238101 (2002)); κ = 20 pN nm,
σ = 0.1 pN/nm give f0 = 12.566 pN, R0 = 10 nm (design note §4).
"""
import math
import sys
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solvers.axisym import (AxisymSolveError, PullingSetup, solve_force,  # noqa: E402
                            solve_height, tether_plateau, trace_force_height)
from solvers.continuation import (ContinuationError, CorrectionFailed,  # noqa: E402
                                  CurvePoint, pseudo_arclength)

KAPPA = 20.0        # pN nm
SIGMA = 0.1         # pN/nm
F0 = 2 * math.pi * math.sqrt(2 * SIGMA * KAPPA)   # 12.566 pN
R0 = math.sqrt(KAPPA / (2 * SIGMA))               # 10 nm

STUDY = PullingSetup(kappa=KAPPA, sigma=SIGMA, patch_radius=20.0, hole_radius=0.2, edge="traction")
STUDY_RESERVOIR = PullingSetup(kappa=KAPPA, sigma=SIGMA, patch_radius=20.0, hole_radius=0.2,
                               edge="reservoir")

# long tether: reservoir edge, patch radius 40 nm, pulled to 200 nm = 20 tube radii
LONG = PullingSetup(kappa=KAPPA, sigma=SIGMA, patch_radius=40.0, edge="reservoir")
LONG_HEIGHT = 200.0


def test_plateau_values():
    force, radius = tether_plateau(STUDY)
    assert force == pytest.approx(12.566370614359172, rel=1e-12)
    assert radius == pytest.approx(10.0, rel=1e-12)


@pytest.mark.parametrize("setup", [STUDY, STUDY_RESERVOIR], ids=["traction", "reservoir"])
def test_flat_state(setup):
    state = solve_height(setup, 0.0)
    assert abs(state.force) < 1e-9
    assert abs(state.energy) < 1e-9 * setup.sigma * setup.flat_area
    assert state.area == pytest.approx(setup.flat_area, rel=1e-9)
    assert np.max(np.abs(state.z)) < 1e-10
    assert math.isnan(state.neck_radius)


@pytest.fixture(scope="module")
def long_tether():
    return solve_height(LONG, LONG_HEIGHT, tol=1e-7)


def test_long_tether_force_and_radius(long_tether):
    state = long_tether
    radius = state.radius_at_height(0.5 * LONG_HEIGHT)
    print(f"\nlong tether (reservoir, R_p = 40 nm, h = {state.height:g} nm): "
          f"F = {state.force:.6f} pN (f0 = {F0:.6f}, rel {state.force / F0 - 1:+.2e}); "
          f"r(h/2) = {radius:.5f} nm (rel {radius / R0 - 1:+.2e}); neck {state.neck_radius:.4f} nm")
    assert state.height == pytest.approx(LONG_HEIGHT, rel=1e-9)
    assert abs(state.force / F0 - 1) < 1e-3
    assert abs(radius / R0 - 1) < 5e-3
    # the tube part is a cylinder: the neck (min radius above half height past the cap) is close to R0
    assert abs(state.neck_radius / R0 - 1) < 2e-2
    # the tension in reservoir mode is sigma, and the outer radius is the patch radius
    assert state.tension == SIGMA
    assert state.outer_radius == pytest.approx(LONG.patch_radius, rel=1e-9)


@pytest.fixture(scope="module")
def reservoir_curve():
    return trace_force_height(LONG, 80.0, points=40, tol=1e-6)


def test_force_overshoot(reservoir_curve):
    heights = np.array([s.height for s in reservoir_curve])
    forces = np.array([s.force for s in reservoir_curve])
    k = int(np.argmax(forces))
    print(f"\novershoot: max F = {forces[k]:.4f} pN at h = {heights[k]:.2f} nm "
          f"({forces[k] / F0:.4f} f0); F(80 nm) = {forces[-1]:.4f} pN")
    assert forces[k] > 1.05 * F0                 # Derényi et al.: barrier above the plateau
    assert 0 < k < len(forces) - 1               # an interior maximum ...
    assert forces[-1] < forces[k] - 0.05 * F0    # ... after which the force drops
    assert np.all(np.diff(heights) > 0)


@pytest.mark.parametrize("setup", [STUDY, STUDY_RESERVOIR], ids=["traction", "reservoir"])
def test_force_is_energy_derivative(setup):
    height, dh = 6.0, 6e-3
    state = solve_height(setup, height)
    plus = solve_height(setup, height + dh, guess=state)
    minus = solve_height(setup, height - dh, guess=state)
    derivative = (plus.energy - minus.energy) / (2 * dh)
    rel = abs(derivative / state.force - 1)
    print(f"\n{setup.edge}: F = {state.force:.9f} pN, dE/dh = {derivative:.9f} pN, rel {rel:.1e}")
    assert rel < 1e-5


def test_traction_natural_boundary_condition():
    """Free traction edge: λ + W − M κ_ν = σ, i.e. λ − (κ/2)ψ'² = σ for C0 = 0."""
    state = solve_height(STUDY, 6.0)
    curvature = -2.0 * state.H[-1]               # ψ' at the edge (ψ = 0 there, so H = −ψ'/2)
    stress = state.tension - 0.5 * KAPPA * curvature ** 2
    assert state.tension > SIGMA * 1.2           # the multiplier differs from sigma ...
    assert stress == pytest.approx(SIGMA, rel=1e-6)   # ... by the bending stress at the edge
    assert state.area == pytest.approx(STUDY.flat_area, rel=1e-9)
    assert state.outer_radius < STUDY.patch_radius


def test_force_and_displacement_control_agree():
    target = solve_height(STUDY, 4.0)
    guess = solve_height(STUDY, 4.4, guess=target)
    found = solve_force(STUDY, target.force, guess=guess)
    assert abs(found.height / target.height - 1) < 1e-6
    assert found.energy == pytest.approx(target.energy, rel=1e-6)


def test_convergence_in_tolerance():
    coarse = solve_height(STUDY, 6.0, tol=1e-8)
    fine = solve_height(STUDY, 6.0, guess=coarse, tol=5e-9)
    rel = abs(fine.force / coarse.force - 1)
    print(f"\nforce at h = 6 nm: {coarse.force:.10f} (tol 1e-8, {coarse.s.size} nodes), "
          f"{fine.force:.10f} (tol 5e-9, {fine.s.size} nodes), rel {rel:.1e}")
    assert fine.s.size > coarse.s.size
    assert rel < 1e-5


def test_solve_force_without_solution_raises():
    with pytest.raises(AxisymSolveError):
        solve_force(STUDY, 5 * F0)                # far beyond anything near the flat guess


@pytest.fixture(scope="module")
def study_trace():
    start = time.perf_counter()
    fractions = []
    states = trace_force_height(STUDY, 10.0, points=200, progress=fractions.append)
    elapsed = time.perf_counter() - start
    print(f"\nstudy-case trace (traction, R_p = 20, to 10 nm, 200 points): {elapsed:.2f} s, "
          f"{len(states)} states")
    return states, fractions


def test_study_trace(study_trace):
    states, fractions = study_trace
    heights = np.array([s.height for s in states])
    forces = np.array([s.force for s in states])
    assert len(states) >= 200
    assert heights[0] == 0.0 and forces[0] == 0.0
    assert heights[-1] == pytest.approx(10.0, rel=1e-10)
    assert np.all(np.diff(heights) > 0)
    chords = np.hypot(np.diff(heights) / R0, np.diff(forces) / F0)
    assert np.max(chords[:-1]) / np.min(chords[:-1]) < 1.05   # evenly spread (last one shortened)
    assert fractions[-1] == 1.0 and all(0.0 <= f <= 1.0 for f in fractions)
    # the traced points are equilibria: re-solving at one height gives the same force
    check = solve_height(STUDY, heights[100], guess=states[90])
    assert check.force == pytest.approx(forces[100], rel=1e-7)
    for h in (2.0, 4.0, 6.0, 8.0, 10.0):
        print(f"  h = {h:4.1f} nm  F = {np.interp(h, heights, forces):.4f} pN")


def test_radius_at_height_on_known_profile():
    state = solve_height(STUDY, 2.0)
    # the profile starts at the hole edge at the full height ...
    assert state.radius_at_height(2.0) == pytest.approx(STUDY.hole_radius, abs=1e-9)
    # ... and reaches z = 0 only at the outer edge
    assert state.radius_at_height(0.0) == pytest.approx(state.outer_radius, rel=1e-9)
    with pytest.raises(ValueError):
        state.radius_at_height(3.0)


# --------------------------------------------------------------------------
# continuation helper, on a known curve: the unit circle x² + y² = 1
# --------------------------------------------------------------------------
def _circle_corrector(fail_above=None):
    def correct(last, previous, tangent, step):
        if fail_above is not None and step > fail_above:
            raise CorrectionFailed("step too long")
        # intersection of the circle with the line tangent·(x − last) = step, nearest the predictor
        predictor = last.coords + step * tangent
        x = predictor / np.linalg.norm(predictor)
        for _ in range(30):                       # Newton on [x² + y² − 1, τ·(x − x_last) − Δs]
            g = np.array([x @ x - 1.0, tangent @ (x - last.coords) - step])
            jac = np.array([2 * x, tangent])
            x = x - np.linalg.solve(jac, g)
        return CurvePoint(x, None), True
    return correct


def test_continuation_passes_folds_of_a_circle():
    start = [CurvePoint(np.array([1.0, 0.0])), CurvePoint(np.array([math.cos(0.01), math.sin(0.01)]))]
    points = pseudo_arclength(start, _circle_corrector(), lambda p: p.coords[1] < 0 and p.coords[0] > 0,
                              step=0.01, step_min=1e-6, step_max=0.1)
    coords = np.array([p.coords for p in points])
    assert np.allclose(np.hypot(coords[:, 0], coords[:, 1]), 1.0, atol=1e-12)
    assert coords[:, 0].min() < -0.99              # went round both folds in x (x = 1 and x = −1)
    steps = np.linalg.norm(np.diff(coords, axis=0), axis=1)
    assert steps.max() == pytest.approx(0.1, rel=0.02)   # grew up to step_max


def test_continuation_gives_up_cleanly():
    start = [CurvePoint(np.array([1.0, 0.0])), CurvePoint(np.array([math.cos(0.01), math.sin(0.01)]))]
    with pytest.raises(ContinuationError) as info:
        pseudo_arclength(start, _circle_corrector(fail_above=0.0), lambda p: False,
                         step=0.01, step_min=1e-4, step_max=0.1)
    assert len(info.value.points) == 2             # nothing unconverged was recorded
