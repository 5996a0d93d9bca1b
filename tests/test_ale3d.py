"""The 3D tube in ALE statics (solvers/ale3d.py) against exact results and its axisymmetric twin.

Marked slow: the ALE model takes 526 s to build cold at -O1, almost all of it compiling its Jacobian
(benchmarks/ale3d.md; solvers/ale3d.py says why), and its runs are minutes each: more than the default
test run can spend (fem.jacobian_blocks = 9 cuts the compile 3.8×, benchmarks/jit.md; the default run
has the CI mesh's buckling point, tests/test_buckling_ci.py). Run with
``.venv/bin/python -m pytest -m slow tests/test_ale3d.py``.

Checks: the unpinched tube is the exact equilibrium cylinder (R = √(κ/2σ) =
20 nm, axial force πκ/R + 2πσR = 50.27 pN) to its discretisation error; the
collar potential V_c is the weighted enclosed volume; the line load at
collar radius 15 nm agrees with the axisymmetric model of the same problem;
radius and pressure control land on the same state; the stability count of
the reduced tangent on states of known verdict, and the penalty tangent's
agreement where it has no tangential negatives.
"""
from __future__ import annotations

import math

import pytest

from constrict.config import load_config

pytestmark = pytest.mark.slow

KAPPA, SIGMA, R = 160.0, 0.2, 20.0
AXIAL_FORCE = math.pi * KAPPA / R + 2 * math.pi * SIGMA * R      # 50.265 pN


@pytest.fixture(scope="module")
def ale_tube():
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"'])
    model = neck3d.build_model(cfg)
    first = model.solve_at(0.0)
    assert first.converged, first.reason_name
    return cfg, model, model.save()


def drive_to(model, start, radius: float, step: float):
    """From the unpinched state ``start``, radius control to the collar radius ``radius`` (nm) in steps
    of at most ``step``."""
    from solvers.continuation import StepRules, natural_parameter

    model.restore(start)
    model.accept()
    model.set_control("radius")
    for _ in natural_parameter(model, model.ring_radius(), radius, StepRules(step, 0.01, step)):
        pass


def test_unpinched_ale_tube_is_the_equilibrium_cylinder(ale_tube):
    """At zero load: the residual at Newton's tolerance, the collar radius and the axial force of the
    exact tube within 0.05 % and 0.1 % (quick mesh; measured +0.003 % and +0.02 %, with the mid-edge
    nodes held by their rule; +0.18 % and +0.15 % without), no ovality above 1e-3 and the collar
    potential P V_c with V_c = πR²h (the band's weighted volume of the cylinder) within 1 %."""
    from solvers.newton import assemble_scalar

    cfg, model, start = ale_tube
    model.restore(start)
    assert model.residual_norm() < 1e-6
    assert model.ring_radius() == pytest.approx(R, rel=5e-4)
    assert model.axial_force() == pytest.approx(AXIAL_FORCE, rel=1e-3)
    shape = model.ring_shape()
    assert max(shape[f"mode{n}_amplitude"] for n in range(1, 7)) < 1e-3
    volume = assemble_scalar(model.scalar_forms["collar_volume"])
    assert volume == pytest.approx(math.pi * model.ring_radius() ** 2 * cfg.collar.height, rel=1e-2)


def test_ale_line_load_at_15nm_matches_the_axisymmetric_twin(ale_tube):
    """Radius control to a collar radius of 15 nm (steps of 1 nm): the 3D line load within 0.5 % of the
    axisymmetric model of the same problem (reservoir tension, normal band in z) at the same collar
    radius (measured −0.14 % on the quick mesh; +0.41 % without the mid-edge rule), the neck still
    round (n = 1..6 amplitudes < 1e-3);
    pressure control at that line load lands on the same collar radius within 1e-3 nm."""
    from solvers.axisym_neck import solve_radius
    from solvers.continuation import StepRules, natural_parameter
    from studies import neck3d

    cfg, model, start = ale_tube
    model.restore(start)
    model.set_control("radius")
    for _ in natural_parameter(model, model.ring_radius(), 15.0, StepRules(1.0, 0.01, 1.0)):
        pass
    radius, load = model.ring_radius(), model.collar.line_load
    axisym = solve_radius(neck3d.axisym_setup(cfg), radius).line_load
    assert load == pytest.approx(axisym, rel=5e-3)
    shape = model.ring_shape()
    assert max(shape[f"mode{n}_amplitude"] for n in range(1, 7)) < 1e-3
    model.set_control("pressure")
    again = model.solve_at(float(model.collar.pressure.value))
    assert again.converged
    assert model.ring_radius() == pytest.approx(radius, abs=1e-3)


