"""The stable (buckled) path against the round one of the same mesh, at the same collar radius and at the
same narrowing of the neck (issue #8, item 4).

Reads two ``neck3d`` series CSVs: the stable path's (``follow = "stable"``, or a "both" run's
``series_3d.csv``) and the round path's (``follow = "round"``, or a "both" run's ``series_3d_round.csv``),
and prints three markdown tables:

* at the stable path's collar radii: line load of both paths and their ratio, the rise of the internal
  energy above the unpinched state (``internal_energy_continued_pNnm``: Helfrich plus the C0 edge terms,
  continued across remeshes) and its ratio, and the stable neck's pinch radius, half least width and
  centroid offset;
* at the same ring half least width (the narrowest half-caliper of the collar ring; a round ring's radius)
  and at the same pinch radius (the largest circle about the axis inside the neck, which for a neck that
  moves sideways also counts the shift): each path's collar radius, line load and energy rise there.

Values between states are interpolated linearly in the measure (an interval that spans a saddle exit
spans two branches: read those rows as approximate).

Usage: ``.venv/bin/python benchmarks/paths_by_narrowing.py STABLE.csv ROUND.csv``.
"""
from __future__ import annotations

import argparse
import csv
import math

import numpy as np

ENERGY = "internal_energy_continued_pNnm"
LOAD, RADIUS = "line_load_pN_per_nm", "collar_radius_nm"
MEASURES = (("ring_half_min_width_nm", "ring half least width"), ("pinch_radius_nm", "pinch radius"))
LEVELS = (17.0, 16.0, 15.0, 14.0, 13.0, 12.0, 11.0, 10.0, 9.0, 8.0, 7.0, 6.0, 5.0)   # nm


def read_series(path: str) -> list[dict]:
    with open(path, newline="") as fh:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def at(rows: list[dict], key: str, value: float, along: str) -> float:
    """``key`` interpolated linearly at ``along`` = ``value``; nan outside the rows' range."""
    xs = np.array([r[along] for r in rows])
    ys = np.array([r[key] for r in rows])
    if not xs.min() <= value <= xs.max():
        return math.nan
    order = np.argsort(xs)
    return float(np.interp(value, xs[order], ys[order]))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stable")
    parser.add_argument("round")
    args = parser.parse_args(argv)
    stable, round_ = read_series(args.stable), read_series(args.round)
    e_stable, e_round = stable[0][ENERGY], round_[0][ENERGY]
    print("| collar radius (nm) | line load stable / round (pN/nm) | ratio | energy rise stable / round (pN·nm) "
          "| ratio | pinch (nm) | half least width (nm) | centroid offset (nm) |")
    print("|---|---|---|---|---|---|---|---|")
    for row in stable[1:]:
        radius = row[RADIUS]
        load = at(round_, LOAD, radius, RADIUS)
        rise_round = at(round_, ENERGY, radius, RADIUS) - e_round
        rise = row[ENERGY] - e_stable
        print(f"| {radius:.4f} | {row[LOAD]:.4f} / {load:.4f} | {row[LOAD] / load:.3f} | {rise:.1f} / "
              f"{rise_round:.1f} | {rise / rise_round:.3f} | {row['pinch_radius_nm']:.3f} | "
              f"{row['ring_half_min_width_nm']:.3f} | {row['ring_centre_offset_nm']:.3f} |")
    for measure, label in MEASURES:
        print(f"\nat the same {label} (the round path's is its radius):\n")
        print(f"| {label} (nm) | stable: collar radius, line load, energy rise | round: collar radius, line load, "
              "energy rise | line-load ratio | energy-rise ratio |")
        print("|---|---|---|---|---|")
        for level in LEVELS:
            values = [[at(rows, key, level, measure) for key in (RADIUS, LOAD, ENERGY)] for rows in (stable, round_)]
            if any(math.isnan(v) for side in values for v in side):
                continue
            (rs, ls, es), (rr, lr, er) = values
            es, er = es - e_stable, er - e_round
            print(f"| {level:.1f} | {rs:.3f}, {ls:.4f}, {es:.1f} | {rr:.3f}, {lr:.4f}, {er:.1f} | {ls / lr:.3f} | "
                  f"{es / er:.3f} |")


if __name__ == "__main__":
    main()
