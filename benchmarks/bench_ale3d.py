"""The ALE 3D tube (solvers/ale3d.py) against its axisymmetric twin: error and cost per mesh.

For each mesh (``--meshes size,collar_size ...``, nm) the quick tube config with
``fem.formulation = "ale"`` and a normal collar is built, solved unpinched
and driven by radius control through the collar radii ``--radii`` (nm); at each
one the 3D line load is compared with the axisymmetric model of the same
problem (tension reservoir, normal band in the height; solvers/axisym_neck.py
solve_radius at the 3D collar radius, tol 1e-8). Also recorded: the unpinched collar radius and axial force (exact
20 nm and 50.27 pN), the steps, Newton iterations, wall time of the curve, the
element quality and the n = 1, 2 amplitudes of the collar ring.

``--stiffness k ...`` repeats each mesh for each mesh-equation stiffness k
(pN/nm, ``fem.mesh_stiffness``); ``--tangential k_t ...`` adds at each radius
the stability count (negative pivots beyond the border) and the lowest θ of
the reduced tangent and of the penalty tangent Hess Π + k_t ∫|P_t δu|² dA
for each k_t (pN/nm³) (solvers/ale3d.py, "Stability").

Run alone on the machine (timings):

    .venv/bin/python benchmarks/bench_ale3d.py --meshes 4,1 3,0.75 2,0.5 --radii 15 10 5 2 \\
        --out benchmarks/ale3d.md
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict.config import load_config  # noqa: E402
from solvers.continuation import ContinuationError, StepRules, natural_parameter  # noqa: E402
from studies import neck3d  # noqa: E402


def run_mesh(size: float, collar_size: float, radii, step: float, overrides, stiffness=None,
             tangential=()) -> dict:
    extra = [] if stiffness is None else [f"fem.mesh_stiffness={stiffness}"]
    cfg = load_config("neck3d_tube_quick", [f"fem.mesh_size={size}", f"fem.collar_mesh_size={collar_size}",
                                            'fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"',
                                            "control.stability=false", *overrides, *extra])
    twin = neck3d.AxisymTwin.traced(cfg, 0.98 * min(radii))
    start = time.perf_counter()
    model = neck3d.build_model(cfg)
    built = time.perf_counter() - start
    first = model.solve_at(0.0)
    if not first.converged:
        raise RuntimeError(f"mesh {size}: the unpinched tube did not converge ({first.reason_name})")
    out = {"size": size, "collar_size": collar_size, "k": cfg.fem.mesh_stiffness, "dofs": model.num_dofs,
           "build_s": built,
           "r0": model.ring_radius(), "axial_force": model.axial_force(), "points": [], "stopped": ""}
    model.set_control("radius")
    rules = StepRules(step, 0.01, step, max_failures=6)
    t0 = time.perf_counter()
    steps = iterations = 0
    current = model.ring_radius()
    for target in radii:
        try:
            for st in natural_parameter(model, current, target, rules):
                steps += 1
                iterations += st.iterations
        except ContinuationError as exc:
            out["stopped"] = f"at {model.ring_radius():.3f} nm: {exc}"
            break
        current = model.ring_radius()
        rec = model.record(neck3d.NECK_WINDOW)
        axi = twin.line_load(current)
        out["points"].append({"radius": current, "load": rec["line_load_pN_per_nm"], "axisym": axi,
                              "rel": rec["line_load_pN_per_nm"] / axi - 1.0, "time": time.perf_counter() - t0,
                              "steps": steps, "iterations": iterations, "q_min": rec["min_element_quality"],
                              "mode1": rec["mode1_amplitude"], "mode2": rec["mode2_amplitude"],
                              "pinch": rec["pinch_radius_nm"], "excess": tangential_counts(model, tangential)})
        print(f"mesh {size}/{collar_size}: r = {current:.3f} nm, line load {rec['line_load_pN_per_nm']:.5f} "
              f"(axisym {axi:.5f}, {out['points'][-1]['rel']:+.3%}), {steps} steps, {iterations} Newton, "
              f"{time.perf_counter() - t0:.1f} s, min quality {rec['min_element_quality']:.3f}, "
              f"excess negatives {out['points'][-1]['excess']}", flush=True)
    out["last_radius"] = model.ring_radius()
    return out


def tangential_counts(model, tangential) -> dict:
    """{"reduced": negatives beyond the border of the reduced tangent, k_t: those of the penalty tangent
    at each k_t} at the current state, with the lowest θ of each (pN/nm³); the config's tangent and
    k_t restored. Empty when ``tangential`` is."""
    if not tangential:
        return {}
    default_kind, default_kt = model.stability_tangent, float(model.tangential_stiffness.value)
    counts = {}
    try:
        model.set_stability_tangent("reduced")
        counts["reduced"] = (model.stability().excess, model.lowest_mode()[0].value)
        model.set_stability_tangent("penalty")
        for k_t in tangential:
            model.tangential_stiffness.value = k_t
            counts[k_t] = (model.stability().excess, model.lowest_mode()[0].value)
    finally:
        model.tangential_stiffness.value = default_kt
        model.set_stability_tangent(default_kind)
    return counts


def table(results, radii) -> str:
    lines = ["| mesh (nm) | k (pN/nm) | dofs | unpinched r (nm) | axial force (pN) | " +
             " | ".join(f"r = {r:g}: rel. error, time (s), Newton, q_min" for r in radii) + " | last r (nm) |",
             "|---|---|---|---|---|" + "---|" * len(radii) + "---|"]
    for res in results:
        cells = []
        for i in range(len(radii)):
            if i < len(res["points"]):
                p = res["points"][i]
                cells.append(f"{p['rel']:+.3%}, {p['time']:.0f}, {p['iterations']}, {p['q_min']:.3f}")
            else:
                cells.append("not reached")
        lines.append(f"| {res['size']:g} / {res['collar_size']:g} | {res['k']:g} | {res['dofs']} | {res['r0']:.4f} | "
                     f"{res['axial_force']:.3f} | " + " | ".join(cells) + f" | {res['last_radius']:.3f} |")
    return "\n".join(lines)


def count_table(results, radii, tangential) -> str:
    """Negative pivots beyond the border and lowest θ per tangent (rows) at each radius reached (columns)."""
    if not tangential:
        return ""
    lines = ["| mesh (nm) | k (pN/nm) | tangent | " + " | ".join(f"r = {r:g}" for r in radii) + " |",
             "|---|---|---|" + "---|" * len(radii)]
    for res in results:
        for key in ["reduced", *tangential]:
            cells = [f"{p['excess'][key][0]}, θ {p['excess'][key][1]:.3e}" if p is not None else "not reached"
                     for p in res["points"] + [None] * (len(radii) - len(res["points"]))]
            label = "reduced" if key == "reduced" else f"penalty, k_t = {key:g} pN/nm³"
            lines.append(f"| {res['size']:g} / {res['collar_size']:g} | {res['k']:g} | {label} | "
                         + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", nargs="+", default=["4,1"], help="size,collar_size pairs (nm)")
    ap.add_argument("--radii", nargs="+", type=float, default=[15.0, 10.0, 5.0, 2.0])
    ap.add_argument("--step", type=float, default=1.0, help="largest radius step (nm)")
    ap.add_argument("--set", nargs="*", default=[], help="further config overrides")
    ap.add_argument("--stiffness", nargs="*", type=float, default=[None],
                    help="mesh-equation stiffnesses k (pN/nm) to run each mesh with (default: the config's)")
    ap.add_argument("--tangential", nargs="*", type=float, default=[],
                    help="tangential penalties k_t (pN/nm³) of the stability counts at each radius")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--verbose", action="store_true", help="log the solvers' steps (INFO)")
    args = ap.parse_args(argv)
    if args.verbose:
        import logging

        logging.basicConfig(level=logging.WARNING, format="%(relativeCreated)8.0f ms %(name)s: %(message)s")
        for name in ("solvers", "studies"):
            logging.getLogger(name).setLevel(logging.DEBUG)
    results = []
    for spec in args.meshes:
        size, collar_size = (float(v) for v in spec.split(","))
        for k in args.stiffness:
            results.append(run_mesh(size, collar_size, args.radii, args.step, args.set, k, args.tangential))
    text = table(results, args.radii)
    counts = count_table(results, args.radii, args.tangential)
    if counts:
        text += "\n\nStability: negative pivots beyond the border, lowest θ (pN/nm³):\n\n" + counts
    stops = [f"- mesh {r['size']:g}/{r['collar_size']:g}, k = {r['k']:g} stopped {r['stopped']}"
             for r in results if r["stopped"]]
    print(text)
    print("\n".join(stops))
    if args.out:
        cmd = " ".join(["benchmarks/bench_ale3d.py", *(argv if argv is not None else sys.argv[1:])])
        args.out.write_text(f"# ALE 3D tube against the axisymmetric model\n\nMade by `.venv/bin/python {cmd}` "
                            f"({time.strftime('%Y-%m-%d')}).\n\n{text}\n\n" + "\n".join(stops) + "\n")


if __name__ == "__main__":
    main()
