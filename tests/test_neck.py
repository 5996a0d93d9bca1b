"""Tests of solvers/axisym_neck.py (axisymmetric collar constriction) and the neck_constriction study.

Exact references (design note §4): a cylinder of radius R = √(κ/2σ) under
tension σ is an equilibrium with axial force 2π√(2σκ) = 50.27 pN and bending
energy πκL/R; a catenoid (H ≡ 0) is an equilibrium at zero load for any
tension; a sphere at zero pressure and tension has bending energy 8πκ (4πκ per
hemisphere).  Fold locations pinned below are what the solver finds
(`tests/test_neck.py::test_folds_*` print them; rerun with ``-s``).
"""
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from solvers.axisym_neck import (Collar, NeckSetup, catenoid_ends, solve_load,  # noqa: E402
                                 solve_radius, trace_constriction, unpinched)

KAPPA, SIGMA = 160.0, 0.2          # pN nm (standard; the study's 320), pN/nm
TOL = 1e-6                         # the shipped configs' solve_bvp tolerance
F0 = 2 * math.pi * math.sqrt(2 * SIGMA * KAPPA)

TUBE = NeckSetup(case="tube", collar=Collar(position=50.0))
CAP = NeckSetup(case="cap", tension="area", collar=Collar(position=0.0, measure="arclength"))
BASE = NeckSetup(case="base", length=80.0, outer_radius=60.0, collar=Collar(position=12.5))
TUBULE = {where: NeckSetup(case="tubule", length=100.0, outer_radius=60.0, collar=Collar(position=z))
          for where, z in (("cap", 90.0), ("tube", 50.0), ("base", 12.5))}


def _walk(setup, radii, tol=TOL):
    """Displacement control along radii (nm) from the unpinched shape; the last state."""
    state = unpinched(setup, tol)
    for r in radii:
        state = solve_radius(setup, r, guess=state, tol=tol)
    return state


# --------------------------------------------------------------------------
# exact solutions
# --------------------------------------------------------------------------
def test_unpinched_tube_is_the_exact_cylinder():
    ref = unpinched(TUBE, TOL)
    assert ref.collar_radius == pytest.approx(20.0, rel=1e-10)
    assert ref.axial_force == pytest.approx(F0, rel=1e-10)                      # 50.27 pN
    assert ref.bending_energy == pytest.approx(math.pi * KAPPA * 100.0 / 20.0, rel=1e-10)
    # back from a constricted state: displacement control at r = R gives zero load
    pinched = _walk(TUBE, [18.0])
    back = solve_radius(TUBE, 20.0, guess=pinched, tol=TOL)
    scale = KAPPA / TUBE.length_unit ** 2                                      # load unit κ/ℓ² (pN/nm)
    print(f"\ntube back at R: load {back.line_load:.3e} pN/nm (from {pinched.line_load:.4f} at 18 nm)")
    assert abs(back.line_load) < 10 * TOL * scale
    assert np.max(np.abs(back.r - 20.0)) < 1e-6 * 20.0


def test_catenoid_is_an_equilibrium_at_zero_load():
    waist = 15.0
    setup = NeckSetup(case="tube", ends=catenoid_ends(waist, 0.0, 20.0), collar=Collar(position=10.0))
    r_collar = waist * math.cosh(10.0 / waist)
    pinched = _walk(setup, [r_collar - 1.0])
    state = solve_radius(setup, r_collar, guess=pinched, tol=TOL)
    scale = KAPPA / setup.length_unit ** 2
    print(f"\ncatenoid: load {state.line_load:.3e} pN/nm (pinched {pinched.line_load:.4f}); "
          f"max |H| {np.max(np.abs(state.H)):.2e} 1/nm; bending {state.bending_energy:.2e} pN nm")
    assert abs(pinched.line_load) > 0.01                       # the perturbed state is loaded ...
    assert abs(state.line_load) < 10 * TOL * scale             # ... the catenoid is not
    assert np.max(np.abs(state.H)) < 1e-5 / setup.length_unit
    assert np.allclose(state.r, waist * np.cosh(state.z / waist), rtol=1e-6)


