"""Benchmark: the 3D tube neck (studies/neck3d.py) under mesh refinement, against the axisymmetric model.

For each mesh (far size, collar size) it builds the neck3d_tube problem,
solves the unpinched state, follows the collar radius down to ``--radius``
(radius control, the config's step rules), and records per mesh: dofs,
build time (JIT warm: run once before to compile), the curve's wall time,
Newton iterations (first solves + relaxation passes), and the line load's
relative difference from the axisymmetric model of the same problem
(solvers.axisym_neck at tol 1e-8, interpolated at the 3D collar radius) at
the requested radii.

    .venv/bin/python benchmarks/bench_neck3d.py --radius 15 --at 19 18 17 16 15 \
        --meshes 8,2 4,1 2,0.5 > benchmarks/neck3d.md

One process, one run after another, on the same machine.
"""
from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict.config import load_config  # noqa: E402
from solvers.axisym_neck import trace_constriction  # noqa: E402
from solvers.continuation import ContinuationError, StepRules, natural_parameter  # noqa: E402
from studies import neck3d  # noqa: E402


def axisym_curve(cfg, radius_min):
    curve = trace_constriction(neck3d.axisym_setup(cfg), radius_min, points=200, tol=1e-8)
    r = np.array([s.collar_radius for s in curve.states])
    return r[::-1], curve.line_load[::-1]


def run_mesh(cfg, radius, at, axi):
    t0 = time.perf_counter()
    model = neck3d.build_model(cfg)
    built = time.perf_counter() - t0
    first = model.solve_at(0.0)
    assert first.converged, first.reason_name
    model.set_control("radius")
    k = cfg.control
    rules = StepRules(k.initial_step, k.min_step, k.max_step, max_failures=k.max_failures)
    points, iterations, stop = [], first.iterations + model.relax_iterations, ""
    targets = sorted(at, reverse=True)
    t1 = time.perf_counter()
    try:
        # step onto each comparison radius exactly: one natural-parameter curve per interval
        start = model.ring_radius()
        for target in targets:
            for step in natural_parameter(model, start, target, rules):
                iterations += step.iterations + model.relax_iterations
            start = target
            rec = model.record()
            points.append((target, rec["line_load_pN_per_nm"], rec["min_element_quality"],
                           max(rec[f"mode{n}_amplitude"] for n in range(1, 7))))
            if target <= radius:
                break
    except ContinuationError as exc:
        stop = str(exc)
    curve = time.perf_counter() - t1
    errors = {r: load / float(np.interp(r, *axi)) - 1.0 for r, load, _, _ in points}
    return dict(dofs=model.num_dofs, build=built, curve=curve, iterations=iterations, errors=errors,
                quality=min((q for _, _, q, _ in points), default=math.nan),
                modes=max((a for _, _, _, a in points), default=math.nan), stop=stop)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--config", default="neck3d_tube")
    ap.add_argument("--radius", type=float, default=15.0)
    ap.add_argument("--at", type=float, nargs="+", default=[19.0, 18.0, 17.0, 16.0, 15.0])
    ap.add_argument("--meshes", nargs="+", default=["8,2", "4,1", "2,0.5"])
    args = ap.parse_args()
    base = load_config(args.config)
    axi = axisym_curve(base, min(args.at) - 0.5)
    print(f"# 3D tube neck against the axisymmetric model ({args.config})\n")
    print(f"Command: `.venv/bin/python benchmarks/bench_neck3d.py --config {args.config} --radius {args.radius:g} "
          f"--at {' '.join(f'{a:g}' for a in args.at)} --meshes {' '.join(args.meshes)}`  ")
    print(f"Machine: {platform.node()}, {platform.processor() or platform.machine()}; one process; "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.\n")
    print("Line load error = 3D P·h over the axisymmetric line load at the same collar radius, minus 1.\n")
    cols = " | ".join(f"err r={a:g}" for a in args.at)
    print(f"| far / collar size (nm) | dofs | build (s) | curve (s) | Newton its | {cols} | min quality | max mode amp | stop |")
    print("|" + "---|" * (8 + len(args.at)))
    for spec in args.meshes:
        far, col = (float(v) for v in spec.split(","))
        cfg = load_config(args.config, [f"fem.mesh_size={far}", f"fem.collar_mesh_size={col}"])
        out = run_mesh(cfg, args.radius, args.at, axi)
        errs = " | ".join(f"{100 * out['errors'][a]:+.2f} %" if a in out["errors"] else "–" for a in args.at)
        print(f"| {far:g} / {col:g} | {out['dofs']} | {out['build']:.1f} | {out['curve']:.1f} | {out['iterations']} | "
              f"{errs} | {out['quality']:.3f} | {out['modes']:.1e} | {out['stop'][:80] or 'reached'} |", flush=True)


if __name__ == "__main__":
    main()