def test_ale_tube_passes_the_old_stall_and_keeps_its_mesh_rule(ale_tube):
    """Radius control through 14.6 nm, where Newton stalled before the mid-edge rule, to 12 nm (steps
    of 0.5 nm): every step converges, the line load there is within 0.5 % of the axisymmetric twin
    (measured −0.13 %), and every free mid-edge node sits at its chord's midpoint, tangentially, to
    2 % of the chord (the rule balances the harmonic equation and the physics' tangential rows with
    a force k_e d: 0.01 nm at most here)."""
    import numpy as np

    from solvers.axisym_neck import solve_radius
    from studies import neck3d

    cfg, model, start = ale_tube
    drive_to(model, start, 12.0, 0.5)
    radius = model.ring_radius()
    assert radius == pytest.approx(12.0, abs=1e-6)
    axisym = solve_radius(neck3d.axisym_setup(cfg), radius).line_load
    assert model.collar.line_load == pytest.approx(axisym, rel=5e-3)
    rule = model.midedge_rule
    x = (rule.X0.x.array + rule.w.x.array).reshape(-1, 3)
    d = x[rule.mids] - 0.5 * (x[rule.ends[:, 0]] + x[rule.ends[:, 1]])
    tangential = np.linalg.norm(np.einsum("nij,nj->ni", rule._projectors(), d), axis=1)
    chord = np.linalg.norm(x[rule.ends[:, 1]] - x[rule.ends[:, 0]], axis=1)
    assert len(rule.mids) > 1000
    assert np.max(tangential / chord) < 2e-2, np.max(tangential / chord)


def test_ale_stability_count(ale_tube):
    """The reduced tangent (the default, no parameter): the unpinched tube is stable (negative pivots
    = the mesh rows, two per free node, plus the border under radius control); with the tension made
    −2 pN/nm it is not (bending, κq⁴ + σq² < 0, cannot hold wavenumbers below √(|σ|/κ) = 0.11/nm: the
    n = 1, 2 modes of the R = 20 nm tube). At a collar radius of 15 nm it is stable and its softest
    mode is the n = 1 pair, θ > 0. The penalty tangent agrees on the verdict there for k_t = 100 and
    10⁴ pN/nm³ (measured: it counts tangential negatives below 12 nm at k_t = 100, the reduced one none;
    benchmarks/ale3d.md)."""
    from solvers.continuation import StepRules, natural_parameter

    cfg, model, start = ale_tube
    model.restore(start)
    model.set_control("pressure")
    inertia = model.stability()
    free_nodes = inertia.expected // 2
    assert inertia.stable and inertia.expected == 2 * free_nodes and free_nodes > 5000
    model.set_control("radius")
    bordered = model.stability()
    assert bordered.stable and bordered.expected == inertia.expected + 1
    model.set_control("pressure")
    model.tension.value = -2.0
    try:
        assert not model.stability().stable
    finally:
        model.tension.value = SIGMA
    model.set_control("radius")
    for _ in natural_parameter(model, model.ring_radius(), 15.0, StepRules(1.0, 0.01, 1.0)):
        pass
    assert model.stability().stable
    mode, shape = model.lowest_mode(max_it=60)
    assert mode.value > 0 and shape["mode_number"] == 1
    model.set_stability_tangent("penalty")
    try:
        for k_t in (100.0, 1e4):
            model.tangential_stiffness.value = k_t
            assert model.stability().negative == 1
    finally:
        model.tangential_stiffness.value = cfg.fem.tangential_stiffness
        model.set_stability_tangent(cfg.fem.ale_stability)