def test_unpinched_cap_is_the_hemisphere():
    ref = unpinched(CAP, TOL)
    assert ref.collar_radius == pytest.approx(20.0, rel=1e-8)
    # the spherical zone from the rim to the pole hole r = ε: 4πκ·√(1 − (ε/R)²)
    zone = math.sqrt(1 - (CAP.hole_radius / 20.0) ** 2)
    assert ref.bending_energy == pytest.approx(4 * math.pi * KAPPA * zone, rel=1e-8)
    assert np.allclose(np.hypot(ref.r, ref.z), 20.0, rtol=1e-7)
    assert np.max(np.abs(ref.tension)) < 1e-8                 # zero pressure needs zero tension


# --------------------------------------------------------------------------
# convergence and consistency
# --------------------------------------------------------------------------
@pytest.mark.parametrize("setup, radii", [(TUBE, [17.5, 15.0]), (CAP, [17.5, 15.0]),
                                          (BASE, [31.0, 28.0, 25.0])], ids=["tube", "cap", "base"])
def test_load_converges_under_tolerance_halving(setup, radii):
    coarse = _walk(setup, radii, tol=TOL)
    fine = _walk(setup, radii, tol=TOL / 2)
    finer = _walk(setup, radii, tol=TOL / 100)
    rel = abs(fine.line_load / coarse.line_load - 1)
    rel_100 = abs(finer.line_load / coarse.line_load - 1)
    print(f"\n{setup.case} at r = {radii[-1]} nm: load {coarse.line_load:.10f} (tol {TOL:g}, "
          f"{coarse.s.size} nodes), {fine.line_load:.10f} (tol/2, {fine.s.size}), "
          f"{finer.line_load:.10f} (tol/100, {finer.s.size}); rel {rel:.1e}, {rel_100:.1e}")
    assert rel < 1e-3 and rel_100 < 1e-3
    assert finer.s.size > coarse.s.size


BASE_FIXED = replace(BASE, tube_end="fixed")
BASE_SPATIAL = replace(BASE, tube_end="fixed", collar=replace(BASE.collar, measure="spatial"))


@pytest.mark.parametrize("setup, radius", [(TUBE, 12.0), (CAP, 12.0), (BASE, 28.0), (BASE_FIXED, 28.0),
                                           (BASE_SPATIAL, 28.0)],
                         ids=["tube", "cap", "base", "base-fixed-end", "base-spatial-band"])
def test_force_and_displacement_control_agree(setup, radius):
    target = _walk(setup, np.linspace(unpinched(setup, TOL).collar_radius, radius, 6)[1:])
    near = solve_radius(setup, radius + 0.3, guess=target, tol=TOL)
    found = solve_load(setup, target.line_load, guess=near, tol=TOL)
    assert found.collar_radius == pytest.approx(radius, rel=1e-6)
    assert found.energy == pytest.approx(target.energy, rel=1e-6)


def test_base_fixed_tube_end_holds_the_unpinched_radius():
    """tube_end = "fixed" (the study's 3D base): the same unpinched shape as the free end, whose radius it then
    holds while the free end's moves out; holding it stiffens the neck (measured +3.3 % at 15 nm)."""
    from solvers.axisym_neck import base_end_radius

    free, fixed = unpinched(BASE, TOL), unpinched(BASE_FIXED, TOL)
    assert fixed.bending_energy == pytest.approx(free.bending_energy, rel=1e-7)    # measured 5e-9 at TOL
    assert fixed.r[-1] == pytest.approx(base_end_radius(BASE_FIXED), rel=1e-12)   # held
    assert fixed.r[-1] == pytest.approx(free.r[-1], rel=1e-7)                     # free at TOL: 7e-9
    a = _walk(BASE, [28.0, 24.0, 20.0, 17.0, 15.0])
    b = _walk(BASE_FIXED, [28.0, 24.0, 20.0, 17.0, 15.0])
    assert b.r[-1] == pytest.approx(base_end_radius(BASE_FIXED), rel=1e-9)
    assert a.r[-1] > free.r[-1] + 1.0                   # the free end widens by 2.4 nm
    assert b.line_load > 1.02 * a.line_load


