"""Benchmark of the axisymmetric constriction solver (solvers/axisym_neck.py).

For each case: wall time of a whole constriction curve (unpinched → collar
radius 5 nm, ≥ 100 points, pseudo-arclength through folds) and per point,
against the error of the load at a fixed radius under refinement (the load at
tolerance tol vs tol/100, each solved independently by displacement control
from the unpinched shape).  Writes the markdown table to stdout::

    .venv/bin/python benchmarks/bench_neck.py            # all cases
    .venv/bin/python benchmarks/bench_neck.py cap tube   # some
    .venv/bin/python benchmarks/bench_neck.py --scan-base # which bases fold (collar height, direction, edge)

Run one at a time on the shared 2-core machine (single process, no threads
beyond numpy's).
"""
from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from solvers.axisym_neck import (Collar, NeckSetup, solve_radius, trace_constriction,  # noqa: E402
                                 unpinched)

CASES = {
    "cap": (NeckSetup(case="cap", tension="area", collar=Collar(position=0.0, measure="arclength")), 12.0),
    "tube": (NeckSetup(case="tube", collar=Collar(position=50.0)), 12.0),
    "base": (NeckSetup(case="base", length=80.0, collar=Collar(position=12.5)), 25.0),
    "tubule_cap": (NeckSetup(case="tubule", collar=Collar(position=90.0)), 9.0),
    "tubule_tube": (NeckSetup(case="tubule", collar=Collar(position=50.0)), 12.0),
    "tubule_base": (NeckSetup(case="tubule", collar=Collar(position=12.5)), 25.0),
    "tubule_base_free": (NeckSetup(case="tubule", height="free", collar=Collar(position=12.5)), 30.8),
}
HEIGHT_MAX = {"tubule_base_free": 250.0}   # nm: the free tip rises without bound (neck_whole_tubule_free)
TOLS = (1e-5, 1e-6)
RADIUS_MIN = 5.0
POINTS = 100


def load_at(setup, radius, tol):
    """Displacement control to ``radius`` in 8 steps from the unpinched shape at tolerance tol."""
    state = unpinched(setup, tol)
    for r in np.linspace(state.collar_radius, radius, 9)[1:]:
        state = solve_radius(setup, float(r), guess=state, tol=tol)
    return state


def main(names):
    print(f"# bench_neck ({platform.node()}, python {platform.python_version()}, numpy {np.__version__})\n")
    print("| case | tol | points | curve (s) | per point (s) | limit points | r_fix (nm) | load at r_fix (pN/nm) "
          "| rel. error vs tol/100 | nodes |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        setup, r_fix = CASES[name]
        for tol in TOLS:
            start = time.perf_counter()
            try:
                curve = trace_constriction(setup, RADIUS_MIN, points=POINTS, tol=tol,
                                           height_max=HEIGHT_MAX.get(name, float("inf")))
                elapsed = time.perf_counter() - start
                npts = len(curve.states)
                limits = "; ".join(f"{lp.kind} r={lp.collar_radius:.3f}" for lp in curve.limits) or "none"
            except Exception as exc:  # noqa: BLE001 - reported in the table
                elapsed, npts, limits = time.perf_counter() - start, 0, f"FAILED: {exc}"[:60]
            state = load_at(setup, r_fix, tol)
            exact = load_at(setup, r_fix, tol / 100)
            err = abs(state.line_load / exact.line_load - 1)
            per = elapsed / npts if npts else float("nan")
            print(f"| {name} | {tol:g} | {npts} | {elapsed:.2f} | {per:.3f} | {limits} | {r_fix:g} | "
                  f"{state.line_load:.8f} | {err:.1e} | {state.s.size} |", flush=True)


BASE_SCAN = [(4.0, "radial", 0.25), (6.0, "radial", 0.25), (8.0, "radial", 0.25), (10.0, "radial", 0.25),
             (11.0, "radial", 0.25), (12.5, "radial", 0.25), (10.0, "normal", 0.25), (10.0, "radial", 1.0)]


def scan_base():
    """Limit points of the base curve for several collar heights, directions and edge widths."""
    print("| collar z (nm) | direction | edge w (nm) | r0 (nm) | points | time (s) | limit points (r nm, load pN/nm, E pN nm) |")
    print("|---|---|---|---|---|---|---|")
    for z, direction, width in BASE_SCAN:
        setup = NeckSetup(case="base", length=80.0, collar=Collar(position=z, direction=direction, edge_width=width))
        start = time.perf_counter()
        curve = trace_constriction(setup, RADIUS_MIN, points=POINTS, tol=1e-6)
        limits = "; ".join(f"{lp.kind} ({lp.collar_radius:.4f}, {lp.line_load:.6f}, {lp.energy:.2f})"
                           for lp in curve.limits) or "none"
        print(f"| {z:g} | {direction} | {width:g} | {curve.reference.collar_radius:.3f} | {len(curve.states)} | "
              f"{time.perf_counter() - start:.1f} | {limits} |", flush=True)


if __name__ == "__main__":
    if sys.argv[1:] == ["--scan-base"]:
        scan_base()
    else:
        main(sys.argv[1:] or list(CASES))