def test_slaved_stretched_ale_tube_reaches_10nm():
    """With the mid-edge nodes slaved to their chords (the vertices solve the mesh energy's stationarity
    by the chain rule) and the chart stretched along the wide tube (fem.slaved_midedges,
    fem.mesh_equation = "stretched"), radius control reaches 10 nm in steps of 0.5 nm (the default
    mesh rules stop near 11 nm): every step converges, the line load at 10 nm is within 0.5 % of the
    axisymmetric twin (measured +0.015 %), the worst element quality stays above 0.55 (measured 0.628,
    against 0.505 with the harmonic chart), the chart stretch β is positive, and the unpinched radius
    is within 0.1 % of 20 nm (measured +0.072 %: slaving moves the vertices off the reference map)."""
    from solvers.axisym_neck import solve_radius
    from solvers.continuation import StepRules, natural_parameter
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"',
                                            "fem.slaved_midedges=true", 'fem.mesh_equation="stretched"'])
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    assert model.ring_radius() == pytest.approx(R, rel=1e-3)
    model.set_control("radius")
    for _ in natural_parameter(model, model.ring_radius(), 10.0, StepRules(0.5, 0.01, 0.5)):
        pass
    radius = model.ring_radius()
    assert radius == pytest.approx(10.0, abs=1e-6)
    rec = model.record(neck3d.NECK_WINDOW)
    axisym = solve_radius(neck3d.axisym_setup(cfg), radius).line_load
    assert rec["line_load_pN_per_nm"] == pytest.approx(axisym, rel=5e-3)
    assert rec["min_element_quality"] > 0.55
    assert rec["chart_stretch"] > 0.0


def test_remeshed_tube_keeps_its_state_and_its_twin(ale_tube):
    """Remeshing at a collar radius of 17 nm (solvers/remesh.py: a conformal chart of the current surface,
    the state moved onto it, the mid-edge nodes placed at their chords) and solving again at the same
    radius: Newton converges in at most 6 iterations, the ring is at the target, the line load moves
    by less than 0.5 % and stays within 0.5 % of the axisymmetric twin (measured, remeshed meshes with
    the mesh equation "normal": 0.235349 before, 0.235388 after against the twin's 0.235762, −0.175 % and
    −0.158 %; with "harmonic", slaved, +0.239 % after; on another machine of the same Debian 12, whose gmsh
    meshed the same charts otherwise, 0.235373 and 0.235421, quality 0.746, the same for the code before and
    after the fixed-area tension), the neck stays round (n = 1..6 < 1e-3), the new chart's modulus
    ln ρ_out is the surface's (1/2π)∫dA/r² within 0.5 %, and the new elements' least quality is above
    0.65 (measured 0.693; the old mesh's 0.742 here: a remesh pays off below 0.6, where the run makes
    it, e.g. 0.594 → 0.709 at 12.5 nm)."""
    import math

    from solvers import remesh
    from solvers.axisym_neck import solve_radius
    from solvers.newton import assemble_scalar
    from studies import neck3d

    cfg, model, start = ale_tube
    drive_to(model, start, 17.0, 1.0)
    before = model.collar.line_load
    new, _ = remesh.remesh(model, neck3d._size_of_distance(cfg), cfg.fem.neck_elements_around,
                           slaved_midedges=cfg.fem.remesh_slaved_midedges,
                           mesh_equation=cfg.fem.remesh_mesh_equation)
    result = new.solve_at(17.0)
    assert result.converged and result.iterations <= 6, (result.reason_name, result.iterations)
    assert new.ring_radius() == pytest.approx(17.0, abs=1e-6)
    assert new.collar.line_load == pytest.approx(before, rel=5e-3)
    axisym = solve_radius(neck3d.axisym_setup(cfg), 17.0).line_load
    print(f"line load (pN/nm): before {before:.6f}, remeshed {new.collar.line_load:.6f}, twin {axisym:.6f}; "
          f"{result.iterations} Newton iterations, quality {new.element_quality()['min_element_quality']:.3f}")
    assert new.collar.line_load == pytest.approx(axisym, rel=5e-3)
    shape = new.ring_shape()
    assert max(shape[f"mode{n}_amplitude"] for n in range(1, 7)) < 1e-3
    from constrict import compat

    kin = new._kinematics
    x = new.X0 + new.w
    modulus = assemble_scalar(compat.form(kin.area_density / (x[0] ** 2 + x[1] ** 2) / (2 * math.pi) * new._dx))
    assert math.log(new.chart.outer_radius / new.chart.inner_radius) == pytest.approx(modulus, rel=5e-3)
    assert new.element_quality()["min_element_quality"] > 0.65


