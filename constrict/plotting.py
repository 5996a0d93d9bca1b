"""Figures drawn from a run's CSV files (never from solver objects), so ``constrict plot`` can redraw them.

Uses ``matplotlib.figure.Figure`` directly (no pyplot, no global backend
state); PNGs are rendered by the Agg canvas.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Mapping, Sequence

__all__ = ["read_csv", "plateau_force", "plateau_radius", "plot_force_height", "plot_profiles",
           "plot_energies", "MODEL_STYLE"]

#: line style per model, so every figure draws a model the same way
MODEL_STYLE = {"axisym": dict(color="C0", label="axisymmetric"), "3d": dict(color="C3", label="3D FEM")}


def read_csv(path: str | Path) -> dict[str, "np.ndarray"]:
    """Columns of a CSV with a header row, as float arrays (empty file → empty arrays)."""
    import numpy as np

    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    cols = {}
    for j, name in enumerate(header):
        cols[name] = np.array([float(r[j]) if r[j] not in ("", "None") else math.nan for r in body])
    return cols


def plateau_force(kappa: float, sigma: float) -> float:
    """Long-tether force f0 = 2π√(2σκ) (pN), standard convention (Derényi et al., PRL 2002)."""
    return 2.0 * math.pi * math.sqrt(2.0 * sigma * kappa)


def plateau_radius(kappa: float, sigma: float) -> float:
    """Long-tether radius R0 = √(κ/2σ) (nm)."""
    return math.sqrt(kappa / (2.0 * sigma))


def _new_figure(width: float = 5.5, height: float = 4.0):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    return fig, fig.add_subplot()


def _style(model: str) -> dict:
    return dict(MODEL_STYLE.get(model, dict(label=model)))


def plot_force_height(series: Mapping[str, Mapping], f0: float, path: Path, title: str = "") -> Path:
    """Axial force vs tip height, one line per model, the plateau f0 dashed."""
    fig, ax = _new_figure()
    for model, cols in series.items():
        if len(cols.get("height_nm", ())):
            ax.plot(cols["height_nm"], cols["force_pN"], marker="." if len(cols["height_nm"]) < 40 else None,
                    **_style(model))
    ax.axhline(f0, color="k", ls="--", lw=1, label=f"$f_0 = 2\\pi\\sqrt{{2\\sigma\\kappa}}$ = {f0:.3f} pN")
    ax.set_xlabel("tip height (nm)")
    ax.set_ylabel("axial force (pN)")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.legend(loc="lower right")
    if title:
        ax.set_title(title, fontsize="medium")
    fig.savefig(path, dpi=150)
    return path


def plot_profiles(axisym: Mapping | None, points_3d: Mapping | None, path: Path, title: str = "") -> Path:
    """The last axisymmetric profile (r, z) and the 3D surface points projected on (r, z)."""
    fig, ax = _new_figure()
    if points_3d is not None and len(points_3d.get("r_nm", ())):
        style = _style("3d")
        ax.plot(points_3d["r_nm"], points_3d["z_nm"], ls="none", marker=".", ms=1.5, alpha=0.5,
                color=style["color"], label=style["label"] + " (all surface points)")
    if axisym is not None and len(axisym.get("r_nm", ())):
        ax.plot(axisym["r_nm"], axisym["z_nm"], lw=1.5, **_style("axisym"))
    ax.set_xlabel("r (nm)")
    ax.set_ylabel("z (nm)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper right")
    if title:
        ax.set_title(title, fontsize="medium")
    fig.savefig(path, dpi=150)
    return path


def plot_energies(series: Mapping[str, Mapping], path: Path, title: str = "") -> Path:
    """Bending energy (solid) and tension work (dashed) vs tip height for each model."""
    fig, ax = _new_figure()
    for model, cols in series.items():
        if not len(cols.get("height_nm", ())):
            continue
        style = _style(model)
        label = style.pop("label")
        ax.plot(cols["height_nm"], cols["bending_energy_pNnm"], label=f"{label}: bending", **style)
        if "tension_work_pNnm" in cols:
            ax.plot(cols["height_nm"], cols["tension_work_pNnm"], ls="--", label=f"{label}: tension work", **style)
    ax.set_xlabel("tip height (nm)")
    ax.set_ylabel("energy (pN·nm)")
    ax.set_xlim(left=0)
    ax.legend(loc="upper left")
    if title:
        ax.set_title(title, fontsize="medium")
    fig.savefig(path, dpi=150)
    return path


def existing(paths: Sequence[Path]) -> list[Path]:
    return [p for p in paths if Path(p).exists()]
