"""The figure of a buckled branch (benchmarks/ale_stall/relax_branch.py's CSV) against the round path.

    .venv/bin/python benchmarks/ale_stall/plot_branch.py CSV PNG [length=40]

Three panels: line load against the collar radius and against the constriction (the reference radius minus
the pinch radius: the neck's least distance from the axis), bending energy against the constriction. The
round path is the axisymmetric twin of the same tube (area fixed; solvers/axisym_neck.py) at each state's
collar radius and at its pinch radius (the CSV's columns), a line; ``length`` (nm) is for the title. The 3D
states are marks: round (unstable past the critical point: open) and buckled (stable:
filled). With the CSV's .rings.npz beside it, a fourth panel: the collar ring of each state (the neck's
cross-section under the collar), round and buckled.
"""
import csv
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import numpy as np
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt


csv_path, png_path = Path(sys.argv[1]), Path(sys.argv[2])
args = dict(a.split("=", 1) for a in sys.argv[3:])
length = float(args.get("length", 40))
with open(csv_path) as fh:
    rows = [{k: (v if k in ("label", "verdict") else float(v)) for k, v in row.items()} for row in csv.DictReader(fh)]
# the round path: the axisymmetric twin at each state's collar radius and at its pinch radius (the CSV's columns)
r0 = rows[0]["constriction_nm"] + rows[0]["pinch_radius_nm"]      # the unpinched radius
order = np.argsort([-r["collar_radius_nm"] for r in rows])
twin_r = np.array([rows[i]["collar_radius_nm"] for i in order])
twin_load = np.array([rows[i]["round_line_load_same_collar"] for i in order])
by_pinch = np.argsort([r["constriction_nm"] for r in rows])
twin_constriction = np.array([rows[i]["constriction_nm"] for i in by_pinch])
twin_pinch_load = np.array([rows[i]["round_line_load_same_pinch"] for i in by_pinch])
twin_bending = np.array([rows[i]["round_bending_same_pinch"] for i in by_pinch])

rings_path = csv_path.with_suffix(".rings.npz")
panels = 4 if rings_path.exists() else 3
fig, axes = plt.subplots(1, panels, figsize=(4.2 * panels, 4.0))
buckled = [r for r in rows if r["label"] != "round"]
round_3d = [r for r in rows if r["label"] == "round"]


def panel(ax, twin_x, twin_y, xkey: str, ykey: str, xlabel: str, ylabel: str):
    """The round path (a line) and the 3D states (marks: open round, filled buckled) of one panel."""
    ax.plot(twin_x, twin_y, "-", color="C0", label="round path (axisymmetric)")
    for group, style in ((round_3d, dict(mfc="none", color="C0", label="3D round (unstable)")),
                         (buckled, dict(color="C3", label="3D buckled (stable)"))):
        if group:
            ax.plot([r[xkey] for r in group], [r[ykey] for r in group], "o", ms=5, **style)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)


most = max(r["constriction_nm"] for r in rows) + 1.0
panel(axes[0], twin_r, twin_load, "collar_radius_nm", "line_load_pN_per_nm", "collar radius (nm)", "line load (pN/nm)")
axes[0].set_xlim(max(min(r["collar_radius_nm"] for r in rows) - 1.0, 0.0), r0 + 0.2)
axes[0].invert_xaxis()
axes[0].legend(fontsize=8)
panel(axes[1], twin_constriction, twin_pinch_load, "constriction_nm", "line_load_pN_per_nm", "constriction R₀ − pinch radius (nm)",
      "line load (pN/nm)")
axes[1].set_xlim(0.0, most)
axes[1].axhline(0.0, color="0.6", lw=0.8)
panel(axes[2], twin_constriction, twin_bending, "constriction_nm", "bending_energy_pNnm", "constriction R₀ − pinch radius (nm)",
      "bending energy (pN·nm)")
axes[2].set_xlim(0.0, most)
if panels == 4:
    rings = np.load(rings_path)
    ax = axes[3]
    for i, row in enumerate(rows):
        ring = rings[f"arr_{i}"]
        closed = np.vstack([ring, ring[:1]])
        color = "C0" if row["label"] == "round" else plt.cm.Reds(0.35 + 0.65 * i / max(len(rows) - 1, 1))
        ax.plot(closed[:, 0], closed[:, 1], "-", color=color, lw=1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("x (nm)")
    ax.set_ylabel("y (nm)")
    ax.set_title("collar ring (blue: round)", fontsize=9)
fig.suptitle(f"Fixed-area tube, L = {length:g} nm (quick mesh): round and buckled paths", fontsize=10)
fig.tight_layout()
fig.savefig(png_path, dpi=130)
print(f"wrote {png_path}")