ALE_QUICK = ["neck3d_tube_quick", "--set", 'fem.formulation="ale"', "--set", 'collar.direction="normal"',
             "--set", 'geometry.tension="reservoir"', "--set", "control.radius_min=18", "--set", "study.compare_axisym=false",
             "--set", "output.every=1", "--set", "output.figures=false"]


@pytest.mark.parametrize("options", [
    [],
    ["--set", "fem.slaved_midedges=true", "--set", 'fem.mesh_equation="stretched"'],
    ["--set", "fem.remesh_quality=0.99"],
], ids=["default", "slaved-stretched", "remeshed"])
def test_ale_two_processes_give_the_serial_curve(run_constrict, tmp_path, options):
    """`mpirun -n 2 constrict run neck3d_tube_quick` in ALE (to r_c = 18 nm) gives the serial series:
    the splitting field N̂ (an L2 projection solved by CG on the distributed mass matrix), the mesh
    equation, the mid-edge and ring rules (owned nodes, global indices), the reduced stability tangent
    (the saddle point with the mesh rows, its nest converted to AIJ) and, as an option, the slaved
    mesh equation (its row transfer reaches ghost vertices) and the stretched chart (β a global
    reduction) are partition-independent."""
    from series_check import assert_same_series, serial_and_parallel

    rows = serial_and_parallel(run_constrict, ALE_QUICK + options, tmp_path)
    assert_same_series(rows[1], rows[2])
    assert float(rows[2][-1]["collar_radius_nm"]) == pytest.approx(18.0, abs=1e-6)   # the last target


def test_fresh_mesh_of_a_narrow_neck_moves_along_the_normal(ale_tube):
    """A fresh conformal mesh of the axisymmetric twin's own shape at a collar radius of 4 nm
    (solvers/remesh.py ``model_on_profile``), with the remeshed meshes' mesh equation "normal" (the nodes
    move along N̂ only), solved there by the settle homotopy: Newton converges in at most 12 iterations
    (measured 8), the line load is within 1 % of the twin's (measured −0.40 %), the nodes move at most
    0.1 nm across the normal (measured 0.023 nm) and the least element quality stays above 0.7 (measured
    0.758 before and after). With "harmonic" (slaved) the same mesh slid 1–2 nm along the surface and
    lost its quality (0.43 at 4.5 nm), or did not converge (benchmarks/ale3d.md)."""
    import numpy as np

    from solvers import remesh
    from solvers.axisym_neck import solve_radius, trace_constriction
    from studies import neck3d

    cfg, model, start = ale_tube
    radius = 4.0
    setup = neck3d.axisym_setup(cfg)
    curve = trace_constriction(setup, 0.98 * radius, points=80, tol=1e-8)
    radii = np.array([s.collar_radius for s in curve.states])
    state = solve_radius(setup, radius, guess=curve.states[int(np.argmin(np.abs(radii - radius)))], tol=1e-8)
    profile = remesh.state_profile(state)
    s_ring = float(profile.arclength_at_height(cfg.collar.position))
    size = neck3d._size_of_distance(cfg)
    new = remesh.model_on_profile(model, profile, s_ring, lambda s: size(np.abs(s - s_ring)),
                                  cfg.fem.neck_elements_around, mesh_equation=cfg.fem.remesh_mesh_equation)
    assert cfg.fem.remesh_mesh_equation == "normal"
    new.set_control("radius")
    new.collar.update(state.pressure)
    new.target_radius = radius
    result = remesh.settle(new, radius)
    rec = new.record(neck3d.NECK_WINDOW)
    u, n_hat = new.w.x.array.reshape(-1, 3), new.N.x.array.reshape(-1, 3)
    across = np.linalg.norm(u - np.einsum("ij,ij->i", u, n_hat)[:, None] * n_hat, axis=1)
    print(f"fresh mesh at {radius} nm: {result.iterations} iterations, line load {rec['line_load_pN_per_nm']:.6f} "
          f"(twin {state.line_load:.6f}), quality {rec['min_element_quality']:.3f}, max motion across N̂ "
          f"{across.max():.4f} nm")
    assert result.converged and result.iterations <= 12, (result.reason_name, result.iterations)
    assert rec["collar_radius_nm"] == pytest.approx(radius, abs=1e-6)
    assert rec["line_load_pN_per_nm"] == pytest.approx(state.line_load, rel=1e-2)
    assert across.max() < 0.1
    assert rec["min_element_quality"] > 0.7


