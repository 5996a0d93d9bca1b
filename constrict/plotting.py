"""Figures drawn from a run's CSV files (never from solver objects), so ``constrict plot`` can redraw them.

Uses ``matplotlib.figure.Figure`` directly (no pyplot, no global backend
state); PNGs are rendered by the Agg canvas.
"""
from __future__ import annotations

import csv
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

__all__ = ["read_csv", "CsvError", "redraw", "plateau_force", "plateau_radius", "plot_force_height", "plot_profiles",
           "plot_energies", "MODEL_STYLE"]

#: line style per model, so every figure draws a model the same way
MODEL_STYLE = {"axisym": dict(color="C0", label="axisymmetric"), "3d": dict(color="C3", label="3D FEM")}


class CsvError(ValueError):
    """A run's CSV that cannot be read as numbers (truncated, non-numeric, a missing column); one line."""


class _Columns(dict):
    """Columns by name; a missing one is a :class:`CsvError` naming the file (not a bare KeyError)."""

    def __init__(self, path: Path, cols: dict):
        super().__init__(cols)
        self.path = path

    def __missing__(self, key):
        raise CsvError(f"{self.path.name}: no column {key!r} (columns: {', '.join(self) or 'none'})")


def read_csv(path: str | Path) -> dict[str, "np.ndarray"]:
    """Columns of a CSV with a header row, as float arrays (empty file → empty arrays).

    Every row must have one value per column, each a number (``""`` and
    ``None`` read as NaN); otherwise :class:`CsvError` says which line.
    """
    import numpy as np

    path = Path(path)
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except UnicodeDecodeError as exc:
        raise CsvError(f"{path.name}: not a text file (invalid UTF-8 at byte {exc.start})") from None
    except csv.Error as exc:
        raise CsvError(f"{path.name}: not a CSV file: {exc}") from None
    if not rows:
        return {}
    header, body = rows[0], rows[1:]
    values = []
    for line, row in enumerate(body, start=2):
        if len(row) != len(header):
            raise CsvError(f"{path.name}: line {line}: {len(row)} values for {len(header)} columns "
                           f"(truncated or damaged file)")
        try:
            values.append([float(v) if v not in ("", "None") else math.nan for v in row])
        except ValueError:
            bad = next(v for v in row if v not in ("", "None") and not _is_number(v))
            raise CsvError(f"{path.name}: line {line}: {bad[:40]!r} is not a number") from None
    table = np.array(values, dtype=float).reshape(len(body), len(header))
    return _Columns(path, {name: table[:, j].copy() for j, name in enumerate(header)})


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def redraw(run_dir: str | Path, draw: Callable[[Path], Any]) -> Any:
    """Call ``draw(stage)`` on a staging view of ``run_dir``, then move what it wrote into ``run_dir``.

    The stage (a hidden folder inside ``run_dir``) links every input of the run
    and holds a copy of ``summary.json``; ``draw`` writes ``figures/*`` and
    ``summary.json`` there. Only when it succeeded are they moved in, each file
    with an atomic rename, so a failing ``draw`` (a broken CSV) or a read-only
    run directory changes nothing. Raises ``OSError`` / ``CsvError`` / what
    ``draw`` raises; the stage is always removed.
    """
    run_dir = Path(run_dir)
    figures = run_dir / "figures"
    if figures.exists() and not figures.is_dir():
        raise CsvError(f"{figures}: exists and is not a directory")
    for target in (run_dir, figures, run_dir / "summary.json"):
        if target.exists() and not os.access(target, os.W_OK):
            raise PermissionError(13, "not writable", str(target))
    stage = Path(tempfile.mkdtemp(prefix=".redraw-", dir=run_dir))  # fails on a read-only run_dir
    try:
        for entry in run_dir.iterdir():
            if entry == stage or entry.name in ("figures",) or entry.name.startswith(".redraw-"):
                continue
            if entry.name == "summary.json":
                shutil.copyfile(entry, stage / entry.name)
            else:
                (stage / entry.name).symlink_to(entry.resolve())
        result = draw(stage)
        new_figures = sorted((stage / "figures").iterdir()) if (stage / "figures").is_dir() else []
        if new_figures:
            figures.mkdir(exist_ok=True)
        for path in new_figures:
            os.replace(path, figures / path.name)
        summary = stage / "summary.json"
        if summary.is_file() and not summary.is_symlink():
            os.replace(summary, run_dir / "summary.json")
        return result
    finally:
        shutil.rmtree(stage, ignore_errors=True)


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
