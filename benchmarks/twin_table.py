"""The 3D runs of one case against their axisymmetric twin, one row per run directory (a Markdown table).

    .venv/bin/python benchmarks/twin_table.py RUN_DIR... [--at 15 10 5]

Per run (its config.toml, summary.json and series_3d.csv, as `constrict run` writes them): the mesh (far /
collar element size, nm), dofs of the first mesh, the unpinched collar radius against the twin's, the continuation's wall
time and its Newton iterations (first solves plus normal passes, over every recorded step), the remeshes,
and at each radius of ``--at`` the relative line-load difference from the twin of the recorded state
nearest to it (its collar radius in brackets: the steps need not land on it; – where none is within
0.5 nm). Reads files only.
"""
from __future__ import annotations

import argparse
import csv
import json
import tomllib
from pathlib import Path


def _row(run: Path, radii) -> list[str]:
    config = tomllib.loads((run / "config.toml").read_text())
    summary = json.loads((run / "summary.json").read_text())
    with open(run / "series_3d.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    with open(run / "series_axisym.csv", newline="") as fh:
        twin_r0 = float(next(csv.DictReader(fh))["collar_radius_nm"])
    fem = config["fem"]
    r0 = float(rows[0]["collar_radius_nm"])
    iterations = sum(int(r["newton_iterations"]) + int(r["relax_iterations"] or 0) for r in rows[1:])
    cells = [f"{fem['mesh_size']:g} / {fem['collar_mesh_size']:g}", f"{int(rows[0]['dofs']):,}",
             f"{r0:.4f} ({100 * (r0 / twin_r0 - 1):+.2f} %)", f"{summary['curve_time_s']:.0f}", str(iterations),
             str(len(summary["remeshes"]))]
    for radius in radii:
        near = min(rows[1:], key=lambda r: abs(float(r["collar_radius_nm"]) - radius))
        if abs(float(near["collar_radius_nm"]) - radius) > 0.5:
            cells.append("–")
            continue
        cells.append(f"{100 * float(near['line_load_rel_diff']):+.2f} % ({float(near['collar_radius_nm']):.2f})")
    return cells


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--at", nargs="+", type=float, default=[15.0, 10.0, 5.0], help="collar radii (nm)")
    args = parser.parse_args(argv)
    head = (["mesh (nm)", "dofs (first mesh)", "unpinched collar radius (nm, vs twin)", "curve (s)", "Newton iterations",
             "remeshes"] + [f"line load vs twin at {r:g} nm" for r in args.at])
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for run in args.runs:
        print("| " + " | ".join(_row(run, args.at)) + " |")


if __name__ == "__main__":
    main()