@pytest.fixture(scope="module")
def ale_area_tube():
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"',
                                            'geometry.tension="area"'])
    model = neck3d.build_model(cfg)
    first = model.solve_at(0.0)
    assert first.converged, first.reason_name
    return cfg, model, model.save()


def test_fixed_area_tube_follows_its_twin_and_keeps_its_area(ale_area_tube):
    """The study's clamped tube (geometry.tension = "area": the total area fixed, the tension Λ an unknown
    bordered with it). Unpinched: the equilibrium cylinder, Λ = σ within 1e-4 pN/nm (the discrete
    equilibrium at the discrete area: measured σ − 2.2e-5; at L = 40 nm σ − 1.9e-3). Radius control to
    17.5 nm (two borders: the pressure with the collar radius, Λ with the area): the area to 1e-10, the
    tension within 0.01 pN/nm and the line load within 2 % (the quick bound) of the axisymmetric twin of
    tension "area" (measured: −0.1606 against −0.1551 pN/nm and +1.13 %; with the far mesh 2 nm instead of
    4: −0.1570 and +0.40 %, the error of the coarse far tube, where the clamped ends' boundary layers
    now are). Pressure control at the pressure found (one border: Λ with the area) lands on the same
    collar radius within 1e-3 nm. Stable, counting the area's row among the constraints (the mesh rows,
    two per free node, + 1, + 1 for the radius border); with Λ = −2 pN/nm unstable."""
    from solvers.axisym_neck import solve_radius
    from solvers.newton import assemble_scalar
    from studies import neck3d

    cfg, model, start = ale_area_tube
    model.restore(start)
    assert model.residual_norm() < 1e-6
    assert float(model.tension.value) == pytest.approx(SIGMA, abs=1e-4)
    assert model.ring_radius() == pytest.approx(R, rel=5e-4)
    drive_to(model, start, 17.5, 0.5)
    radius = model.ring_radius()
    assert radius == pytest.approx(17.5, abs=1e-6)
    area = assemble_scalar(model.scalar_forms["area"])
    assert abs(area - model.reference_area) <= 1e-10 * model.reference_area
    twin = solve_radius(neck3d.axisym_setup(cfg), radius)
    tension, load = float(model.tension.value), model.collar.line_load
    print(f"17.5 nm: tension {tension:.6f} (twin {twin.edge_tension:.6f}) pN/nm, line load {load:.6f} "
          f"(twin {twin.line_load:.6f}, {100 * (load / twin.line_load - 1):+.3f} %)")
    assert tension == pytest.approx(twin.edge_tension, abs=1e-2)
    assert load == pytest.approx(twin.line_load, rel=2e-2)
    bordered = model.stability()
    assert bordered.stable and bordered.expected % 2 == 0          # 2 per free node + area + radius
    model.set_control("pressure")
    again = model.solve_at(float(model.collar.pressure.value))
    assert again.converged
    assert model.ring_radius() == pytest.approx(radius, abs=1e-3)
    inertia = model.stability()
    assert inertia.stable and inertia.expected == bordered.expected - 1 and inertia.expected % 2 == 1
    saved = float(model.tension.value)
    model.tension.value = -2.0
    try:
        assert not model.stability().stable
    finally:
        model.tension.value = saved


