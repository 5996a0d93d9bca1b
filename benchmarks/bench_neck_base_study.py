"""The base at the study's own setting (studies/configs/neck_base_study.toml; issue #9 part 3).

Traces the constriction curve of ``neck_base_study`` (the SI's base BCs: total area fixed, tube-end
height free; the f_pinch area band) and prints markdown tables: its limit points (refined by exact
solves, solvers.axisym_neck._limit_points), the study's Fig. S5 quantities along the curve, the local
tension λ on both sides of the collar, how the answer moves with g, the area fraction and the solver
tolerance, the same collar with the end height fixed, and the flat-edge radius x0 that would put
H = 0 at the study's y = 0.39 (Fig. S5).  Nothing is tuned: every variant is one key of the shipped
config changed.  Usage (one at a time on the shared machine)::

    .venv/bin/python benchmarks/bench_neck_base_study.py > /tmp/neck_base_study_tables.md
"""
from __future__ import annotations

import math
import platform
import resource
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from constrict.config import load_config  # noqa: E402
from solvers.axisym_neck import trace_constriction, unpinched  # noqa: E402
from studies.neck_constriction import setup_for  # noqa: E402

CONFIG = "neck_base_study"
VARIANTS = [("shipped (g 20, 1/200, tol 1e-6)", []),
            ("g = 10", ["collar.sharpness=10"]), ("g = 40", ["collar.sharpness=40"]),
            ("fraction 1/400", ["collar.area_fraction=0.0025"]), ("fraction 1/100", ["collar.area_fraction=0.01"]),
            ("tol 1e-8", ["continuation.tol=1e-8"]),
            ("end height fixed (total_area free)", ["geometry.total_area=free"])]


def rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def trace(overrides):
    cfg = load_config(CONFIG, overrides)
    k = cfg.continuation
    setup = setup_for(cfg, "base")
    t0 = time.perf_counter()
    curve = trace_constriction(setup, k.radius_min, points=k.points, tol=k.tol, load_max=k.load_max)
    return cfg, setup, curve, time.perf_counter() - t0


def collar_index(state, ell: float) -> int:
    """Profile node at the pinch point (the junction of the two segments; lengths are in ℓ)."""
    return int(np.argmin(np.abs(state.s - state.sol.lengths[0] * ell)))


def walk(overrides, step: float = 0.1) -> str:
    """Displacement control in ``step`` nm from the unpinched shape until a solve fails: the largest
    radial load met and where (a load maximum if the load then falls)."""
    from solvers.axisym_neck import NeckSolveError, solve_radius

    cfg = load_config(CONFIG, overrides)
    setup = setup_for(cfg, "base")
    st = ref = unpinched(setup, cfg.continuation.tol)
    best, last = (0.0, ref.collar_radius), None
    for r in np.arange(ref.collar_radius - step, cfg.continuation.radius_min, -step):
        try:
            st = solve_radius(setup, float(r), guess=st, tol=cfg.continuation.tol)
        except NeckSolveError:
            break
        last = st
        if st.radial_load > best[0]:
            best = (st.radial_load, st.collar_radius)
    falls = last is not None and last.radial_load < best[0]
    return (f"displacement control ({step:g} nm steps): largest radial load {best[0]:.5f} pN/nm at r_c "
            f"{best[1]:.3f} nm{', then falling to ' + format(last.radial_load, '.5f') + ' at ' + format(last.collar_radius, '.3f') if falls else ''}"
            f"; solves fail below r_c {last.collar_radius if last else ref.collar_radius:.3f} nm")


def limits_text(curve) -> str:
    if not curve.limits:
        return "none"
    return "; ".join(f"{lp.kind} at r_c {lp.collar_radius:.4f} nm (constriction {lp.constriction:.3f}), "
                     f"radial {lp.radial_load:.5f} pN/nm" for lp in curve.limits)