CAP_CLAMPED = NeckSetup(case="cap", hole_radius=1.0, tension="area", rim="clamped",
                        collar=Collar(height=1.0, position=10.0, measure="spatial", direction="normal"))


def test_cap_on_a_clamped_rim_holds_its_rim():
    """rim = "clamped" (the 3D cap on a clamped rim, the collar at z = 10 nm): unpinched, the hemisphere
    (collar radius √(R² − z_c²), Λ = 0); squeezed, the rim keeps r = R while the area stays fixed, and the
    tension turns compressive (the cap's area must go above the collar: Λ = −1.46 pN/nm at 15 nm)."""
    from solvers.axisym_neck import _reference_area

    free = unpinched(CAP_CLAMPED, TOL)
    assert free.collar_radius == pytest.approx(math.sqrt(20.0 ** 2 - 10.0 ** 2), rel=1e-8)
    assert abs(free.edge_tension) < 1e-8
    state = _walk(CAP_CLAMPED, [17.0, 16.0, 15.0])
    assert state.r[0] == pytest.approx(20.0, rel=1e-10) and state.z[0] == pytest.approx(0.0, abs=1e-10)
    area = 2 * math.pi * CAP_CLAMPED.length_unit ** 2 * _reference_area(CAP_CLAMPED)
    assert state.area == pytest.approx(area, rel=1e-6)
    assert state.edge_tension == pytest.approx(-1.4622, rel=1e-3)
    with pytest.raises(ValueError, match="rim = 'clamped' is for the cap"):
        replace(TUBE, rim="clamped")


def test_cap_pole_held_keeps_its_normal():
    """pole = "held" (the 3D cap's held normal at its 1 nm hole): ψ stays the hemisphere's π − asin(ε/R) at
    the hole while the smooth pole's turns (the line load at 16 nm +0.35 %); the hemisphere is the unpinched
    shape of both."""
    held = replace(CAP_CLAMPED, pole="held")
    psi_hole = math.pi - math.asin(1.0 / 20.0)
    assert unpinched(held, TOL).psi[-1] == pytest.approx(psi_hole, abs=1e-9)
    squeezed = {pole: _walk(replace(CAP_CLAMPED, pole=pole), [17.0, 16.0]) for pole in ("smooth", "held")}
    assert squeezed["held"].psi[-1] == pytest.approx(psi_hole, abs=1e-9)
    assert abs(squeezed["smooth"].psi[-1] - psi_hole) > 1e-2        # measured 0.029 rad at 16 nm
    with pytest.raises(ValueError, match="pole = 'held' is for the cap"):
        replace(TUBE, pole="held")