def test_internal_energy_balances_the_collar_work_along_the_round_path(ale_area_tube):
    """At fixed area a path of equilibria is conservative: the discrete internal energy Π_int (Helfrich and
    the C0 edge terms: AleShellModel.record) rises by the collar's work ∫ P dV_c (V_c the band-weighted
    volume the collar potential P·V_c is made of). From the unpinched tube to a collar radius 0.75 nm smaller
    in 12 radius steps, the work by the trapezoid rule extrapolated (Richardson, from the steps and every
    second step; it moves the work by 1.2e-4 of it) meets ΔΠ_int within 5e-3 (measured: work 17.158 pN·nm,
    ΔΠ_int 17.215, +0.33 %: what ALE's tangential residual, left to the mesh equation, does not conserve;
    on the L = 40 nm tube 0.34 % to 19.25 nm). The Helfrich part alone (``bending_energy_pNnm``) misses the
    work by the edge terms' share (measured 16.518 pN·nm, −3.7 %; −5.4 % on the L = 40 nm tube), more
    than the check allows: the energy to compare between paths is Π_int."""
    from solvers.newton import assemble_scalar

    cfg, model, start = ale_area_tube
    model.restore(start)
    model.set_control("radius")
    r0 = model.ring_radius()
    volume0 = assemble_scalar(model.scalar_forms["collar_volume"])
    first = model.record()
    pressures, volumes = [0.0], [volume0]
    for k in range(1, 13):
        model.set_load(r0 - 0.0625 * k)
        assert model.equilibrate().converged
        rec = model.record()
        pressures.append(rec["pressure_pN_per_nm2"])
        volumes.append(rec["collar_potential_pNnm"] / rec["pressure_pN_per_nm2"])

    def trapezoid(stride):
        p, v = pressures[::stride], volumes[::stride]
        return -sum(0.5 * (p[i] + p[i + 1]) * (v[i + 1] - v[i]) for i in range(len(p) - 1))

    work = trapezoid(1) + (trapezoid(1) - trapezoid(2)) / 3.0
    rise = rec["internal_energy_pNnm"] - first["internal_energy_pNnm"]
    bending_rise = rec["bending_energy_pNnm"] - first["bending_energy_pNnm"]
    print(f"work {work:.4f} (trapezoid {trapezoid(1):.4f}), ΔΠ_int {rise:.4f}, ΔE_bending {bending_rise:.4f} pN·nm")
    assert rise == pytest.approx(work, rel=5e-3)
    assert abs(bending_rise / work - 1.0) > 2e-2          # why the paths are compared by Π_int


def test_short_fixed_area_tube_buckles_into_the_n2_pair():
    """The study's short clamped tube (L = 40 nm, collar at mid-height; benchmarks/ale3d.md, "The study's
    tube: area fixed"): with its area fixed the tension falls to −3.8 pN/nm within 1 nm of constriction,
    and the round neck loses stability to the n = 2 ("crushed soda can") pair. Radius control: stable at a
    collar radius of 19.125 nm with its softest mode n = 2 and θ > 0 (measured 4.99e-3 pN/nm³), unstable at
    19.0 nm with two negative pivots beyond the constraints (the cos 2φ, sin 2φ pair) and the mode nearest
    zero n = 2 with θ < 0 (measured −8.5e-4; the secant of θ puts the critical radius at 19.019 nm,
    benchmarks/ale_stall/critical.py)."""
    from solvers.continuation import StepRules, natural_parameter
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"',
                                            'geometry.tension="area"', "geometry.tube_length=40",
                                            "collar.position=20"])
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    model.accept()
    model.set_control("radius")
    verdicts = {}
    for target in (19.125, 19.0):
        for _ in natural_parameter(model, model.ring_radius(), target, StepRules(0.25, 1e-3, 0.25)):
            pass
        assert model.ring_radius() == pytest.approx(target, abs=1e-6)
        inertia = model.stability()
        mode, shape = model.lowest_mode(max_it=60)
        verdicts[target] = (inertia, mode.value, shape["mode_number"], float(model.tension.value))
    stable, theta, n, tension = verdicts[19.125]
    assert stable.stable and theta > 0 and n == 2 and tension < -3.0
    unstable, theta, n, _ = verdicts[19.0]
    assert not unstable.stable and unstable.excess == 2 and unstable.zero == 0
    assert theta < 0 and n == 2


