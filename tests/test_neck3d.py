"""The 3D neck constriction on the generic shell model (solvers/shell3d.py, studies/neck3d.py).

Checks: the conformal chart of a profile, the ring's Fourier analysis, the
unpinched tube as a discrete equilibrium, the stability count on states of
known verdict, radius control (bordered Newton) against pressure control at
the same state, and the 3D line load against the axisymmetric model of the
same problem (area-fixed tube, material band). One process against two:
tests/test_neck3d_parallel.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from constrict.config import load_config
from geometry import surfaces
from solvers import shell3d


def test_fourier_amplitudes_of_a_known_ring():
    """r(θ) = 5 (1 + 0.01 cos 2θ + 0.003 sin 5θ) on unevenly spaced angles (a ring's nodes: spacing
    2π/1000, each moved by up to 30 % of it): the amplitudes come back."""
    rng = np.random.default_rng(1)
    n = 1000
    theta = (np.arange(n) + rng.uniform(-0.3, 0.3, n)) * 2 * math.pi / n - math.pi
    r = 5.0 * (1 + 0.01 * np.cos(2 * theta) + 0.003 * np.sin(5 * theta))
    amp = shell3d.fourier_amplitudes(theta, r)
    assert amp[2] == pytest.approx(0.005, rel=1e-3)      # |c_n|/c_0 with r = c_0 + Σ c_n e^{inθ}: half the cosine
    assert amp[5] == pytest.approx(0.0015, rel=1e-3)
    for n in (1, 3, 4, 6):
        assert amp[n] < 1e-5


def test_stable_path_is_compared_with_the_round_one_past_its_first_unstable_state():
    """compare_paths: only the stable path's radii at or below the round path's first unstable state are
    compared; at a radius both paths have, the round state's own values; between two of its radii, the
    linear interpolation; the energy rise is measured from each path's unpinched state, in the internal
    energy where the rows have it, continued across remeshes where they have that."""
    from studies.neck3d import compare_paths

    def row(radius, load, energy, stable=1):
        return {"collar_radius_nm": radius, "line_load_pN_per_nm": load, "bending_energy_pNnm": energy,
                "stable": stable}

    round_rows = [row(20.0, 0.0, 1000.0), row(19.5, 2.0, 1100.0), row(19.0, 4.0, 1300.0, 0), row(18.5, 6.0, 1500.0, 0)]
    stable_rows = [row(20.0, 0.0, 1000.0), row(19.5, 2.0, 1100.0), row(19.0, 3.0, 1250.0), row(18.75, 4.0, 1320.0)]
    out = compare_paths(round_rows, stable_rows)
    assert [e["collar_radius_nm"] for e in out] == [19.0, 18.75]
    at, between = out
    assert not at["interpolated"] and at["line_load_pN_per_nm_ratio"] == pytest.approx(0.75, rel=1e-12)
    assert at["energy_rise_ratio"] == pytest.approx(250.0 / 300.0, rel=1e-12)
    assert between["interpolated"] and between["round_line_load_pN_per_nm"] == pytest.approx(5.0, rel=1e-12)
    assert between["bending_energy_pNnm_ratio"] == pytest.approx(1320.0 / 1400.0, rel=1e-12)
    assert between["energy_rise_ratio"] == pytest.approx(320.0 / 400.0, rel=1e-12)
    assert compare_paths(round_rows[:2], stable_rows) == []          # a round path that stays stable: nothing
    assert at["energy_key"] == "bending_energy_pNnm"
    for rows in (round_rows, stable_rows):           # with the internal energy (ALE), its rise is compared
        for r in rows:
            r["internal_energy_pNnm"] = 2.0 * r["bending_energy_pNnm"]
    at = compare_paths(round_rows, stable_rows)[0]
    assert at["energy_key"] == "internal_energy_pNnm" and at["round_internal_energy_pNnm"] == 2600.0
    assert at["energy_rise_ratio"] == pytest.approx(500.0 / 600.0, rel=1e-12)
    # a remesh of the stable path at 19.5 nm that raised the discrete energy by 40: its continued energy
    # (the jump taken out) is compared
    for rows, jumps in ((round_rows, (0, 0, 0, 0)), (stable_rows, (0, 0, 40.0, 40.0))):
        for r, jump in zip(rows, jumps):
            r["internal_energy_continued_pNnm"] = r["internal_energy_pNnm"] - jump
    at = compare_paths(round_rows, stable_rows)[0]
    assert at["energy_key"] == "internal_energy_continued_pNnm"
    assert at["energy_rise_ratio"] == pytest.approx(460.0 / 600.0, rel=1e-12)


def test_axisym_twin_solves_at_the_radius_asked():
    """The series' axisymmetric comparison (studies/neck3d.py ``AxisymTwin``) is the shape equation solved
    at the 3D collar radius, not the traced curve interpolated: at 19.5 nm it agrees with a solve from the
    unpinched state to 1e-6 (its tolerance), where the curve's neighbouring points (20 and 16.4 nm on the ALE twin traced to
    2 nm: spaced by the arc length of the (radius, load) curve, whose load grows to 24 pN/nm) interpolated
    linearly miss it by more than 10 % (measured +19 %); outside the traced radii it is nan."""
    from solvers.axisym_neck import solve_radius
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"'])
    twin = neck3d.AxisymTwin.traced(cfg, 2.0, points=60, tol=1e-6)   # as a run to 2 nm traces it
    exact = solve_radius(twin.setup, 19.5, guess=twin.states[0], tol=1e-8).line_load
    assert twin.line_load(19.5) == pytest.approx(exact, rel=1e-6)      # the twin solves at tol 1e-6
    i = int(np.flatnonzero(twin.radii >= 19.5)[-1])            # the curve's points about 19.5 nm: i, i + 1
    linear = np.interp(19.5, twin.radii[[i + 1, i]], [twin.states[i + 1].line_load, twin.states[i].line_load])
    print(f"19.5 nm: solved {exact:.6f}, interpolated between {twin.radii[i]:.2f} and {twin.radii[i + 1]:.2f} nm "
          f"{linear:.6f} pN/nm")
    assert abs(linear / exact - 1.0) > 0.1
    assert math.isnan(twin.line_load(1.0))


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
    """At zero collar load the start state is converged (‖F‖ below the Newton tolerance, with the
    shear reference of its last relaxation pass) and is the cylinder: collar radius within 0.1 % of
    R (measured −0.054 % on this coarse mesh: the discretisation and the stabilisation's tangential
    creep over the relaxation passes), no area error, and the axial force of the exact tube
    πκ/R + 2πσR = 50.27 pN within 0.5 % (measured −0.28 %: the reaction includes the stabilisation's
    axial, i.e. tangential, force). The ring's azimuthal modes stay below 5e-4 (measured 2.1e-4: the creep
    of the tangentially projected stabilisation is not axisymmetric; the full shear leaves 1e-6)."""
    cfg, model, start = quick_tube
    model.restore(start)
    assert model.residual_norm() < cfg.fem.newton_atol
    rec = model.record()
    assert rec["collar_radius_nm"] == pytest.approx(cfg.geometry.radius, rel=1e-3)
    assert max(rec[f"mode{n}_amplitude"] for n in range(1, 7)) < 5e-4
    # a round ring on the axis: its centroid within 2·(n = 1 amplitude)·R, its half least width that of
    # the ring's polygon of nodes (R cos(π/N) flat to flat, up to R)
    assert rec["ring_centre_offset_nm"] < 2 * 5e-4 * cfg.geometry.radius
    nodes = model.comm.allreduce(len(model._ring_points()))
    polygon = cfg.geometry.radius * math.cos(math.pi / nodes)
    assert polygon * (1 - 1e-3) <= rec["ring_half_min_width_nm"] <= cfg.geometry.radius * (1 + 1e-3)
    assert abs(rec["area_error"]) < 1e-8
    exact = math.pi * cfg.membrane.kappa / cfg.geometry.radius + 2 * math.pi * cfg.membrane.sigma * cfg.geometry.radius
    assert rec["axial_force_pN"] == pytest.approx(exact, rel=5e-3)


def test_radius_and_pressure_control_land_on_the_same_state(quick_tube):
    """Radius control to r_c = 19 nm gives a pressure; pressure control at that pressure, from the
    same start, gives r_c = 19 nm and the same bending energy. Both in one 1 nm step, with 8
    relaxation passes: what each path leaves of the stabilisation's bias decays with the passes
    (measured: the two land 0.071 nm apart after 3 passes, 0.0045 nm after 8, 0.0011 nm after 12;
    bending energies 1.5e-3, 9.7e-5 apart after 3, 8), so the default 3 passes leave a
    path-dependent bias, and it is the stabilisation's, not the controls'. The nodes may still
    differ by the tangential creep (no work): the physical measures are compared."""
    cfg, model, start = quick_tube
    model.relax_passes, model.relax_rtol = 8, 1e-9
    model.restore(start)
    model.set_control("radius")
    result = model.solve_at(19.0)
    assert result.converged, result.reason_name
    pressure = float(model.collar.pressure.value)
    by_radius = model.record()
    model.restore(start)
    model.set_control("pressure")
    result = model.solve_at(pressure)
    assert result.converged, result.reason_name
    by_pressure = model.record()
    assert by_pressure["collar_radius_nm"] == pytest.approx(19.0, abs=6e-3)
    assert by_pressure["bending_energy_pNnm"] == pytest.approx(by_radius["bending_energy_pNnm"], rel=2e-4)
    assert by_pressure["pinch_radius_nm"] == pytest.approx(by_radius["pinch_radius_nm"], abs=6e-3)
    model.relax_passes, model.relax_rtol = cfg.fem.relax_passes, cfg.fem.relax_rtol


def test_stability_count_of_the_unpinched_tube_and_of_a_negative_tension(quick_tube):
    """The inertia test (solvers/stability.py) on states of known verdict.

    The unpinched tube is a stable equilibrium: the tangent has exactly as many negative pivots as
    tension rows (λ dofs), plus one under radius control (the bordered constraint). Its lowest
    constrained mode is the sideways (n = 1) bending of the clamped tube, a translation-like motion
    of the cross-sections: half normal, half tangential (normal fraction 0.503 measured), θ > 0,
    a nearly degenerate pair (measured by SLEPc 6.40987e-3 and 6.41113e-3 pN/nm³; the inverse
    iteration, which mixes the two, 6.41048e-3).
    With the tension made strongly negative (λ = −2 pN/nm everywhere, ten times the tension's
    magnitude, compressive) the surface has energy-lowering area-preserving motions:
    measured 3 negative pivots beyond the constraints. λ = −0.5 pN/nm is still held by the bending
    stiffness (measured stable)."""
    cfg, model, start = quick_tube
    model.restore(start)
    model.set_control("pressure")
    inertia = model.stability()
    assert inertia.stable and inertia.expected == model.V_l.dofmap.index_map.size_global
    mode, shape = model.lowest_mode()
    assert mode.value > 0 and mode.residual < 1e-3
    assert shape["mode_number"] == 1 and shape["normal_fraction"] == pytest.approx(0.5, abs=0.02)
    # SLEPc's shift-invert finds the same softest pair (cos and sin), independently of the inverse iteration
    pair = model.softest_modes(count=2)
    assert [m["mode_number"] for m in pair] == [1, 1]
    for m in pair:
        assert m["theta"] == pytest.approx(mode.value, rel=1e-3)
    model.set_control("radius")
    bordered = model.stability()
    assert bordered.stable and bordered.expected == inertia.expected + 1
    assert model.lowest_mode()[0].value == pytest.approx(mode.value, rel=1e-3)   # the n = 1 mode leaves the ring's mean radius
    model.set_control("pressure")
    model.w.x.array[model.map_l] = -2.0
    compressed = model.stability()
    assert not compressed.stable and compressed.excess >= 1
    model.w.x.array[model.map_l] = -0.5
    assert model.stability().stable
    model.restore(start)


@pytest.mark.slow       # 2.5 min (a second Lagrangian build and solve); the default run was 20 min in CI
def test_turning_the_mesh_about_the_axis_changes_no_metric(quick_tube):
    """The chart geometry turned by 37° before meshing gives another mesh of the same surface (the
    circles' seams move: 5068 cells against 5032); one radius-control step to r_c = 19 nm on each
    changes no metric by more than the issue's 0.5 % (measured on Debian 12: line load −0.045 %,
    bending energy −0.002 %, pinch radius +0.014 %, axial force +0.054 %, softest θ −0.015 %), and
    both are stable with the same softest mode (n = 1)."""
    import dataclasses

    from studies import neck3d

    cfg, model, start = quick_tube
    turned_cfg = dataclasses.replace(cfg, fem=dataclasses.replace(cfg.fem, mesh_rotation=37.0))
    turned = neck3d.build_model(turned_cfg)
    assert turned.solve_at(0.0).converged
    records = []
    for m in (model, turned):
        if m is model:
            m.restore(start)
        m.set_control("radius")
        result = m.solve_at(19.0)
        assert result.converged, result.reason_name
        rec = m.record()
        inertia = m.stability()
        mode, shape = m.lowest_mode()
        rec.update(stable=inertia.stable, theta=mode.value, n=shape["mode_number"])
        records.append(rec)
    model.restore(start)
    base, other = records
    assert other["stable"] and base["stable"] and other["n"] == base["n"] == 1
    for key in ("line_load_pN_per_nm", "bending_energy_pNnm", "pinch_radius_nm", "axial_force_pN", "theta"):
        assert other[key] == pytest.approx(base[key], rel=5e-3), (key, base[key], other[key])


@pytest.mark.slow       # 5 min on the Lagrangian shell; the ALE twins of the default run: test_base3d, test_cap3d
def test_line_load_matches_the_axisymmetric_model(quick_tube):
    """Before any loss of symmetry the 3D line load at fixed collar radius is the axisymmetric one of
    the same problem (area-fixed tube, the same material band) within 2 % on the quick mesh at
    r_c = 18 and 17 nm (measured +1.73 % and +1.14 %; +2.42 % at 19 nm, where the error is largest,
    and +0.74 % at 19 nm on the default mesh: benchmarks/neck3d.md), and the ring stays round."""
    from solvers.axisym_neck import trace_constriction
    from solvers.continuation import StepRules, natural_parameter
    from studies import neck3d

    cfg, model, start = quick_tube
    curve = trace_constriction(neck3d.axisym_setup(cfg), 16.5, points=40, tol=1e-8)
    r_axi = np.array([s.collar_radius for s in curve.states])[::-1]
    load_axi = curve.line_load[::-1]
    model.restore(start)
    model.set_control("radius")
    k = cfg.control
    rules = StepRules(k.initial_step, k.min_step, k.max_step, max_failures=k.max_failures)
    begin = model.ring_radius()
    for target in (18.0, 17.0):
        for _ in natural_parameter(model, begin, target, rules):
            pass
        begin = target
        rec = model.record()
        axi = float(np.interp(target, r_axi, load_axi))
        assert rec["collar_radius_nm"] == pytest.approx(target, abs=1e-8)
        assert rec["line_load_pN_per_nm"] == pytest.approx(axi, rel=0.02), (target, rec["line_load_pN_per_nm"], axi)
        assert rec["line_load_pN_per_nm"] > axi      # the 3D model is stiffer on this mesh (not by chance)
        assert max(rec[f"mode{n}_amplitude"] for n in range(1, 7)) < 5e-4


@pytest.mark.slow       # 100 s of flow on the Lagrangian shell (the default suite is long already)
def test_viscous_relaxation_returns_a_perturbed_stable_tube_to_its_equilibrium(quick_tube):
    """solvers/relaxation.py on a state of known answer: the unpinched tube is a stable equilibrium, so the
    viscous flow from it perturbed by an n = 2 bulge (0.3 nm, zero at the clamped ends) must end where it
    started: the frictionless solve converges, the state is stable, the collar ring is round again (n = 2
    amplitude back below 5e-4) and the cylinder's: collar radius within 0.1 % of R, as the unpinched state.
    The frictionless solve is the model's own (ShellModel.equilibrate, with its shear relaxation passes):
    without those passes the shear reference of the flow's last step held 4.8e-4 (Debian 12) and 7.8e-4
    (Debian 13) of n = 2; with them 8.6e-6 and 1.2e-5, collar radius 20.0014 and 20.0011 nm. The friction
    term's Jacobian is exact, so each implicit step converges in few Newton iterations (at most 6 asserted;
    measured 3-6)."""
    from solvers.relaxation import RelaxationRules, relax

    cfg, model, start = quick_tube
    model.restore(start)
    model.set_control("pressure")
    model.accept()
    X = model.X0.x.array.reshape(-1, 3)
    angle = np.arctan2(X[:, 1], X[:, 0])
    bulge = 0.3 * np.cos(2 * angle) * np.sin(math.pi * X[:, 2] / cfg.geometry.tube_length)
    radial = np.stack([np.cos(angle), np.sin(angle), np.zeros_like(angle)], axis=1)
    model.w.x.array[model.map_u] += (bulge[:, None] * radial).ravel()
    model.w.x.array[model.fixed_dofs] = start[0][model.fixed_dofs]
    perturbed = model.record()
    assert perturbed["mode2_amplitude"] > 5e-3
    result = relax(model, RelaxationRules(initial=1e-2), stable=False)
    assert result.converged, result.reason
    assert max(entry["iterations"] for entry in result.history) <= 6
    after = model.record()
    assert model.stability().stable
    assert after["mode2_amplitude"] < 5e-4
    assert after["collar_radius_nm"] == pytest.approx(cfg.geometry.radius, rel=1e-3)
    model.restore(start)
