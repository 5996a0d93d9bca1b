"""The stability check on the 3D tube (issue #8): its cost, and its dependence on the stabilisation.

Part 1, cost. For each mesh (``--meshes far,collar``), the unpinched state of
``--config`` (default ``neck3d_tube_quick``, the Lagrangian tube; ``--set
key=value`` overrides it as ``constrict run --set`` does) with those sizes is
solved at zero load; at that state each of these is timed ``--repeat`` times
(median, min-max):

* one Newton iteration as the solver does it: residual and Jacobian assembly,
  MUMPS LU factorization and solve (``pc_type lu``, the default);
* the inertia test: Hessian assembly and MUMPS LDLᵀ (Cholesky, SYM = 2) with
  the inertia read from the factors (:meth:`ShellModel.stability`; the ALE
  model's, :meth:`solvers.ale3d.AleShellModel.stability`: the saddle point of
  the Hessian and its mesh-rule rows, and where the mesh equation is
  "normal" also ZᵀHZ on the nodal basis Z of the rules' kernel, column
  "reduction");
* the lowest constrained mode by inverse iteration on those factors
  (:meth:`ShellModel.lowest_mode`, 40 iterations at most).

Part 2, the verdict against the shear stabilisation's weight s in the
stability tangent (``fem.stability_shear_scale``), on the quick mesh: at the
unpinched state and after the study's radius continuation to each
``--radius``: negative pivots beyond the constraints, the lowest mode's θ,
azimuthal number and normal fraction, for each ``--scales``, under pressure
control (dead load) and radius control (bordered); and where s ≥ 0.1 leaves
negative pivots, the six eigenpairs nearest zero (SLEPc shift-invert).

    .venv/bin/python benchmarks/bench_stability.py --meshes 6,1.5 4,1 3,0.75 --radius 17 15.5
    .venv/bin/python benchmarks/bench_stability.py --config neck3d_buckling_quick --meshes 4,1 2.75,0.6875 \
        --no-part2

(``--meshes`` with no value: part 2 only; part 2 is the Lagrangian tube's).

prints Markdown tables (kept in benchmarks/stability.md). Run it alone on the
machine: the figures are wall times.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict import compat  # noqa: E402
from constrict.config import load_config  # noqa: E402
from studies import neck3d  # noqa: E402


def timed(fn, repeat: int):
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return np.median(times), min(times), max(times), out


def newton_iteration(model):
    """Assemble F and J, factor J (LU), solve: what one Newton iteration costs (the state is kept)."""
    nt = model.newton
    x = compat.petsc_vec(model.w)
    nt._assemble_residual(nt.snes, x, nt.vector)
    nt._assemble_jacobian(nt.snes, x, nt.matrix, nt.matrix)
    ksp = nt.snes.getKSP()
    with nt.project_defaults():
        ksp.setFromOptions()
        ksp.setOperators(nt.matrix)
        ksp.setUp()
        ksp.getPC().setReusePreconditioner(False)
        dx = nt.vector.duplicate()
        ksp.solve(nt.vector, dx)
    dx.destroy()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="*", default=["6,1.5", "4,1", "3,0.75"],
                    help="far,collar element sizes (nm)")
    ap.add_argument("--config", default="neck3d_tube_quick", help="part 1's config (name or path)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="a config override for part 1 (repeatable)")
    ap.add_argument("--no-part2", dest="part2", action="store_false", help="part 1 only")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--radius", nargs="*", type=float, default=[17.0, 15.5],
                    help="collar radii (nm, decreasing) of the part-2 states beside the unpinched one")
    ap.add_argument("--scales", nargs="+", type=float, default=[1.0, 0.1, 0.01, 0.001])
    args = ap.parse_args(argv)
    rows = []
    for spec in args.meshes:
        far, collar = (float(v) for v in spec.split(","))
        cfg = load_config(args.config, [*args.overrides, f"fem.mesh_size={far}", f"fem.collar_mesh_size={collar}"])
        model = neck3d.build_model(cfg)
        result = model.solve_at(0.0)
        if not result.converged:
            print(f"mesh {spec}: the unpinched state did not converge ({result.reason_name})", file=sys.stderr)
            return 1
        newton_iteration(model)
        t_newton = timed(lambda: newton_iteration(model), args.repeat)
        # the ALE model's reduced tangent both ways where the nodal basis applies (the same state and run)
        reductions = (["saddle", "nodal"] if getattr(model, "nodal_kernel_applies", False)
                      and model.stability_tangent == "reduced" else [None])
        for reduction in reductions:
            if reduction is not None:
                model.set_stability_basis(reduction)
            model.stability()             # compile and first symbolic factorization outside the timing
            model.lowest_mode(max_it=40)
            t_inertia = timed(model.stability, args.repeat)
            t_mode = timed(lambda: model.lowest_mode(max_it=40), args.repeat)
            inertia, (mode, shape) = t_inertia[3], t_mode[3]
            rows.append((spec, model.num_dofs, reduction or "–", t_newton, t_inertia, t_mode, inertia, mode, shape))
        print(f"mesh {spec}: {model.num_dofs} dofs done", file=sys.stderr, flush=True)
    fmt = lambda t: f"{t[0]:.2f} ({t[1]:.2f}–{t[2]:.2f})"  # noqa: E731
    if rows:
        cost_table(rows, fmt)
    if args.part2:
        print()
        scale_table(args.radius, args.scales)
    return 0


def cost_table(rows, fmt):
    print("| mesh far/collar (nm) | dofs | reduction | Newton iteration, LU (s) | inertia, LDLᵀ (s) | ratio | "
          "lowest mode, ≤ 40 inverse iterations (s) | verdict | θ (pN/nm³), n, residual |")
    print("|---|---|---|---|---|---|---|---|---|")
    for spec, dofs, reduction, tn, ti, tm, inertia, mode, shape in rows:
        print(f"| {spec.replace(',', '/')} | {dofs:,} | {reduction} | {fmt(tn)} | {fmt(ti)} | {ti[0] / tn[0]:.2f} | "
              f"{fmt(tm)} | "
              f"{inertia.verdict} ({inertia.negative} = {inertia.expected} constraint rows) | "
              f"{mode.value:.4e}, {shape['mode_number']}, {mode.residual:.1e} ({mode.iterations} it) |")


def scale_table(radii, scales):
    """Part 2: the stability verdict at the unpinched state and along the radius continuation, per s."""
    from solvers.continuation import StepRules, natural_parameter

    cfg = load_config("neck3d_tube_quick")
    model = neck3d.build_model(cfg)
    model.solve_at(0.0)
    states = [("unpinched", model.save())]
    model.set_control("radius")
    k = cfg.control
    rules = StepRules(k.initial_step, k.min_step, k.max_step, max_failures=k.max_failures)
    begin = model.ring_radius()
    for radius in radii:
        for _ in natural_parameter(model, begin, radius, rules):
            pass
        begin = radius
        states.append((f"r_c = {radius:g} nm", model.save()))
    softest = []
    print("| state | s | negative pivots beyond the constraints | lowest θ (pN/nm³) | n | normal fraction | residual "
          "| radius control: negative pivots beyond, θ |")
    print("|---|---|---|---|---|---|---|---|")
    for name, snapshot in states:
        for scale in scales:
            model.restore(snapshot)
            model.stability_shear_scale.value = scale
            out = {}
            for control in ("pressure", "radius"):
                model.set_control(control)
                out[control] = (model.stability(), *model.lowest_mode(max_it=60))
            inertia, mode, shape = out["pressure"]
            bordered, bordered_mode, _ = out["radius"]
            print(f"| {name} | {scale:g} | {inertia.excess} | {mode.value:.4e} | {shape['mode_number']} | "
                  f"{shape['normal_fraction']:.3f} | {mode.residual:.1e} | {bordered.excess}, "
                  f"{bordered_mode.value:.4e} |", flush=True)
            if inertia.excess > 0 and scale >= 0.1:
                softest.append((name, scale, inertia.excess))
    print()
    print("| state | s | negative pivots beyond | the 6 eigenpairs nearest zero (SLEPc): θ (pN/nm³), n, normal fraction |")
    print("|---|---|---|---|")
    for name, scale, excess in softest:
        model.restore(dict(states)[name])
        model.stability_shear_scale.value = scale
        model.set_control("pressure")
        model.stability()
        modes = model.softest_modes(count=6)
        listing = "; ".join(f"{m['theta']:.3e}, {m['mode_number']}, {m['normal_fraction']:.2f}" for m in modes)
        print(f"| {name} | {scale:g} | {excess} | {listing} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