def test_short_tube_relaxes_onto_the_buckled_branch():
    """Branch switching past the bifurcation (solvers/relaxation.py; benchmarks/ale3d.md, "The buckled
    branch"): the L = 40 nm fixed-area tube, round by radius control to a collar radius of 18.5 nm (mesh
    equation "normal": the harmonic one's soft tangential mode stops the round path at 19.0 nm), is a saddle
    there; seeded with 0.2 nm of its most negative mode (leave_saddle), the viscous flow under radius control ends on a
    stable, flattened neck (n = 2) that needs less collar load: measured 4.340 against the round state's
    5.282 pN/nm (ratio 0.822), ring 15.83–21.18 nm, bending energy 1534 against 1572 pN·nm."""
    from solvers.continuation import StepRules, natural_parameter
    from solvers.relaxation import leave_saddle
    from studies import neck3d

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"',
                                            'geometry.tension="area"', "geometry.tube_length=40",
                                            "collar.position=20", 'fem.mesh_equation="normal"'])
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    model.accept()
    model.set_control("radius")
    start = model.ring_radius()
    for _ in natural_parameter(model, start, start - 6 * 0.25, StepRules(0.25, 1e-3, 0.25)):
        pass
    target = model.target_radius
    round_state = model.record(neck3d.NECK_WINDOW)
    round_inertia = model.stability()
    assert not round_inertia.stable and round_inertia.excess >= 2
    out = leave_saddle(model, seed=0.2, friction=4.0)
    assert out.theta < 0 and out.mode_number == 2
    assert out.converged, out.flow.reason
    buckled = model.record(neck3d.NECK_WINDOW)
    assert model.stability().stable
    assert model.ring_radius() == pytest.approx(target, abs=1e-6)         # the collar radius held
    assert abs(buckled["area_error"]) < 1e-9                                # and the area
    assert buckled["line_load_pN_per_nm"] < 0.9 * round_state["line_load_pN_per_nm"]
    assert buckled["bending_energy_pNnm"] < round_state["bending_energy_pNnm"]
    assert buckled["ring_max_radius_nm"] - buckled["ring_min_radius_nm"] > 4.0      # round: 0.04 nm
    assert buckled["ring_centre_offset_nm"] < 0.5           # flattened, still about the axis (measured 0.08 nm)
    amplitudes = {n: buckled[f"mode{n}_amplitude"] for n in range(1, 7)}
    assert max(amplitudes, key=amplitudes.get) == 2


