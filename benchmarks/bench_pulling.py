"""Benchmark: 3D tube pulling (study validation case) against the axisymmetric model.

For each mesh (fem.mesh_size : fem.hole_mesh_size, nm) the study's case
(κ = 20 pN·nm, σ = 0.1 pN/nm, patch 20 nm, hole 0.2 nm) is pulled by height
control to ``--height`` nm; every converged step's force is compared with the
axisymmetric traction-edge solution at the same height (solvers.axisym,
solve_bvp at tol 1e-8, relative accuracy ~1e-7: the reference). Reported:
dofs, setup time (mesh + forms; JIT cold = empty cache in a fresh process,
warm = cached), continuation wall time, steps, Newton iterations, the largest
relative force error over the steps and the error at the last height.

On the largest mesh the linear solver is measured at the final state: one
Jacobian and residual assembly, MUMPS LU with each fill-reducing ordering
(ICNTL(7)) for the first factorization and a numeric refactorization that
reuses the symbolic analysis (what every Newton iteration after the first
does, since the sparsity pattern is fixed), and any other direct solver this
PETSc has (SuperLU_dist, UMFPACK).

    .venv/bin/python benchmarks/bench_pulling.py --out benchmarks/pulling.md

Options: --meshes 2:0.05,1:0.05,0.7:0.035 --height 10 --solver-mesh LAST.
Each mesh runs in its own process (so a failure or the memory of one does
not affect the next); the cold-JIT time is measured once, first.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def _problem(mesh_size, hole_mesh_size, **fem_overrides):
    import dataclasses

    from constrict import config as C
    from solvers.pulling3d import TubePulling3D

    fem = dataclasses.replace(C.FemSection(), mesh_size=mesh_size, hole_mesh_size=hole_mesh_size,
                              **fem_overrides)
    t0 = time.perf_counter()
    problem = TubePulling3D(C.MembraneSection(), C.GeometrySection(), fem)
    return problem, fem, time.perf_counter() - t0


def worker_setup(mesh_size, hole_mesh_size) -> dict:
    """Time the construction only (used with an empty JIT cache for the cold figure)."""
    _, _, t_setup = _problem(mesh_size, hole_mesh_size)
    return {"t_setup": t_setup}


def worker_case(mesh_size, hole_mesh_size, height, solver_study) -> dict:
    import dataclasses

    import numpy as np

    from constrict import config as C
    from solvers import axisym

    problem, fem, t_setup = _problem(mesh_size, hole_mesh_size)
    loading = dataclasses.replace(C.LoadingSection(), height_max=height)
    t0 = time.perf_counter()
    records = list(problem.continuation(loading, fem))
    t_run = time.perf_counter() - t0
    setup = axisym.PullingSetup(kappa=20.0, sigma=0.1, patch_radius=20.0, hole_radius=0.2)
    guess, errors = None, []
    for rec in records:
        guess = axisym.solve_height(setup, rec["height_nm"], guess=guess)
        errors.append((rec["force_pN"] - guess.force) / guess.force)
    out = {
        "mesh_size": mesh_size, "hole_mesh_size": hole_mesh_size, "dofs": problem.num_dofs,
        "t_setup": t_setup, "t_run": t_run, "steps": len(records),
        "newton": int(sum(r["newton_iterations"] for r in records)),
        "max_err": float(np.max(np.abs(errors))), "last_err": float(errors[-1]),
        "last_force": records[-1]["force_pN"], "last_height": records[-1]["height_nm"],
    }
    if solver_study:
        out["solvers"] = _solver_study(problem)
    return out


def _solver_study(problem) -> list[dict]:
    """Assembly and direct-solver timings at the current (converged) state."""
    from petsc4py import PETSc

    from constrict import compat

    s = problem.solver
    x = compat.petsc_vec(problem.w)
    b = s.vector.duplicate()
    A = s.matrix
    t0 = time.perf_counter()
    s._assemble_residual(s.snes, x, b)
    t_res = time.perf_counter() - t0
    t0 = time.perf_counter()
    s._assemble_jacobian(s.snes, x, A, A)
    t_jac = time.perf_counter() - t0
    rows = [{"what": "assemble residual", "t": t_res}, {"what": "assemble Jacobian", "t": t_jac}]
    configs = [("mumps", {"mat_mumps_icntl_7": v}, name) for v, name in
               ((0, "AMD"), (2, "AMF"), (3, "SCOTCH"), (4, "PORD"), (5, "METIS"), (7, "auto"))]
    for pkg in ("superlu_dist", "umfpack", "superlu"):
        if PETSc.Sys.hasExternalPackage(pkg):
            configs.append((pkg, {}, ""))
    for k, (pkg, opts, name) in enumerate(configs):
        prefix = f"bench{k}_"
        o = PETSc.Options()
        o[prefix + "pc_factor_mat_solver_type"] = pkg
        if pkg == "mumps":
            o[prefix + "mat_mumps_icntl_14"] = 200
        for key, value in opts.items():
            o[prefix + key] = value
        ksp = PETSc.KSP().create(A.getComm())
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(A)
        ksp.setType("preonly")
        ksp.getPC().setType("lu")
        ksp.setFromOptions()
        dx = b.duplicate()
        row = {"what": f"{pkg} {name}".strip()}
        try:
            t0 = time.perf_counter()
            ksp.setUp()
            row["t_first"] = time.perf_counter() - t0
            t0 = time.perf_counter()
            ksp.solve(b, dx)
            row["t_solve"] = time.perf_counter() - t0
            r = b.duplicate()
            A.mult(dx, r)
            r.axpy(-1.0, b)
            row["rel_residual"] = r.norm() / b.norm()
            # numeric refactorization with the symbolic analysis kept (same pattern)
            A.assemble()
            ksp.setOperators(A)
            t0 = time.perf_counter()
            ksp.setUp()
            ksp.solve(b, dx)
            row["t_refactor"] = time.perf_counter() - t0
        except PETSc.Error as exc:  # a solver that fails on this saddle-point matrix
            row["error"] = f"PETSc error {exc.ierr}"
        rows.append(row)
        ksp.destroy()
    return rows


def _run(args: list[str], env=None) -> dict:
    cmd = [sys.executable, __file__, "--worker", json.dumps(args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else "failed"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _markdown(command, height, cold, results) -> str:
    import dolfinx

    lines = [
        "# 3D tube pulling benchmark", "",
        f"Made by `{command}` (dolfinx {dolfinx.__version__}, 2 cores).", "",
        f"Study validation case: κ = 20 pN·nm, σ = 0.1 pN/nm, patch 20 nm, hole 0.2 nm, "
        f"height control to {height:g} nm, default fem options (α = 8, μ = shear_modulus, "
        "quadrature 6, adaptive steps from 0.5 nm). Error: (F_3D − F_axisym)/F_axisym at each "
        "converged step's height; reference = solvers.axisym (traction edge, tol 1e-8).", "",
        f"Setup with an empty JIT cache (fresh process, first mesh): {cold:.1f} s.", "",
        "| mesh_size : hole (nm) | dofs | setup warm (s) | run (s) | steps | Newton its (steps; relaxation passes not counted) | max |err| | err at last h | last h (nm) | F (pN) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        if "error" in r:
            lines.append(f"| {r['label']} | failed: {r['error']} |||||||||")
            continue
        lines.append(f"| {r['mesh_size']:g} : {r['hole_mesh_size']:g} | {r['dofs']} | {r['t_setup']:.1f} | "
                     f"{r['t_run']:.1f} | {r['steps']} | {r['newton']} | {100 * r['max_err']:.2f} % | "
                     f"{100 * r['last_err']:+.2f} % | {r['last_height']:.2f} | {r['last_force']:.4f} |")
    solver = next((r for r in reversed(results) if "solvers" in r), None)
    if solver:
        lines += ["", f"## Linear solver at the final state, {solver['dofs']} dofs", "",
                  "| step | first (analysis + factor) (s) | solve (s) | refactor + solve (s) | ‖Ax − b‖/‖b‖ |",
                  "|---|---|---|---|---|"]
        for row in solver["solvers"]:
            if "t_first" not in row:
                extra = row.get("error", "")
                t = row.get("t")
                lines.append(f"| {row['what']} | {t:.3f} |  |  | {extra} |" if t is not None
                             else f"| {row['what']} | {extra} ||||")
                continue
            lines.append(f"| {row['what']} | {row['t_first']:.3f} | {row['t_solve']:.3f} | "
                         f"{row.get('t_refactor', float('nan')):.3f} | {row.get('rel_residual', float('nan')):.1e} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--meshes", default="2:0.05,1:0.05,0.7:0.035")
    parser.add_argument("--height", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        kind, *rest = json.loads(args.worker)
        result = worker_setup(*rest) if kind == "setup" else worker_case(*rest)
        print(json.dumps(result))
        return
    meshes = [tuple(float(v) for v in m.split(":")) for m in args.meshes.split(",")]
    with tempfile.TemporaryDirectory(prefix="constrict-jit-") as cache_home:
        env = dict(os.environ, XDG_CACHE_HOME=cache_home)
        cold = _run(["setup", *meshes[0]], env=env).get("t_setup", float("nan"))
    results = []
    for i, (ms, hs) in enumerate(meshes):
        res = _run(["case", ms, hs, args.height, i == len(meshes) - 1])
        res["label"] = f"{ms:g} : {hs:g}"
        print(json.dumps(res), flush=True)
        results.append(res)
    command = "python benchmarks/bench_pulling.py" + (f" --out {args.out}" if args.out else "")
    if args.meshes != parser.get_default("meshes"):
        command += f" --meshes {args.meshes}"
    if args.height != parser.get_default("height"):
        command += f" --height {args.height:g}"
    text = _markdown(command, args.height, cold, results)
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