def test_spatial_band_jacobian_and_tube_limit():
    """The "spatial" band φ(z − z_c) (the 3D ALE collar): the shape equations' analytic Jacobian matches
    central differences on a squeezed base; on a tube, whose meridian is vertical under the band, it loads
    the neck as the arc-length band does (−7e-6 relative at 17 nm)."""
    from solvers import axisym_neck as an

    state = _walk(BASE_SPATIAL, [28.0, 25.0])
    prob = an._Problem(BASE_SPATIAL, "force", pressure=state.pressure * BASE.length_unit ** 3 / BASE.kappa)
    fun, jac = an._rhs(prob)
    t, y, p = state.sol.t, state.sol.y, np.array(state.sol.lengths)
    dfdy, dfdp = jac(t, y, p)
    eps = 1e-7
    for i in range(y.shape[0]):
        up, down = y.copy(), y.copy()
        up[i] += eps
        down[i] -= eps
        assert np.abs((fun(t, up, p) - fun(t, down, p)) / (2 * eps) - dfdy[:, i]).max() < 1e-7 * np.abs(dfdy).max()
    for k in range(len(p)):
        up, down = p.copy(), p.copy()
        up[k] += eps
        down[k] -= eps
        assert np.abs((fun(t, y, up) - fun(t, y, down)) / (2 * eps) - dfdp[:, k]).max() < 1e-7 * np.abs(dfdp).max()
    spatial = replace(TUBE, collar=replace(TUBE.collar, measure="spatial"))
    a, b = solve_radius(TUBE, 17.0, tol=TOL), solve_radius(spatial, 17.0, tol=TOL)
    assert b.line_load == pytest.approx(a.line_load, rel=1e-4)
    assert b.line_load != a.line_load
    # on the sloped base the band is wider in arc length: the same radius needs less pressure
    assert _walk(BASE_SPATIAL, [28.0]).line_load < 0.9 * _walk(BASE_FIXED, [28.0]).line_load


def test_energy_grows_with_the_work_of_the_collar():
    """Bending energy and the collar work are consistent: the tube stiffens (load rises with constriction)."""
    a = _walk(TUBE, [17.0, 15.0])
    b = solve_radius(TUBE, 14.0, guess=a, tol=TOL)
    assert b.line_load > a.line_load > 0
    assert b.bending_energy > a.bending_energy > unpinched(TUBE, TOL).bending_energy


# --------------------------------------------------------------------------
# folds: what the solver finds (regression; see the module docstring)
# --------------------------------------------------------------------------
def _trace(setup):
    curve = trace_constriction(setup, 5.0, points=100, tol=TOL)
    for lp in curve.limits:
        print(f"\n{setup.case}: {lp.kind} limit point: radius {lp.collar_radius:.4f} nm, "
              f"load {lp.line_load:.6f} pN/nm, energy {lp.energy:.3f} pN nm (near point {lp.index})")
    return curve


def _check_curve(curve):
    assert len(curve.states) >= 100
    assert curve.states[-1].collar_radius <= 5.0
    assert curve.stable[0]


def test_folds_cap_none():
    curve = _trace(CAP)
    _check_curve(curve)
    assert curve.limits == [] and all(curve.stable)
    assert np.all(np.diff(curve.line_load) > 0)


def test_folds_tube_none():
    curve = _trace(TUBE)
    _check_curve(curve)
    assert curve.limits == [] and all(curve.stable)
    assert np.all(np.diff(curve.line_load) > 0)


# base: with the collar at the H = 0 height (12.5 nm) the solver finds no fold; with the collar
# lower on the base (z = 6 nm, r0 = 39.2 nm) a snap-through: a load maximum then a minimum.
# Found by this test (run with -s) and benchmarks/neck.md.  Radius to 0.05 nm (parabola vertex
# through points ~0.3 nm apart), load to 1e-4 relative (stationary at the fold: second order).
BASE_LOW = NeckSetup(case="base", length=80.0, outer_radius=60.0, collar=Collar(position=6.0))
BASE_LOW_FOLDS = [("load", 33.3238, 0.322821), ("load", 12.4952, 0.263359)]


def test_folds_base_at_zero_mean_curvature_none():
    curve = _trace(BASE)
    _check_curve(curve)
    assert curve.limits == [] and all(curve.stable)


def test_folds_base_low_collar_snap_through():
    curve = _trace(BASE_LOW)
    _check_curve(curve)
    loads = [lp for lp in curve.limits if lp.kind == "load"]
    assert [lp.kind for lp in curve.limits] == [k for k, _, _ in BASE_LOW_FOLDS]
    for lp, (_, radius, load) in zip(loads, BASE_LOW_FOLDS):
        assert lp.collar_radius == pytest.approx(radius, abs=0.05)
        assert lp.line_load == pytest.approx(load, rel=1e-4)
    # unstable under force control exactly between the two folds
    first, second = loads[0].index, loads[1].index
    assert all(curve.stable[: first + 1]) and all(curve.stable[second + 1:])
    assert not any(curve.stable[first + 1: second + 1])
    assert loads[0].line_load > loads[1].line_load           # a maximum, then a minimum