def test_buckling_quick_study_finds_the_bifurcation_and_follows_both_paths(run_constrict, tmp_path):
    """`constrict run neck3d_buckling_quick` (issue #8's quick study, on the 8-fold symmetric mesh with its
    8 mirrors, follow = "both", the mesh rows on the step, flows where Newton cannot step or remesh, the
    turn about the axis held; measured 9.6 min beside two other runs, the stable path 383 s; slow for its
    ALE JIT, its stability checks and its flows). The round path:
    stays round (n = 2 amplitude below 1e-12), is stable down to one critical point, located by bisection
    and the secant of θ (measured 19.0369 nm, line load 4.3686 pN/nm; on the earlier mesh without mirrors
    19.0278, 4.3827), a symmetry-breaking one (n = 2 at both ends of the bracket), and
    unstable below it. The stable path starts from the round path's last stable state before it and takes
    over its critical point; its saddle (19.0009 nm) is left by the viscous flow along n = 2 (measured 9
    steps), and every later saddle too (measured: one, at 18.25 nm, along n = 1, after a second critical
    point at 18.369 nm: the neck moves sideways, 12 flow steps); each seed is made symmetric about a mirror
    of the state (measured: 45°, 0.928 of the n = 2 mode, then all of the n = 1 one), which every state
    of the stable path keeps (solvers/mirror.py; its relative antisymmetric part measured at most 8.8e-8);
    every recorded state is stable, and from
    the critical point on flattened (n = 2 amplitude above 0.04), needing less collar load than the round
    path at the same collar radius (against the 3D round path: measured 0.880 at 18.75 nm, 0.816 at 18.5,
    0.762 at 18.25, 0.711 at 18.0; against the axisymmetric one below 0.95 and 0.9) and with a
    lower rise of the internal energy continued across the stable path's remesh (0.929 of the round
    path's at 18.75 nm, 0.882 at 18.5, 0.843 at 18.25, 0.807 at 18.0; the remesh's jump −2.7 pN·nm;
    benchmarks/ale3d.md, "Mirrors")."""
    import csv
    import json

    res = run_constrict(["neck3d_buckling_quick"], tmp_path / "run", timeout=5400)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["stopped"] == "" and summary["follow"] == "both"
    assert summary["round_path"]["stopped"] == "" and summary["round_path"]["remeshes"] == []
    # the first critical point is the round path's bifurcation; the buckled branch may lose stability
    # again (measured: at 18.25–18.27 nm, to the sideways n = 1 mode, left by the flow)
    critical = summary["critical_points"][0]
    assert critical["estimate"] == "secant of θ" and critical["failed_solves"] == 0
    assert critical["unstable_mode_n"] == 2
    low, high = critical["bracket"]
    assert 18.9 < low < critical["collar_radius_nm"] < high < 19.1 and high - low < 0.02
    assert critical["theta_at_bracket"][0] < 0 < critical["theta_at_bracket"][1]
    assert critical["mode_at_unstable_end"]["n"] == critical["mode_at_stable_end"]["n"] == 2
    # the round path is the same continuation up to there (the stable path starts from its last stable state):
    # the same critical point, then round and unstable
    round_critical = summary["round_path"]["critical_points"]
    assert len(round_critical) == 1
    assert round_critical[0]["collar_radius_nm"] == pytest.approx(critical["collar_radius_nm"], abs=1e-9)
    with open(tmp_path / "run" / "series_3d_round.csv", newline="") as fh:
        round_rows = list(csv.DictReader(fh))
    assert float(round_rows[-1]["collar_radius_nm"]) == pytest.approx(18.0, abs=1e-6)
    for r in round_rows:
        assert float(r["mode2_amplitude"]) < 1e-10
        assert r["stable"] == ("1" if float(r["collar_radius_nm"]) > high else "0")
    exits = summary["saddle_exits"]
    assert exits[0]["mode_n"] == 2 and exits[0]["collar_radius_nm"] < low      # the path's first unstable step
    assert all(e["converged"] and e["theta_pN_per_nm3"] < 0 for e in exits)
    with open(tmp_path / "run" / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(r["stable"] == "1" for r in rows)
    # the mirrored mesh: each seed symmetric about a mirror of its state, and the path keeps one, to the
    # Newton solves' error along the soft turn (measured: 2e-13 on the round path, 9e-11 after the first
    # exit, rising to 6.6e-9 at 18.0 nm and 8.8e-8 after the remesh; a turned state is ~0.7 off every mirror)
    assert all(e["seed_mirror_deg"] is not None for e in exits)
    assert all(float(r["mirror_asymmetry"]) < 1e-6 for r in rows)
    buckled = [r for r in rows if float(r["collar_radius_nm"]) <= low + 1e-9]
    assert len(buckled) >= 5 and buckled[0]["left_saddle"] == "1"
    assert sum(r["left_saddle"] == "1" for r in rows) == len(exits)      # each exit flagged at its step
    for r in buckled[1:]:
        amplitudes = {n: float(r[f"mode{n}_amplitude"]) for n in range(1, 7)}
        assert max(amplitudes, key=amplitudes.get) in (1, 2)      # flattened; below 18.25 nm also shifted (n = 1)
        assert float(r["mode2_amplitude"]) > 0.04
        # against the axisymmetric round path: measured 0.918 at 18.75 nm, 0.850 at 18.5, 0.792 at 18.25, 0.740 at 18.0
        ratio = float(r["line_load_pN_per_nm"]) / float(r["axisym_line_load_pN_per_nm"])
        assert ratio < (0.95 if float(r["collar_radius_nm"]) > 18.6 else 0.9)
    # the continued energy is Π_int less the jumps of the remeshes before each state (measured −4.8 and −1.2
    # pN·nm)
    jumps = [r["internal_energy_jump_pNnm"] for r in summary["remeshes"]]
    assert jumps and all(abs(j) < 60.0 for j in jumps)          # a discretisation change: < 4 % of Π_int
    for r in rows:
        shift = sum(jumps[:int(r["mesh_index"])])
        assert float(r["internal_energy_continued_pNnm"]) == pytest.approx(float(r["internal_energy_pNnm"]) - shift,
                                                                          abs=1e-9)
    compared = summary["stable_vs_round"]
    assert [e["collar_radius_nm"] for e in compared] == [float(r["collar_radius_nm"]) for r in buckled]
    for e in compared[1:]:
        assert e["energy_key"] == "internal_energy_continued_pNnm"
        assert e["line_load_pN_per_nm_ratio"] < (0.92 if e["collar_radius_nm"] > 18.6 else 0.85)
        if e["collar_radius_nm"] < 18.6:
            assert e["energy_rise_ratio"] < 0.97
