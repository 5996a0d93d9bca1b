"""Issue #8 in the default test run: the round neck's buckling point from a shipped config, in CI.

`constrict run neck3d_buckling_ci` (studies/configs/neck3d_buckling_ci.toml): the L = 40 nm clamped,
fixed-area tube of neck3d_buckling_quick on its 8-fold symmetric mesh at twice the element size (8 nm,
2 nm at the collar; 8,688 dofs), the round path squeezed from 20 to 19 nm with a stability check per
step. It runs in the default suite because its Jacobian and stability Hessian are compiled in nine
component blocks (fem.jacobian_blocks = 9, solvers/split_forms.py): measured cold, 249 s of compiling
on this machine (955 s with the whole forms, benchmarks/jit.md); warm, about 2 minutes of run.

Measured (Debian 12): stable at 19.75, 19.5 and 19.25 nm, unstable at 19.003 nm with two negative
pivots beyond the constraints (the cos 2φ, sin 2φ pair); the critical point by four bisections and the
secant of the softest eigenvalue θ at 19.0670 nm (bracket [19.0655, 19.0812]), line load 4.3877 pN/nm,
tension −4.154 pN/nm, n = 2 at both ends of the bracket (normal fraction 0.9999). The finer meshes of
the quick study (benchmarks/ale3d.md): 19.0275 nm / 4.3821 pN/nm (4/1 nm), 19.0132 / 4.3491 (2.83/0.71),
19.0005 / 4.3326 (2/0.5). The bounds below hold the CI mesh to that: the radius within 0.1 nm of the
finest mesh's (measured +0.066), the line load within 2 % (measured +1.27 %): a wrong critical point
(another mode, a limit point, a shifted load) lands outside them.

The same run on two processes (slow: ``-m slow``) gives the same critical point to 1e-12 and the same
inertia counts at every step.
"""
from __future__ import annotations

import csv
import json

import pytest

FINEST = {"collar_radius_nm": 19.0005, "line_load_pN_per_nm": 4.3326}     # the 2/0.5 nm mesh