def main():
    print(f"`{' '.join(sys.argv)}` on {platform.node()}: python {platform.python_version()}, numpy "
          f"{np.__version__}, scipy {scipy.__version__}\n")
    cfg, setup, curve, wall = trace([])
    ref = curve.reference
    ell = setup.length_unit
    nodes = max(st.sol.t.size for st in curve.states)
    c = setup.collar
    print(f"## The shipped config\n\nflat edge x0 = {setup.outer_radius:g} nm, total area {ref.area:.1f} nm² "
          f"(fixed), band area {c.height:.2f} nm² ({cfg.collar.area_fraction:g} of it), tanh width "
          f"{c.edge_width:.2f} nm² (g = {cfg.collar.sharpness:g}), pinch point at area {c.position:.1f} nm² "
          f"from the edge; unpinched r_c = {ref.collar_radius:.4f} nm, end height {ref.height:.3f} nm, "
          f"end force {ref.axial_force:.3f} pN.\n")
    print(f"{len(curve.states)} points in {wall:.1f} s; largest mesh {nodes} nodes; peak RSS {rss_mb():.0f} MB; "
          f"stopped by: {curve.stop} (collar radius {curve.states[-1].collar_radius:.4f} nm, the other neck "
          f"{curve.states[-1].inner_neck:.3f} nm).\n")
    print("| limit point | r_c (nm) | constriction (nm) | radial load (pN/nm) | nominal load P·h (pN/nm) "
          "| energy (pN·nm) | near point |")
    print("|---|---|---|---|---|---|---|")
    for lp in curve.limits:
        print(f"| {lp.kind} | {lp.collar_radius:.4f} | {lp.constriction:.4f} | {lp.radial_load:.5f} "
              f"| {lp.line_load:.5f} | {lp.energy:.2f} | {lp.index} |")
    # Fig. S5 quantities and the local tension at chosen points
    stiff = curve.stiffness(radial=True)
    chosen = sorted({0, len(curve.states) // 8, len(curve.states) // 4}
                    | {lp.index for lp in curve.limits} | {len(curve.states) - 1})
    print("\n### Along the curve (study Fig. S5 panels; λ at chosen points)\n")
    print("λ_edge: at the flat edge (= σ); λ_above: above the band (constant there: λ' = −f·a_s is zero off "
          "the band); predicted drop = radial load × |cos ψ_c| (the tangential part of the radial force, "
          "ψ_c at the pinch point; exact for a band narrow against the change of ψ).\n")
    print("| point | constriction (nm) | radial load (pN/nm) | stiffness (pN/nm²) | H at collar (1/nm) "
          "| z_c (nm) | ψ_c | bending (pN·nm) | tension work (pN·nm) | λ_edge | λ_above | drop | predicted drop "
          "| end height (nm) | end force (pN) | end radius (nm) | other neck (nm) | nodes |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for i in chosen:
        st = curve.states[i]
        j = collar_index(st, ell)
        drop = st.tension[0] - st.tension[-1]
        pred = st.radial_load * abs(math.cos(st.psi[j]))
        print(f"| {i} | {ref.collar_radius - st.collar_radius:.3f} | {st.radial_load:.4f} | {stiff[i]:.4f} "
              f"| {st.H[j]:+.5f} | {st.z[j]:.2f} | {st.psi[j]:.3f} | {st.bending_energy:.1f} | {st.tension_work:.1f} | {st.tension[0]:.4f} "
              f"| {st.tension[-1]:+.4f} | {drop:.4f} | {pred:.4f} | {st.height:.2f} | {st.axial_force:+.2f} "
              f"| {st.r[-1]:.2f} | {st.inner_neck:.2f} | {st.sol.t.size} |")
    # sensitivity
    print("\n## How the answer moves (one key of the shipped config changed)\n")
    print("| variant | points | time (s) | max nodes | stop | load max: r_c (nm), constriction (nm), radial load "
          "(pN/nm) | other limit points |")
    print("|---|---|---|---|---|---|---|")
    for name, overrides in VARIANTS:
        if overrides:
            try:
                _, _, cv, wall = trace(overrides)
            except Exception as exc:  # noqa: BLE001 - reported in the table, not hidden
                print(f"| {name} | – | – | – | failed: {str(exc)[:300]} | {walk(overrides)} | – |", flush=True)
                continue
        else:
            cv = curve
        loads = [lp for lp in cv.limits if lp.kind == "load"]
        first = (f"{loads[0].collar_radius:.4f}, {loads[0].constriction:.4f}, {loads[0].radial_load:.5f}"
                 if loads else "no load fold")
        others = [lp for lp in cv.limits if not (loads and lp is loads[0])]
        other = "; ".join(f"{lp.kind} r_c {lp.collar_radius:.4f}, radial {lp.radial_load:.5f}" for lp in others)
        print(f"| {name} | {len(cv.states)} | {wall:.1f} | {max(s.sol.t.size for s in cv.states)} | {cv.stop} "
              f"(r_c {cv.states[-1].collar_radius:.3f}) | {first} | {other or 'none'} |", flush=True)
    # x0 that puts H = 0 at the study's y = 0.39 R0 = 7.8 nm
    print("\n## Height of H = 0 on the unpinched base against the flat-edge radius x0 (Fig. S5: y = 0.39 R0 "
          "= 7.8 nm)\n")
    print("| x0 (nm) | x0/R0 | end height (nm) | z at H = 0 (nm) | y = z/R0 | area (nm²) | α_tot = area/2πR0² |")
    print("|---|---|---|---|---|---|---|")
    base = replace(setup, end="height", total_area=None)
    for x0, height in [(40.0, 80.0), (50.0, 80.0), (60.0, 80.0), (80.0, 80.0), (100.0, 80.0), (150.0, 80.0),
                       (200.0, 80.0), (60.0, 60.0), (60.0, 120.0)]:
        st = unpinched(replace(base, outer_radius=x0, length=height, collar=replace(base.collar, measure="height", side="centred", position=0.5 * height,
                                                   height=1.0, edge_width=0.25)),
                       cfg.continuation.tol)
        k = np.nonzero((st.H[:-1] < 0) & (st.H[1:] >= 0))[0]
        z0 = float(np.interp(0.0, st.H[k[-1]:k[-1] + 2], st.z[k[-1]:k[-1] + 2])) if k.size else math.nan
        print(f"| {x0:g} | {x0 / setup.radius:g} | {height:g} | {z0:.3f} | {z0 / setup.radius:.3f} | {st.area:.0f} "
              f"| {st.area / (2 * math.pi * setup.radius ** 2):.3f} |", flush=True)
    print(f"\npeak RSS of the whole benchmark {rss_mb():.0f} MB")


if __name__ == "__main__":
    main()