@pytest.mark.slow
@pytest.mark.parametrize("where", ["cap", "tube", "base"])
def test_folds_whole_tubule(where):
    curve = _trace(TUBULE[where])
    _check_curve(curve)
    print(f"tubule {where}: {len(curve.limits)} limit points")
    assert [lp.kind for lp in curve.limits] == []


# free-height tubule (study Fig. S2): the tip carries the fixed axial force F of the unpinched
# 100 nm tubule, collar at the base.  What the solver finds (run with -s): the collar load never
# exceeds 0.0081 pN/nm in magnitude; the base constricts by at most 0.71 nm while the tip rises
# without bound; limit points (radius nm, load pN/nm): a load minimum (30.8643, -0.0080243), a
# radius minimum (30.6968, -0.0034015), a load maximum (30.7872, 0.0019709), a radius maximum
# (30.7941, 0.0017784), spiralling in to the infinitely long tube.  Load folds: radius to 0.05 nm,
# load to 1e-4 relative (as for the base); radius folds: radius to 1e-4 relative (stationary).
FREE_BASE = replace(TUBULE["base"], height="free")
FREE_BASE_LIMITS = [("load", 30.8643, -0.0080243), ("radius", 30.6968, -0.0034015),
                    ("load", 30.7872, 0.0019709), ("radius", 30.7941, 0.0017784)]
FREE_HEIGHT_MAX = 250.0            # nm, as in studies/configs/neck_whole_tubule_free.toml


def test_free_height_tubule_base_needs_almost_no_load():
    curve = trace_constriction(FREE_BASE, 5.0, points=100, tol=TOL, height_max=FREE_HEIGHT_MAX)
    ref, last = curve.reference, curve.states[-1]
    fixed_ref = unpinched(TUBULE["base"], TOL)
    for lp in curve.limits:
        print(f"\nfree tubule base: {lp.kind} limit point: radius {lp.collar_radius:.4f} nm, "
              f"load {lp.line_load:.7f} pN/nm, energy {lp.energy:.3f} pN nm (near point {lp.index})")
    # the start: the fixed-height tubule, its axial force now prescribed
    assert ref.axial_force == pytest.approx(fixed_ref.axial_force, rel=1e-8)
    assert ref.height == pytest.approx(100.0, rel=1e-6)
    assert [st.axial_force for st in curve.states] == pytest.approx([ref.axial_force] * len(curve.states), rel=1e-8)
    # the trace ends because the tip rose to height_max, not because the neck closed
    assert len(curve.states) >= 100
    assert last.height >= FREE_HEIGHT_MAX and last.collar_radius > 30.0
    assert np.all(np.diff([st.height for st in curve.states]) > 0)          # the tip only rises
    # at fixed force the 100 nm tether is unstable (its force falls with height, dF/dh < 0)
    assert not curve.stable[0]
    kinds = [lp.kind for lp in curve.limits]
    assert kinds == [k for k, _, _ in FREE_BASE_LIMITS]
    for lp, (kind, radius, load) in zip(curve.limits, FREE_BASE_LIMITS):
        if kind == "load":
            assert lp.collar_radius == pytest.approx(radius, abs=0.05)
            assert lp.line_load == pytest.approx(load, rel=1e-4)
        else:
            assert lp.collar_radius == pytest.approx(radius, rel=1e-4)
    # "almost no pressure": the fixed-height tubule needs > 10x the load at the deepest free constriction
    r_min = min(st.collar_radius for st in curve.states)
    fixed = _walk(TUBULE["base"], np.linspace(fixed_ref.collar_radius, r_min, 5)[1:])
    max_free = float(np.max(np.abs(curve.line_load)))
    print(f"\nfree: max |load| {max_free:.5f} pN/nm, deepest radius {r_min:.4f} nm; fixed height there: "
          f"{fixed.line_load:.5f} pN/nm; tip at {last.height:.1f} nm")
    assert fixed.line_load > 10 * max_free
    # the mechanism: the radial collar force lowers the tension of the tube above it (λ' = −f·a_s)
    # until the tube's own force 2π√(2λκ) equals the prescribed F; then the tube lengthens freely.
    # At a finite height (250 nm) the mid-tube tension is within 10 % of that drop (measured 7 %).
    lam_star = ref.axial_force ** 2 / (8 * math.pi ** 2 * KAPPA)
    mid = int(np.argmin(np.abs(last.z - 0.5 * last.height)))
    drop, predicted = SIGMA - last.tension[mid], SIGMA - lam_star
    print(f"tube tension drop {drop:.6f} pN/nm, predicted {predicted:.6f}")
    assert drop == pytest.approx(predicted, rel=0.1)