@pytest.fixture(scope="module")
def ci_run(run_constrict, tmp_path_factory):
    out = tmp_path_factory.mktemp("buckling_ci") / "run"
    res = run_constrict(["neck3d_buckling_ci"], out, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    return out, summary, rows


def test_ci_study_finds_the_n2_bifurcation_of_the_round_neck(ci_run):
    _, summary, _ = ci_run
    assert summary["stopped"] == "" and summary["follow"] == "round" and summary["stability_checked"]
    assert "nodal basis" in summary["stability_test"]       # the "normal" mesh equation's ZᵀHZ
    (critical,) = summary["critical_points"]
    assert critical["estimate"] == "secant of θ" and critical["failed_solves"] == 0
    low, high = critical["bracket"]
    assert low < critical["collar_radius_nm"] < high and high - low < 0.02
    assert critical["theta_at_bracket"][0] < 0 < critical["theta_at_bracket"][1]
    # a symmetry-breaking bifurcation: the flattening pair, not an axisymmetric limit point
    assert critical["mode_at_unstable_end"]["n"] == critical["mode_at_stable_end"]["n"] == 2
    assert critical["mode_at_unstable_end"]["excess"] == 2
    assert critical["mode_at_unstable_end"]["normal_fraction"] > 0.99
    assert critical["collar_radius_nm"] == pytest.approx(FINEST["collar_radius_nm"], abs=0.1)
    assert critical["line_load_pN_per_nm"] == pytest.approx(FINEST["line_load_pN_per_nm"], rel=0.02)
    assert critical["tension_pN_per_nm"] < -3.0            # the fixed area's compressive tension


def test_ci_round_path_stays_round_and_is_unstable_past_the_critical_point(ci_run):
    out, summary, rows = ci_run
    critical = summary["critical_points"][0]["collar_radius_nm"]
    assert float(rows[-1]["collar_radius_nm"]) == pytest.approx(19.0, abs=1e-6)
    assert summary["remeshes"] == []
    for r in rows:
        assert float(r["mode2_amplitude"]) < 1e-10               # round: no mesh imperfection
        assert abs(float(r["area_error"])) < 1e-9
        radius = float(r["collar_radius_nm"])
        assert r["stable"] == ("1" if radius > critical else "0")
        assert int(r["negative_excess"]) == (0 if radius > critical else 2)
    assert (out / "figures" / "neck3d_collar_radius.png").stat().st_size > 10_000


@pytest.mark.slow       # 2 more minutes (measured 1 min 54 s with two other jobs): the default run is long already
def test_ci_study_on_two_processes_finds_the_same_critical_point_and_counts(ci_run, run_constrict, tmp_path):
    """`mpirun -n 2`: the same critical point (measured: collar radius and line load equal to 1e-12
    relative), the same inertia counts at every step (MUMPS ICNTL(13) = 1 in parallel) and the same
    modes; the two processes' partitions sum their halves of every global quantity."""
    _, serial, serial_rows = ci_run
    res = run_constrict(["neck3d_buckling_ci"], tmp_path / "np2", nprocs=2, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    parallel = json.loads((tmp_path / "np2" / "summary.json").read_text())
    (a,), (b,) = serial["critical_points"], parallel["critical_points"]
    assert b["collar_radius_nm"] == pytest.approx(a["collar_radius_nm"], rel=1e-9)
    for key in ("line_load_pN_per_nm", "tension_pN_per_nm", "internal_energy_pNnm"):
        assert b[key] == pytest.approx(a[key], rel=1e-8), key
    assert b["mode_at_unstable_end"]["n"] == a["mode_at_unstable_end"]["n"] == 2
    assert b["mode_at_unstable_end"]["excess"] == a["mode_at_unstable_end"]["excess"]
    with open(tmp_path / "np2" / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(serial_rows)
    for r, s in zip(rows, serial_rows):
        assert (r["stable"], r["negative_excess"], r["zero_pivots"], r["lowest_mode_n"]) == \
            (s["stable"], s["negative_excess"], s["zero_pivots"], s["lowest_mode_n"])
        assert float(r["line_load_pN_per_nm"]) == pytest.approx(float(s["line_load_pN_per_nm"]), rel=1e-8, abs=1e-10)


@pytest.mark.slow       # 3 more minutes (measured 3 min 3 s of stable path with three other jobs), mostly the flow
def test_ci_study_with_both_paths_branches_the_stable_one_at_the_last_stable_state(ci_run, run_constrict, tmp_path):
    """`control.follow = "both"`: the round path is the round-only run's, and the stable path starts from its
    last stable state before the critical point (19.253 nm) instead of tracing the same steps again: its rows
    up to there are the round path's, its critical point is the one the round path located, and from the
    first unstable state (19.003 nm) on it is the flattened branch the flow finds (measured: n = 2 in 9 flow
    steps, line load 0.957 of the round path's, energy rise 0.985)."""
    _, serial, serial_rows = ci_run
    res = run_constrict(["neck3d_buckling_ci", "--set", 'control.follow="both"'], tmp_path / "both", timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    out = tmp_path / "both"
    summary = json.loads((out / "summary.json").read_text())
    with open(out / "series_3d_round.csv", newline="") as fh:
        round_rows = list(csv.DictReader(fh))
    with open(out / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert summary["stopped"] == "" and summary["round_path"]["stopped"] == ""
    assert [r["step"] for r in rows] == [r["step"] for r in round_rows] == [r["step"] for r in serial_rows]
    for a, b in zip(round_rows, serial_rows):       # the round path of "both" is the round-only run's
        assert float(a["line_load_pN_per_nm"]) == pytest.approx(float(b["line_load_pN_per_nm"]), rel=1e-9)
    (critical,) = summary["critical_points"]
    assert critical == summary["round_path"]["critical_points"][0] | {"unstable_mode_n": 2,
                                                                       "unstable_mode_theta_pN_per_nm3":
                                                                       critical["unstable_mode_theta_pN_per_nm3"]}
    branched = summary["stable_path_branched_at_collar_radius_nm"]
    assert critical["bracket"][1] < branched
    before = [r for r in rows if float(r["collar_radius_nm"]) >= branched - 1e-9]
    assert len(before) == 4 and before == round_rows[:4]           # the same rows, to the last digit
    (exit_,) = summary["saddle_exits"]
    assert exit_["step"] == 4 and exit_["mode_n"] == 2 and exit_["converged"]
    for r in rows[4:]:
        assert r["stable"] == "1" and float(r["mode2_amplitude"]) > 0.02     # flattened (measured 0.026)
    for entry in summary["stable_vs_round"]:
        assert entry["line_load_pN_per_nm_ratio"] < 0.97 and entry["energy_rise_ratio"] < 1.0


def test_the_normal_mesh_equation_on_the_step_keeps_its_rows_across_accept(ci_run):
    """``fem.normal_displacement = "step"`` (solvers/ale3d.py, "The normal mesh equation on the step"): the
    mesh rows hold u − u_a free of any part across N̂, u_a moved at each :meth:`accept` so that the rows keep
    their tangential force and drop the step's motion along N̂. On the CI tube, radius control 20 → 19.253
    nm in 0.25 nm steps (the CI study's): at each step's accept the mesh rows change by less than 5 % of
    their norm (measured 0.13 %, 0.23 %, 2.3 %; with "total" 2.4 %, 300 %, 150 %: the total displacement's
    normal part turning with N̂), and the line loads are the "total" study's within 1e-3 (measured 1e-5,
    1e-4, 4.3e-4: the meshes differ in their tangential placement only)."""
    import dolfinx.fem.petsc as fem_petsc
    import numpy as np
    from petsc4py import PETSc

    from constrict.config import load_config
    from studies import neck3d

    _, _, rows = ci_run
    cfg = load_config("neck3d_buckling_ci", ['fem.normal_displacement="step"'])
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    model.set_control("radius")

    def mesh_rows():
        b = fem_petsc.assemble_vector(model.mesh_forms[0])
        b.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
        fem_petsc.set_bc(b, model.bcs, None, 0.0)
        return b

    changes, loads = [], {}
    for r in rows[1:4]:
        target = float(r["collar_radius_nm"])
        before = mesh_rows()
        model.accept()                        # as the step's own start does (equilibrate)
        after = mesh_rows()
        after.axpy(-1.0, before)
        changes.append(after.norm() / before.norm())
        before.destroy()
        after.destroy()
        assert model.solve_at(target).converged
        loads[target] = (model.collar.line_load, float(r["line_load_pN_per_nm"]))
    print(f"mesh rows' relative change at accept: {np.round(changes, 5)}; line loads (step, total): {loads}")
    assert max(changes) < 0.05
    for mine, shipped in loads.values():
        assert mine == pytest.approx(shipped, rel=1e-3)


@pytest.mark.slow       # 5 minutes (measured 305 s with two test suites beside it): flows and stability checks
def test_ci_stable_path_goes_on_along_the_soft_branch_with_the_step_rows_and_flows(run_constrict, tmp_path):
    """The CI tube's stable path to 18.0 nm with the mesh rows on the step and the steps and remeshes that
    Newton cannot do reached by flows (``fem.normal_displacement = "step"``, ``fem.step_flow``,
    ``fem.remesh_flow``; benchmarks/ale3d.md, "The buckled branch past 18.75 nm"): the run ends without a
    failure, every recorded state is stable, the n = 2 saddle is left at 19.003 nm, and from there the neck
    is flattened (n = 2 amplitude above 0.04 from 18.75 nm on) and needs less line load than the
    axisymmetric round path (measured 0.918, 0.848, 0.805, 0.777 of it at 18.75, 18.5, 18.25, 18.0 nm)."""
    res = run_constrict(["neck3d_buckling_ci", "--set", 'control.follow="stable"', "--set", "control.radius_min=18.0",
                         "--set", 'fem.normal_displacement="step"', "--set", "fem.step_flow=0.01",
                         "--set", "fem.remesh_flow=0.01"], tmp_path / "run", timeout=3600)
    assert res.returncode == 0, res.stderr[-3000:]
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    with open(tmp_path / "run" / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert summary["stopped"] == ""
    assert float(rows[-1]["collar_radius_nm"]) == pytest.approx(18.0, abs=1e-6)
    assert all(r["stable"] == "1" for r in rows)
    exits = summary["saddle_exits"]
    assert exits[0]["mode_n"] == 2 and exits[0]["collar_radius_nm"] == pytest.approx(19.003, abs=1e-3)
    bounds = {18.75: 0.93, 18.5: 0.86, 18.25: 0.82, 18.0: 0.79}
    for r in rows:
        radius = float(r["collar_radius_nm"])
        if radius < 18.8:
            assert float(r["mode2_amplitude"]) > 0.04
            ratio = float(r["line_load_pN_per_nm"]) / float(r["axisym_line_load_pN_per_nm"])
            assert ratio < bounds[min(at for at in bounds if at >= radius - 0.01)]     # the nearest bound above


def test_nodal_kernel_basis_gives_the_saddle_points_count_and_eigenvalue():
    """The reduced stability tangent two ways (solvers/ale3d.py ``mesh_rule_kernel``; solvers/stability.py
    ``ReducedInertia`` with a basis): the saddle point [[H, Cᵀ], [C, 0]] with the mesh rows C (two per free
    node) and the area row, against ZᵀHZ with Z the nodal basis of ker C (one column per node) bordered by
    the area row. Sylvester/Haynsworth: the same negative count beyond the constraints, the same zero count,
    the same constrained pencil, so the same θ nearest zero and mode. On the CI tube at collar radii 19.25
    (stable, n = 1 softest) and 19.0 nm (past the n = 2 bifurcation at 19.067: two negative beyond),
    under radius and pressure control. Measured: θ equal to 7 digits (8.699293e-3 pN/nm³ at 19.25 nm);
    the nodal check 0.71× and 0.60× one Newton iteration at 24k and 44k dofs, the saddle 1.72× and
    2.68× (benchmarks/stability.md)."""
    import numpy as np
    from petsc4py import PETSc

    from constrict.config import load_config
    from solvers.continuation import StepRules, natural_parameter
    from studies import neck3d

    model = neck3d.build_model(load_config("neck3d_buckling_ci"))
    assert model.stability_reduction == "nodal"
    assert model.solve_at(0.0).converged
    model.accept()
    model.set_control("radius")
    Z = model.mesh_rule_kernel()
    C = model.mesh_rule_rows()
    fixed = len(np.unique(model.fixed_dofs))           # one process: the Dirichlet dofs, whose columns C lacks
    # dim ker C on the free dofs, C of full row rank
    assert Z.getSize() == (C.getSize()[1], C.getSize()[1] - fixed - C.getSize()[0])
    CZ = C.matMult(Z)
    assert CZ.norm(PETSc.NormType.INFINITY) < 1e-12 * C.norm(PETSc.NormType.INFINITY) * Z.norm(PETSc.NormType.INFINITY)
    for mat in (Z, C, CZ):
        mat.destroy()
    start = model.ring_radius()
    verdicts = {}
    for target in (19.25, 19.0):
        for _ in natural_parameter(model, start, target, StepRules(0.25, 1e-3, 0.25)):
            pass
        start = target
        for control in ("radius", "pressure"):
            model.set_control(control)
            for basis in ("saddle", "nodal"):
                model.set_stability_basis(basis)
                inertia = model.stability()
                mode, shape = model.lowest_mode(max_it=60)
                verdicts[target, control, basis] = (inertia, mode.value, shape["mode_number"])
        model.set_control("radius")
    for (target, control, basis), (inertia, theta, n) in verdicts.items():
        print(f"{target} nm {control} {basis}: {inertia.negative} negative ({inertia.expected} constraints), "
              f"{inertia.zero} zero, θ {theta:.7e}, n = {n}")
        if basis == "nodal":
            saddle, saddle_theta, saddle_n = verdicts[target, control, "saddle"]
            assert (inertia.excess, inertia.zero) == (saddle.excess, saddle.zero)
            assert inertia.expected == (2 if control == "radius" else 1)       # area row (+ radius border)
            assert theta == pytest.approx(saddle_theta, rel=1e-6) and n == saddle_n
    assert verdicts[19.25, "radius", "nodal"][0].stable
    assert verdicts[19.0, "pressure", "nodal"][0].excess == 2


def test_the_phase_condition_holds_the_turn_and_changes_the_route_not_the_equilibrium():
    """``fem.phase_condition`` (solvers/phase.py, ``AleShellModel._pinned_solve``) on the CI tube. A round
    state has no turn to hold (None), and its stability tangent no turn row. On a flattened state (the
    unpinched tube with a normal cos 2φ bump of 0.5 nm, not an equilibrium) the condition measures the
    turn: a displacement ψ(ẑ × x) has ψ as its constraint value, the start 0; and the stability tangent
    counts it as a constraint row (with the area's and the radius border's: 3, on either basis). Solved
    from there under radius control at the unpinched radius, the route with the turn held (held, then
    free) and Newton alone land on the same equilibrium (w equal to 1e-8 of its norm): the round tube
    again. Measured: 5 iterations held (both solves), 4 alone; the internal energy 3.8e-6 above the first
    round state's, the n = 2 amplitude 1.4e-5."""
    import numpy as np

    from constrict.config import load_config
    from solvers.phase import phase_condition
    from studies import neck3d

    model = neck3d.build_model(load_config("neck3d_buckling_ci", ["fem.phase_condition=true"]))
    assert model.solve_at(0.0).converged
    model.accept()
    assert phase_condition(model) is None                       # round: nothing to hold
    round_energy = model.internal_energy()
    r0 = model.ring_radius()
    x = model.positions()
    phi, z = np.arctan2(x[:, 1], x[:, 0]), x[:, 2]
    bump = 0.5 * np.cos(2 * phi) * np.sin(np.pi * (z - z.min()) / (z.max() - z.min()))
    u = model.w.x.array[model.map_u].reshape(-1, 3)
    u += bump[:, None] * model.N.x.array.reshape(-1, 3)
    model.w.x.array[model.map_u] = u.ravel()
    model.accept()                                              # N̂ of the flattened state
    bumped = model.record()["mode2_amplitude"]
    print("mode-2 amplitude of the bumped state", bumped)
    assert bumped > 1e-2
    phase = phase_condition(model)
    assert phase is not None
    assert abs(phase.constraint()[0]) < 1e-14
    psi = 1e-3
    x = model.positions()
    turn = np.zeros_like(x)
    turn[:, 0], turn[:, 1] = -x[:, 1], x[:, 0]
    model.w.x.array[model.map_u] += psi * turn.ravel()
    assert phase.constraint()[0] == pytest.approx(psi, rel=1e-12)
    model.w.x.array[model.map_u] -= psi * turn.ravel()
    phase.destroy()
    flattened = model.save()
    model.set_control("radius")
    # the stability tangent takes the turn as one more constraint row where there is a turn: the area's,
    # the radius border's and the turn's (both bases); the round state has the first two
    C = model.mesh_rule_rows()
    mesh_rows = C.getSize()[0]
    C.destroy()
    for basis, rows in (("nodal", 0), ("saddle", mesh_rows)):       # the saddle point has the mesh rows too
        model.set_stability_basis(basis)
        assert model.stability().expected == rows + 3
    model.set_stability_basis("nodal")
    assert model.stability().expected == 3          # the same check on the round state below: a row fewer
    results = {}
    for held in (True, False):
        model.restore(flattened)
        model._phase_condition = held
        result = model.solve_at(r0)
        assert result.converged, result.reason_name
        results[held] = (result.iterations, model.w.x.array.copy(), model.internal_energy(),
                         model.record()["mode2_amplitude"])
    print("iterations: held", results[True][0], "Newton alone", results[False][0])
    print("internal energy (pN·nm): round", round_energy, "held", results[True][2], "alone", results[False][2])
    print("mode-2 amplitude: held", results[True][3], "alone", results[False][3])
    scale = np.linalg.norm(results[False][1])
    assert np.linalg.norm(results[True][1] - results[False][1]) < 1e-8 * scale
    # the round tube again, the bump gone (its n = 2 amplitude was above 1e-2); the nodes now sit elsewhere on
    # it (they moved along two normals), which moves the discrete energy by a little (measured 3.8e-6)
    for _, _, energy, amplitude in results.values():
        assert energy == pytest.approx(round_energy, rel=1e-5) and amplitude < 1e-4
    model._phase_condition = True
    model.accept()                                              # N̂ of the round state, as a next step has it
    assert phase_condition(model) is None and model.stability().expected == 2      # round again: no turn row


def test_a_mirrored_mesh_keeps_a_state_symmetric_about_its_mirror_and_aligns_the_saddle_seed():
    """``fem.mesh_mirror`` on the CI tube (solvers/mirror.py): the unpinched equilibrium is symmetric about
    all 8 mirror lines of the mesh (relative antisymmetric part measured 6.6e-13); a normal cos 2(φ − β)
    bump with β on a mirror (22.5°) keeps that mirror, and a Newton update from there keeps it too (the
    discrete residual and Jacobian commute with the reflection: no turn about the axis), while the same
    bump at 10° is symmetric about no mirror. A seed cos 2(φ − φ0) N̂ with φ0 = 0.1 rad is made symmetric
    about the mirror at 0°, its share of the mode cos 2φ0 exactly (the nodes are a D8 orbit; its part
    about 90° is the same field, and the tie goes to the first mirror on Debian 12 and 13 alike); from the
    10° state, symmetric about no mirror, it is left as it is."""
    import numpy as np

    from constrict.config import load_config
    from solvers.mirror import MeshMirrors, aligned_seed
    from studies import neck3d

    model = neck3d.build_model(load_config("neck3d_buckling_ci", ["fem.mesh_mirror=true"]))
    assert model.solve_at(0.0).converged
    model.accept()
    mirrors = MeshMirrors(model)
    assert np.allclose(np.degrees(mirrors.angles), 22.5 * np.arange(8))
    owned = model.V_u.dofmap.index_map.size_local * 3
    print("asymmetry of the unpinched state", mirrors.asymmetry(model.w.x.array[:owned]))
    assert mirrors.asymmetry(model.w.x.array[:owned]).max() < 1e-10
    assert model.record()["mirror_asymmetry"] < 1e-10
    start = model.save()
    x = model.positions()
    phi, z = np.arctan2(x[:, 1], x[:, 0]), x[:, 2]
    hump = np.sin(np.pi * (z - z.min()) / (z.max() - z.min()))
    normal = model.N.x.array.reshape(-1, 3)

    def bumped(angle):
        model.restore(start)
        u = model.w.x.array[model.map_u].reshape(-1, 3)
        u += (0.5 * np.cos(2 * (phi - angle)) * hump)[:, None] * normal
        model.w.x.array[model.map_u] = u.ravel()
        return mirrors.asymmetry(model.w.x.array[:owned])

    assert bumped(np.radians(10.0)).min() > 1e-2
    asymmetry = bumped(np.radians(22.5))
    assert asymmetry[1] < 1e-10 and asymmetry[5] < 1e-10 and np.delete(asymmetry, [1, 5]).min() > 1e-2
    before = model.w.x.array[:owned].copy()
    model.newton.single_step()
    moved = np.linalg.norm(model.w.x.array[:owned] - before) / np.linalg.norm(before)
    after = mirrors.asymmetry(model.w.x.array[:owned])
    print(f"Newton update: moved {moved:.3e} of the state; asymmetry about 22.5° {after[1]:.2e}")
    assert moved > 1e-3 and after[1] < 1e-9
    model.restore(start)
    mode = np.zeros(owned)
    mode[model.map_u[:owned]] = (np.cos(2 * (phi - 0.1))[:, None] * normal).ravel()[:owned]
    seed, angle, share = aligned_seed(model, mode)
    assert angle == pytest.approx(0.0, abs=1e-12)
    assert share == pytest.approx(np.cos(0.2), rel=1e-9)
    assert mirrors.asymmetry(seed)[0] < 1e-12
    bumped(np.radians(10.0))
    seed, angle, share = aligned_seed(model, mode)
    assert angle is None and np.array_equal(seed, mode)
