"""Hemisphere benchmark: mesh size, dofs, JIT and assembly wall times, errors vs the exact answers.

Case: upper hemisphere of radius R = 20 nm on the unit-disk chart (stereographic
map, geometry.surfaces.hemisphere), κ = 160 pN·nm (standard convention), at the
exact P2 interpolant (u = 0, λ = 0.2 pN/nm). Exact: bending energy
∫(κ/2)(2H)² dA = 4πκ, ∫K dA = 2π (Gauss–Bonnet, geodesic equator).

Forms (from weakforms.helfrich, through tests/shell_cases.py):

* ``scalars``: ∫W dA (elementwise), Π_IP, ∫K dA, compiled at -O0;
* ``residual`` / ``jacobian``: dΠ and d²Π of Π = surface_energy + Π_IP over
  (u, λ) ∈ [P2]³ × P1, compiled with compat.form's default flags
  ($CONSTRICT_JIT_CFLAGS, default -O1).

JIT: the script runs itself twice as a worker with XDG_CACHE_HOME pointing to a
fresh temporary directory: the first worker compiles from scratch (``cold``;
FFCx kernels do not depend on the mesh, so only the first mesh pays, the
others load the kernels from the cache the first mesh filled), the second
finds every kernel on disk (``warm``). Assembly times are the best of 3 in the
warm worker.

Usage::

    .venv/bin/python benchmarks/bench_hemisphere.py [--sizes 0.2 0.1 0.05 0.025] \
        [--cflags=-O0,-O1] [--out benchmarks/hemisphere.md]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RADIUS = 20.0  # nm
KAPPA = 160.0  # pN·nm
SIGMA = 0.2  # pN/nm, the λ of the assembled state
DEFAULT_SIZES = (0.2, 0.1, 0.05, 0.025)  # unit-disk chart element size


def _timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def _best_of(fn, repeat=3) -> float:
    return min(_timed(fn)[1] for _ in range(repeat))


def worker(sizes) -> list[dict]:
    """Measure every size in this process (the JIT cache is whatever XDG_CACHE_HOME says)."""
    sys.path[:0] = [str(REPO), str(REPO / "tests")]
    import ufl
    import dolfinx.fem as fem
    import dolfinx.fem.petsc as fem_petsc

    import shell_cases as sc
    from constrict import compat
    from solvers.newton import assemble_scalar
    from weakforms import helfrich as hf

    rows = []
    for size in sizes:
        (shell, t_mesh) = _timed(lambda: sc.hemisphere_shell(size, RADIUS))
        p = sc.params(shell.mesh, kappa=KAPPA)
        w = fem.Function(shell.W)
        w.x.array[shell.map_l] = SIGMA
        kin = shell.ref
        scalar_exprs = {
            "bending": hf.bending_energy(kin, p, shell.dx),
            "penalty": sc.ip_energy(shell, kin, p),
            "gauss": kin.gauss_curvature * kin.area_density * shell.dx,
        }
        scalars, t_scalars = _timed(lambda: {k: compat.form(e, optimize=False)
                                             for k, e in scalar_exprs.items()})
        energy = sc.shell_energy(shell, w, p, interior_penalty=True)
        residual_expr = ufl.derivative(energy, w, ufl.TestFunction(shell.W))
        jacobian_expr = ufl.derivative(residual_expr, w, ufl.TrialFunction(shell.W))
        residual, t_residual = _timed(lambda: compat.form(residual_expr))
        jacobian, t_jacobian = _timed(lambda: compat.form(jacobian_expr))

        values = {k: assemble_scalar(f) for k, f in scalars.items()}
        t_asm_scalars = _best_of(lambda: [assemble_scalar(f) for f in scalars.values()])
        vec = fem_petsc.create_vector(residual)
        mat = fem_petsc.create_matrix(jacobian)

        def assemble_vec():
            with vec.localForm() as loc:
                loc.set(0.0)
            fem_petsc.assemble_vector(vec, residual)

        def assemble_mat():
            mat.zeroEntries()
            fem_petsc.assemble_matrix(mat, jacobian)
            mat.assemble()

        t_asm_res = _best_of(assemble_vec)
        t_asm_jac = _best_of(assemble_mat)
        vec.destroy()
        mat.destroy()
        exact_bending = 4 * math.pi * KAPPA
        rows.append({
            "chart_h": size,
            "h3d_max": 2 * RADIUS * size,  # stereographic map: |dX/dξ| = 2R/(1+ρ²) ≤ 2R
            "cells": shell.mesh.topology.index_map(2).size_global,
            "dofs": shell.W.dofmap.index_map.size_global * shell.W.dofmap.index_map_bs,
            "t_mesh": t_mesh,
            "t_jit_scalars": t_scalars, "t_jit_residual": t_residual, "t_jit_jacobian": t_jacobian,
            "t_asm_scalars": t_asm_scalars, "t_asm_residual": t_asm_res,
            "t_asm_jacobian": t_asm_jac,
            "err_bending": values["bending"] / exact_bending - 1,
            "err_bending_ip": (values["bending"] + values["penalty"]) / exact_bending - 1,
            "gauss": values["gauss"],
            "err_gauss": values["gauss"] / (2 * math.pi) - 1,
        })
    return rows


def _run_worker(sizes, cache_home: str, cflags: str) -> list[dict]:
    env = dict(os.environ, XDG_CACHE_HOME=cache_home, CONSTRICT_JIT_CFLAGS=cflags)
    cmd = [sys.executable, __file__, "--worker", "--sizes", *map(str, sizes)]
    out = subprocess.run(cmd, env=env, cwd=REPO, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _order(h, err):
    import numpy as np

    return float(np.polyfit(np.log(h), np.log(np.abs(err)), 1)[0])


def header(command: str) -> str:
    import dolfinx

    return "\n".join([
        "# Hemisphere benchmark",
        "",
        f"Made by `{command}` (dolfinx {dolfinx.__version__}, "
        f"{os.cpu_count()} cores, shared with other jobs: timings are indicative).",
        "",
    ]) + "\n"


def table(cold: list[dict], warm: list[dict], cflags: str) -> str:
    lines = [
        f"## Residual and Jacobian kernels compiled at `{cflags}`",
        "",
        f"Hemisphere R = {RADIUS:g} nm, κ = {KAPPA:g} pN·nm, P2 interpolant on the unit-disk chart; "
        "exact ∫(κ/2)(2H)² dA = 4πκ, ∫K dA = 2π. dofs: (u, λ) ∈ [P2]³ × P1. "
        "h3d: largest element size on the surface (2R × chart h, at the pole). "
        f"JIT: scalars (Eb, Π_IP, ∫K) at -O0; residual and Jacobian of surface_energy + Π_IP at "
        f"{cflags}. cold = empty cache (XDG_CACHE_HOME a new temporary directory), "
        "warm = same cache, new process. Assembly: best of 3, warm process.",
        "",
        "| chart h | h3d (nm) | cells | dofs | JIT cold scal/res/jac (s) | JIT warm scal/res/jac (s) "
        "| assembly scal/res/jac (s) | Eb err | Eb+Π_IP err | ∫K | ∫K − 2π |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c, w in zip(cold, warm):
        lines.append(
            f"| {w['chart_h']:g} | {w['h3d_max']:.2f} | {w['cells']} | {w['dofs']} "
            f"| {c['t_jit_scalars']:.2f} / {c['t_jit_residual']:.2f} / {c['t_jit_jacobian']:.2f} "
            f"| {w['t_jit_scalars']:.2f} / {w['t_jit_residual']:.2f} / {w['t_jit_jacobian']:.2f} "
            f"| {w['t_asm_scalars']:.3f} / {w['t_asm_residual']:.3f} / {w['t_asm_jacobian']:.3f} "
            f"| {w['err_bending']:.3e} | {w['err_bending_ip']:.3e} | {w['gauss']:.6f} "
            f"| {w['gauss'] - 2 * math.pi:.3e} |")
    h = [w["chart_h"] for w in warm]
    lines += [
        "",
        f"Observed orders (least-squares slope in chart h): Eb {_order(h, [w['err_bending'] for w in warm]):.2f}, "
        f"Eb + Π_IP {_order(h, [w['err_bending_ip'] for w in warm]):.2f}, "
        f"∫K {_order(h, [w['err_gauss'] for w in warm]):.2f}.",
        "",
        "The cold JIT is paid on the first mesh only (kernels do not depend on the mesh); later rows "
        "of the cold column are cache loads.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=float, nargs="+", default=list(DEFAULT_SIZES))
    parser.add_argument("--cflags", default="-O1",
                        help="comma-separated C flag sets of the residual/Jacobian kernels, one "
                             "table each (sets CONSTRICT_JIT_CFLAGS), e.g. --cflags=-O0,-O1")
    parser.add_argument("--out", type=Path, default=None, help="write the Markdown table here")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(worker(args.sizes)))
        return
    sections, summary = [], []
    flag_sets = [c.strip() for c in args.cflags.split(",") if c.strip()]
    for cflags in flag_sets:
        with tempfile.TemporaryDirectory(prefix="constrict-jit-") as cache_home:
            cold = _run_worker(args.sizes, cache_home, cflags)
            warm = _run_worker(args.sizes, cache_home, cflags)
        sections.append(table(cold, warm, cflags))
        summary.append(f"`{cflags}`: cold JIT {cold[0]['t_jit_jacobian']:.1f} s, assembly "
                       f"{warm[-1]['t_asm_jacobian']:.2f} s")
    command = ".venv/bin/python benchmarks/bench_hemisphere.py"
    if list(args.sizes) != list(DEFAULT_SIZES):
        command += f" --sizes {' '.join(f'{s:g}' for s in args.sizes)}"
    if flag_sets != ["-O1"]:
        command += f" --cflags={','.join(flag_sets)}"
    if args.out:
        command += f" --out {args.out}"
    text = header(command) + "\n".join(sections)
    if len(summary) > 1:
        text += (f"\n## Compile time against kernel speed\n\nJacobian, {warm[-1]['dofs']} dofs: "
                 + "; ".join(summary) + ".\n")
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