# --------------------------------------------------------------------------
# the study driver, through the command line
# --------------------------------------------------------------------------
def test_neck_cap_config_runs(tmp_path):
    import json

    from constrict import cli

    out = tmp_path / "run"
    rc = cli.main(["run", "neck_cap", "--set", "continuation.points=20", "--set", "continuation.radius_min=15",
                   "--outdir", str(out), "-q"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["cases"]["cap"]["points"] >= 20
    assert (out / "series_cap.csv").exists()
    # the revolved surfaces at the saved points, one XDMF series (time = constriction)
    from constrict.fields import read_series

    profiles = sorted((out / "profiles").glob("cap_*.csv"))
    steps = list(read_series(out / "fields" / "cap.xdmf"))
    assert len(steps) == len(profiles) >= 2 and steps[0][0] == 0.0
    assert all(s.cell_type == "quad" and "mean_curvature_per_nm" in s.point_data for _, s in steps)
    assert {p.name for p in (out / "figures").glob("*.png")} >= {"load_constriction.png", "stiffness.png",
                                                                "energy.png", "shapes_cap.png"}


def test_base_study_traces_a_bounded_mesh():
    """neck_base_study (area fixed, end height free, the study's area band) traced to 2.5 nm of
    constriction: before the memory fix its coarse pass grew solve_bvp's mesh to 60,000 nodes (> 15 GB).
    Bounds: < 2,000 nodes (measured ≤ 600 on this stretch) and < 20 s (measured ~3 s).  The physics
    of the stretch: the tension above the band drops by the tangential part of the radial force,
    radial load × |cos ψ_c| (within 2 %: the band has a finite width over which ψ varies; measured
    < 1 %), and the area-fixed tube end retracts."""
    import time

    from constrict.config import load_config
    from studies.neck_constriction import setup_for

    cfg = load_config("neck_base_study")
    setup = setup_for(cfg, "base")
    start = time.perf_counter()
    curve = trace_constriction(setup, 28.5, points=20, tol=cfg.continuation.tol)
    elapsed = time.perf_counter() - start
    nodes = max(st.sol.t.size for st in curve.states)
    last = curve.states[-1]
    j = int(np.argmin(np.abs(last.s - last.sol.lengths[0] * setup.length_unit)))
    drop = last.tension[0] - last.tension[-1]
    print(f"\nbase study to r_c {last.collar_radius:.3f} nm: {len(curve.states)} points, {elapsed:.1f} s, "
          f"{nodes} nodes; tension drop {drop:.4f} vs {last.radial_load * abs(math.cos(last.psi[j])):.4f}; "
          f"end height {last.height:.2f} nm")
    assert curve.stop == "collar radius" and last.collar_radius <= 28.5
    assert nodes < 2000 and elapsed < 20.0
    assert drop == pytest.approx(last.radial_load * abs(math.cos(last.psi[j])), rel=0.02)
    assert last.height < curve.reference.height - 5.0
