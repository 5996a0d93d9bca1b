"""The buckled (stable) path against the round one under mesh refinement (issue #8, item 6).

Reads finished ``neck3d`` runs with ``control.follow = "both"`` (``series_3d.csv``: the stable path,
``series_3d_round.csv``: the round path of the same mesh), one per mesh, and prints a markdown table of

* the first critical point (``summary.json`` ``critical_points``): collar radius, line load;
* at each collar radius asked: the line load of both paths and their ratio, and the ratio of their
  energy rise above the unpinched state (the energy barrier): the discrete internal energy (Helfrich plus
  the C0 edge terms, whose rise at fixed area is the collar's work; continued across remeshes,
  ``internal_energy_continued_pNnm``, where the runs recorded that) where the runs recorded it, else the
  Helfrich part alone (``bending_energy_pNnm``, which misses that work by several per cent on the quick
  mesh; the table's header says which);

and, with three meshes whose sizes are a constant ratio apart, per quantity the observed order
p = log(|q₁ − q₂| / |q₂ − q₃|) / log(h₁/h₂), the Richardson extrapolation q₃ + (q₃ − q₂)/((h₂/h₃)^p − 1)
and the error bar of the finest mesh: |q₃ − q_Richardson| where 0.5 ≤ p ≤ 4 (asymptotic enough to
extrapolate), else the last change |q₃ − q₂| (said so).

A path's value at a collar radius is the linear interpolation between its two states around it (the
column ``from state`` gives the distance, nm, to the nearest one: the runs step 0.25 nm from the
unpinched radius, so most targets lie 0.001 nm from a state, and the last, the run's own end, on one).
An interval whose inner state left a saddle spans two branches (the flow's jump): there the outer state's
branch is extrapolated linearly from its last two states, and where that reaches more than 5 % of the
interval in, the value is marked † and left out of the extrapolation.

Usage: ``.venv/bin/python benchmarks/paths_convergence.py H1=RUN_DIR1 H2=RUN_DIR2 H3=RUN_DIR3
[--radii 18.75,18.5,18.25,18.0]`` (H: the far mesh size, nm).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from studies.neck3d import CONTINUED_ENERGY as CONTINUED, INTERNAL_ENERGY as INTERNAL, energy_key  # noqa: E402

LOAD, ENERGY, RADIUS = "line_load_pN_per_nm", "bending_energy_pNnm", "collar_radius_nm"


def read_series(path: Path) -> list[dict]:
    """The rows of a series CSV, numbers as floats."""
    with open(path, newline="") as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def at_radius(rows: list[dict], key: str, radius: float) -> tuple[float, float, bool]:
    """(value of ``key`` interpolated linearly in collar radius at ``radius``, distance to the nearest state,
    whether the interval's inner state left a saddle: then the two states lie on different branches, and
    the interpolation spans the flow's jump); nan outside the path's radii. The path's radii decrease
    monotonically (radius control)."""
    distances = [abs(r[RADIUS] - radius) for r in rows]
    nearest = min(distances)
    if nearest < 1e-6:                      # a state of the path (the run's end, to rounding)
        return rows[distances.index(nearest)][key], nearest, False
    for i, (a, b) in enumerate(zip(rows, rows[1:])):
        hi, lo = a[RADIUS], b[RADIUS]
        if lo <= radius <= hi and hi > lo:
            if b.get("left_saddle", 0.0) > 0.5 and i > 0 and rows[i - 1][RADIUS] > hi:
                # b is on another branch: extrapolate a's branch from its two states (a and the one before)
                before = rows[i - 1]
                slope = (a[key] - before[key]) / (a[RADIUS] - before[RADIUS])
                return a[key] + slope * (radius - hi), nearest, (hi - radius) > 0.05 * (hi - lo)
            t = (hi - radius) / (hi - lo)
            return a[key] + t * (b[key] - a[key]), nearest, b.get("left_saddle", 0.0) > 0.5
    return math.nan, nearest, False


def path_figures(run_dir: Path, radii: list[float]) -> dict:
    """Critical point and, per radius, both paths' line load and energy rise and their ratios."""
    stable = read_series(run_dir / "series_3d.csv")
    round_ = read_series(run_dir / "series_3d_round.csv")
    summary = json.loads((run_dir / "summary.json").read_text())
    critical = summary["critical_points"][0] if summary.get("critical_points") else {}
    energy = energy_key(set(stable[0]) & set(round_[0]))
    out = {"energy": energy, "dofs": int(stable[0]["dofs"]), "critical_radius": critical.get(RADIUS, math.nan),
           "critical_load": critical.get(LOAD, math.nan), "at": {}}
    for radius in radii:
        load_s, d_s, jump = at_radius(stable, LOAD, radius)
        load_r, d_r, _ = at_radius(round_, LOAD, radius)
        rise_s = at_radius(stable, energy, radius)[0] - stable[0][energy]
        rise_r = at_radius(round_, energy, radius)[0] - round_[0][energy]
        out["at"][radius] = {"stable_load": load_s, "round_load": load_r, "load_ratio": load_s / load_r,
                             "stable_rise": rise_s, "round_rise": rise_r, "rise_ratio": rise_s / rise_r,
                             "from_state": max(d_s, d_r), "across_exit": jump}
    return out


def extrapolate(values: list[float], sizes: list[float]) -> tuple[float, float, float, str]:
    """(observed order p, Richardson value, error bar of the finest, how the bar was got) of three values on
    meshes of sizes ``sizes`` (coarse to fine, a constant ratio apart)."""
    q1, q2, q3 = values
    ratio = sizes[0] / sizes[1]
    if q2 == q3 or q1 == q2:
        return math.nan, math.nan, abs(q3 - q2), "no change between two meshes: last change"
    if (q1 - q2) * (q2 - q3) < 0:
        return math.nan, math.nan, abs(q3 - q2), "not monotone: last change"
    p = math.log(abs(q1 - q2) / abs(q2 - q3)) / math.log(ratio)
    rich = q3 + (q3 - q2) / (ratio ** p - 1.0)
    if 0.5 <= p <= 4.0:
        return p, rich, abs(q3 - rich), "Richardson"
    return p, rich, abs(q3 - q2), "order outside [0.5, 4]: last change"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="H=RUN_DIR, coarse to fine")
    parser.add_argument("--radii", default="18.75,18.5,18.25,18.0")
    args = parser.parse_args(argv)
    radii = [float(x) for x in args.radii.split(",")]
    meshes = []
    for spec in args.runs:
        size, _, directory = spec.partition("=")
        meshes.append((float(size), path_figures(Path(directory), radii)))
    print("| far mesh (nm) | dofs | critical collar radius (nm) | critical line load (pN/nm) |\n|---|---|---|---|")
    for size, fig in meshes:
        print(f"| {size:g} | {fig['dofs']} | {fig['critical_radius']:.4f} | {fig['critical_load']:.4f} |")
    energies = {fig["energy"] for _, fig in meshes}
    labels = {CONTINUED: "internal energy (continued across remeshes)", INTERNAL: "internal energy",
              ENERGY: "Helfrich energy"}
    label = labels[energies.pop()] if len(energies) == 1 else "energy (mixed!)"
    print("\n| collar radius (nm) | far mesh (nm) | line load, stable path (pN/nm) | round path | ratio | "
          f"{label} rise, stable path (pN·nm) | round path | ratio |\n|---|---|---|---|---|---|---|---|")
    for r in radii:
        for size, fig in meshes:
            a = fig["at"][r]
            mark = " †" if a["across_exit"] else ""
            print(f"| {r:g} | {size:g} | {a['stable_load']:.4f}{mark} | {a['round_load']:.4f} | "
                  f"**{a['load_ratio']:.4f}**{mark} | {a['stable_rise']:.1f}{mark} | {a['round_rise']:.1f} | "
                  f"**{a['rise_ratio']:.4f}**{mark} |")
    if any(fig["at"][r]["across_exit"] for _, fig in meshes for r in radii):
        print("\n† in an interval that ends in a saddle exit (two branches), extrapolated more than 5 % of it from "
              "the outer state's branch: not used below")
    far = max(max(fig["at"][r]["from_state"] for r in radii) for _, fig in meshes)
    print(f"\nlargest distance from a target radius to the nearest state of either path: {far:.4f} nm")
    if len(meshes) == 3:
        sizes = [m[0] for m in meshes]
        print("\n| quantity | observed order | Richardson | finest mesh | error bar of the finest | bar from |")
        print("|---|---|---|---|---|---|")
        rows = [("critical radius (nm)", [m[1]["critical_radius"] for m in meshes]),
                ("critical line load (pN/nm)", [m[1]["critical_load"] for m in meshes])]
        for r in radii:
            if any(m[1]["at"][r]["across_exit"] for m in meshes):
                continue
            rows.append((f"line-load ratio at {r} nm", [m[1]["at"][r]["load_ratio"] for m in meshes]))
            rows.append((f"energy-rise ratio at {r} nm", [m[1]["at"][r]["rise_ratio"] for m in meshes]))
        for name, values in rows:
            p, rich, bar, how = extrapolate(values, sizes)
            print(f"| {name} | {p:.2f} | {rich:.4f} | {values[2]:.4f} | {bar:.4f} | {how} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
