"""Driver of the neck-constriction study: a collar constricting cap, tube, base or whole tubule (issue #3).

``run(cfg, run)`` traces, for each case of ``cfg.study.cases``, the
constriction curve (collar radius, line load) from the unpinched shape by
pseudo-arclength continuation (:func:`solvers.axisym_neck.trace_constriction`),
passing folds; ``plot(run_dir, cfg)`` draws the figures from the CSVs.

Cases (model.md §2, axisym 1-4; the study's SI "Boundary conditions"):
``cap`` hemisphere, ``tube`` clamped cylinder, ``base`` tube–flat junction,
``tubule_cap``/``tubule_tube``/``tubule_base`` the whole tubule pulled from a
flat patch with the collar at its cap, tube or base.

Outputs per case: ``series_<case>.csv`` (one row per point: radius, load,
stiffness, energies, force, stability under force control),
``profiles/<case>_<point>.csv`` (s, r, z, ψ, H, local tension λ, collar
density) every ``output.profile_every`` points, at the limit points and at the
last point; ``fields/<case>.xdmf`` + ``.h5`` (the revolved surfaces at the same
points, time = constriction in nm; ParaView), or ``.pvd`` + ``.vtu`` (``output.format``);
``summary.json`` (limit points: radius, load, energy; timings); figures.
"""
from __future__ import annotations

import json
import logging
import math
import textwrap
import time
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["run", "plot", "movie", "setup_for", "CASE_LABELS"]

CASE_LABELS = {"cap": "cap", "tube": "tube", "base": "base", "tubule_cap": "tubule: cap",
               "tubule_tube": "tubule: tube", "tubule_base": "tubule: base"}
CASE_COLORS = {"cap": "C0", "tube": "C2", "base": "C3", "tubule_cap": "C0", "tubule_tube": "C2",
               "tubule_base": "C3"}
REVOLVE_SEGMENTS = 48          # azimuthal cells of the revolved surface


class CaseFailed(RuntimeError):
    """One or more cases failed; the message lists them."""


def setup_for(cfg, case: str):
    """The :class:`solvers.axisym_neck.NeckSetup` of one case of the config (no sweep: see ``runs_of``).

    ``collar.measure = "area"`` (not for the cap, whose collar is on the rim): the study's band in the
    area coordinate, its pinch point at the area (from the first edge) of the position height on the
    unpinched shape (:func:`solvers.axisym_neck.area_collar`); R0 of the study's α is the tube
    radius (base, tube) or the flat patch radius (tubule), as in the SI's non-dimensionalisation.
    """
    from solvers.axisym_neck import Collar, NeckSetup, area_collar

    m, g, c = cfg.membrane, cfg.geometry, cfg.collar

    def collar(position, measure="height"):
        return Collar(height=c.height, position=position, measure=measure, edge_width=c.edge_width,
                      direction=c.direction, side=c.side if measure == "area" else "centred")

    end = "area" if g.total_area == "fixed" else "height"
    common = dict(kappa=m.kappa, sigma=m.sigma, radius=g.radius, hole_radius=g.hole_radius,
                  spontaneous_curvature=m.spontaneous_curvature, kappa_gauss=m.kappa_gauss)
    if case == "cap":
        return NeckSetup(case="cap", tension="area", collar=collar(c.cap_position, "arclength"), **common)
    if case == "tube":
        setup = NeckSetup(case="tube", length=g.tube_length, tension=g.tube_tension,
                          collar=collar(c.tube_position), **common)
        position, R0 = c.tube_position, g.radius
    elif case == "base":
        setup = NeckSetup(case="base", length=g.base_height, outer_radius=g.outer_radius, end=end,
                          tube_end=g.base_tube_end,
                          collar=collar(c.base_position), **common)
        position, R0 = c.base_position, g.radius
    else:
        position = getattr(c, f"{case}_position")
        setup = NeckSetup(case="tubule", length=g.tubule_height, outer_radius=g.outer_radius,
                          height=g.tubule_height_mode, end=end, collar=collar(position), **common)
        R0 = g.outer_radius
    if c.measure == "area":
        setup = area_collar(setup, position, fraction=c.area_fraction, area=c.area or None, g=c.sharpness,
                            width=c.sharpness_width or None, R0=R0, side=c.side, tol=cfg.continuation.tol)
    return setup


def runs_of(cfg):
    """[(name, case, config, label)]: one per case and sweep value; name = series file stem.

    Without a sweep the name is the case; with one (``collar.base_position = [6, 8]``) it is
    ``<case>@<key>=<value>``, e.g. ``base@base_position=6``.
    """
    from constrict.config import _toml_value

    sweep = cfg.sweep()
    out = []
    for case in cfg.study.cases:
        for value, sub in cfg.expanded():
            if sweep is None:
                out.append((case, case, sub, CASE_LABELS.get(case, case)))
            else:
                key = sweep[0].split(".")[1]
                text = f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) \
                    else _toml_value(value).strip('"')
                stem = text.replace(".", "p")          # no dot in a file stem (12.5 -> 12p5)
                out.append((f"{case}@{key}={stem}", case, sub, f"{CASE_LABELS.get(case, case)}, {key} = {text}"))
    return out


def _row(i, state, curve, stiffness) -> dict:
    return {
        "point": i,
        "collar_radius_nm": state.collar_radius,
        "neck_radius_nm": state.neck_radius,
        "constriction_nm": curve.reference.collar_radius - state.collar_radius,
        "pressure_pN_per_nm2": state.pressure,
        "radial_force_per_length_pN_per_nm": state.radial_load,
        "line_load_pN_per_nm": state.line_load,
        "stiffness_pN_per_nm2": float(stiffness[i]),
        "bending_energy_pNnm": state.bending_energy,
        "gauss_energy_pNnm": state.gauss_energy,
        "tension_work_pNnm": state.tension_work,
        "axial_work_pNnm": state.axial_work,
        "energy_pNnm": state.energy,
        "axial_force_pN": state.axial_force,
        "height_nm": state.height,
        "edge_tension_pN_per_nm": state.edge_tension,
        "area_nm2": state.area,
        "stable": int(curve.stable[i]),
    }


def _write_profile(path: Path, state) -> None:
    from constrict.rundir import SeriesWriter

    writer = SeriesWriter(path)
    try:
        for row in zip(state.s, state.r, state.z, state.psi, state.H, state.tension, state.collar_density):
            writer.append(dict(zip(("s_nm", "r_nm", "z_nm", "psi_rad", "H_per_nm", "tension_pN_per_nm",
                                    "collar_density"), map(float, row))))
    finally:
        writer.close()


def revolved(state):
    """The profile of ``state`` revolved about the axis (:func:`constrict.fields.revolved_surface`)."""
    from constrict.fields import revolved_surface

    return revolved_surface(state.r, state.z, {"mean_curvature_per_nm": state.H,
                                               "tension_pN_per_nm": state.tension,
                                               "collar_density": state.collar_density},
                            segments=REVOLVE_SEGMENTS)


def _profile_points(curve, every: int) -> list[int]:
    n = len(curve.states)
    chosen = set(range(0, n, every)) if every > 0 else {0}
    chosen |= {lp.index for lp in curve.limits} | {n - 1}
    return sorted(chosen)


def run_case(cfg, run, case: str, name: str | None = None) -> dict:
    """Trace one case (of a config without a sweep); write its series, profiles and surfaces
    (``name``: their file stem, default the case); return its summary."""
    from constrict.fields import SurfaceSeries
    from solvers.axisym_neck import trace_constriction

    name = name or case
    k = cfg.continuation
    setup = setup_for(cfg, case)
    start = time.perf_counter()
    with run.progress(1.0, name) as bar:
        curve = trace_constriction(setup, k.radius_min, points=k.points, tol=k.tol, load_max=k.load_max,
                                   progress=bar.update_to, height_max=k.height_max)
    elapsed = time.perf_counter() - start
    stiffness = curve.stiffness(radial=True)
    series = run.series(name)
    for i, state in enumerate(curve.states):
        series.append(_row(i, state, curve, stiffness))
    series.close()
    if run.is_root:
        prof_dir = run.path / "profiles"
        prof_dir.mkdir(exist_ok=True)
        fields = run.fields_dir() if cfg.output.fields else None
        surfaces = None
        if fields is not None:   # time = constriction (nm); one series per case
            surfaces = SurfaceSeries(fields, name, cfg.output.format, revolved(curve.states[0]))
        try:
            for i in _profile_points(curve, cfg.output.profile_every):
                _write_profile(prof_dir / f"{name}_{i:04d}.csv", curve.states[i])
                if surfaces is not None:
                    surfaces.write(curve.reference.collar_radius - curve.states[i].collar_radius,
                                   revolved(curve.states[i]))
        finally:
            if surfaces is not None:
                surfaces.close()
    limits = [dict(kind=lp.kind, collar_radius_nm=lp.collar_radius, constriction_nm=lp.constriction,
                   line_load_pN_per_nm=lp.line_load, radial_force_per_length_pN_per_nm=lp.radial_load,
                   pressure_pN_per_nm2=lp.pressure, energy_pNnm=lp.energy,
                   near_point=lp.index) for lp in curve.limits]
    for lp in limits:
        run.log.info("%s: %s limit point at collar radius %.4f nm, radial load %.5g pN/nm (nominal %.5g), "
                     "energy %.6g pN·nm", name, lp["kind"], lp["collar_radius_nm"],
                     lp["radial_force_per_length_pN_per_nm"], lp["line_load_pN_per_nm"], lp["energy_pNnm"])
    last = curve.states[-1]
    run.log.info("%s: %d points in %.2f s (%.3f s/point); %d limit points; final radius %.4g nm, load %.4g pN/nm",
                 name, len(curve.states), elapsed, elapsed / len(curve.states), len(limits),
                 last.collar_radius, last.line_load)
    return {"points": len(curve.states), "wall_time_s": elapsed, "time_per_point_s": elapsed / len(curve.states),
            "reference_collar_radius_nm": curve.reference.collar_radius,
            "reference_axial_force_pN": curve.reference.axial_force,
            "final_collar_radius_nm": last.collar_radius, "final_line_load_pN_per_nm": last.line_load,
            "final_height_nm": last.height, "start_stable": bool(curve.stable[0]),
            "max_line_load_pN_per_nm": float(max(s.line_load for s in curve.states)),
            "max_radial_force_per_length_pN_per_nm": float(max(s.radial_load for s in curve.states)),
            "case": case,
            "limit_points": limits, "folds": bool(any(lp["kind"] == "load" for lp in limits))}


def _section_height(cfg, case: str, run_dir: Path, name: str | None = None) -> float | None:
    """z (nm) of the collar centre of ``case``: its position, or (cap: an arc length) read off
    the unpinched profile ``profiles/<case>_0000.csv``."""
    from constrict.plotting import read_csv
    import numpy as np

    if case != "cap":                       # every other case places its collar by a height
        return float(getattr(cfg.collar, f"{case}_position"))
    collar = setup_for(cfg, case).collar
    first = Path(run_dir) / "profiles" / f"{name or case}_0000.csv"
    if not first.exists():
        return None
    profile = read_csv(first)
    return float(np.interp(collar.position, profile["s_nm"], profile["z_nm"]))


def movie(run_dir: Path, cfg, cases=None) -> list[Path]:
    """3D pictures, movie and neck cross-sections of each case's field series (``constrict movie``).

    Raises :class:`constrict.render.RenderUnavailable` when pyvista or an off-screen OpenGL is missing.
    """
    from constrict.render import render_run

    written = []
    for name, case, sub, label in runs_of(cfg):
        if cases and name not in cases and case not in cases:
            continue
        height = _section_height(sub, case, run_dir, name)
        written += render_run(run_dir, time_label="constriction (nm)", names=[name],
                              sections={name: height} if height is not None else None,
                              title=label)
    return written


def run(cfg, run) -> dict:
    """Trace every case; a failing case does not stop the others (the run fails at the end).

    An interrupt (``RunInterrupted`` from SIGINT/SIGTERM, or ``KeyboardInterrupt``)
    stops the cases; the summary and figures of the cases done are still written,
    then it is re-raised.
    """
    from constrict.rundir import RunInterrupted, pending_interrupt

    m = cfg.membrane
    run.log.info("neck constriction: κ = %g pN·nm (standard; the study's %g), σ = %g pN/nm, collar %g nm (%s)",
                 m.kappa, 2 * m.kappa, m.sigma, cfg.collar.height, cfg.collar.direction)
    failures, cases = [], {}
    interrupt: BaseException | None = None
    for name, case, sub, _ in runs_of(cfg):
        try:
            cases[name] = run_case(sub, run, case, name)
        except Exception as exc:  # noqa: BLE001 - recorded, the other cases still run
            run.log.error("case %s failed: %s", name, exc, exc_info=run.log.isEnabledFor(logging.DEBUG))
            failures.append(f"{name}: {exc}")
        except BaseException as exc:  # RunInterrupted, KeyboardInterrupt: stop, write what we have
            run.log.warning("case %s: %s; writing the partial results", name, str(exc) or type(exc).__name__)
            interrupt = exc
        if interrupt is None and pending_interrupt() is not None:  # a library turned it into an error
            interrupt = RunInterrupted(pending_interrupt())
        if interrupt is not None:
            break
    summary = {"cases": cases}
    if run.is_root:
        (run.path / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if cfg.output.figures:
            try:
                plot(run.path, cfg)
            except Exception as exc:  # noqa: BLE001 - after an interrupt the outputs may be partial
                if interrupt is None:
                    raise
                run.log.error("figures after the interrupt failed: %s", exc)
    if interrupt is not None:
        raise interrupt
    if run.is_root and cfg.output.movie and cfg.output.fields and cases:
        from constrict.render import render_in_subprocess

        ok, message = render_in_subprocess(run.path)
        if ok:
            run.log.info("pictures and movies:\n%s", message)
        else:   # a missing renderer is a warning, not a failed run
            run.log.warning("no 3D pictures: %s", message)
    if failures:
        raise CaseFailed("; ".join(failures))
    return summary


# ---------------------------------------------------------------------------
# figures (from the CSVs only)
# ---------------------------------------------------------------------------
def _branches(x, y, stable):
    """Consecutive runs of equal stability, each (x, y, stable), sharing their end points."""
    runs, start = [], 0
    for i in range(1, len(stable) + 1):
        if i == len(stable) or stable[i] != stable[start]:
            end = min(i + 1, len(stable))
            runs.append((x[start:end], y[start:end], bool(stable[start])))
            start = i
    return runs


def _series(run_dir: Path, cfg) -> dict:
    from constrict.plotting import read_csv

    out = {}
    swept = cfg.sweep() is not None
    for index, (name, case, _, label) in enumerate(runs_of(cfg)):
        path = Path(run_dir) / f"series_{name}.csv"
        if path.exists():
            cols = read_csv(path)
            if cols and len(cols.get("point", ())):
                if "radial_force_per_length_pN_per_nm" not in cols:      # a run from before the column
                    cols["radial_force_per_length_pN_per_nm"] = cols["line_load_pN_per_nm"]
                color = f"C{index % 10}" if swept else CASE_COLORS.get(case)
                out[name] = (cols, label, color)
    return out


def plot(run_dir: Path, cfg, figures: bool = True) -> dict:
    """Figures of a run from its CSVs: load, stiffness, energy vs constriction; shapes; profiles."""
    import numpy as np
    from matplotlib.figure import Figure

    run_dir = Path(run_dir)
    summary_path = run_dir / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    if not figures:
        return summary
    fig_dir = run_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    series = _series(run_dir, cfg)
    title = (textwrap.fill(cfg.study.title, 70)
             + f"\nκ = {cfg.membrane.kappa:g} pN·nm, σ = {cfg.membrane.sigma:g} pN/nm")

    def new(ylabel, name, column, scale=1.0, robust=False):
        fig = Figure(figsize=(6.0, 4.2), layout="constrained")
        ax = fig.add_subplot()
        note = "dashed: unstable under force control"
        if robust:          # stiffness is ±∞ at radius turning points: limit the axis to the bulk
            values = [v for cols, _, _ in series.values() for v in cols[column] * scale if math.isfinite(v)]
            if values:
                lo, hi = np.percentile(values, [2.0, 98.0])
                pad = 0.15 * (hi - lo) if hi > lo else 1.0
                if min(values) < lo - pad or max(values) > hi + pad:
                    ax.set_ylim(lo - pad, hi + pad)
                    note += "\naxis clipped: ±∞ at radius turning points"
        for key, (cols, label, color) in series.items():
            for x, y, st in _branches(cols["constriction_nm"], cols[column] * scale, cols["stable"] > 0.5):
                ax.plot(x, y, color=color, ls="-" if st else "--")
            ax.plot([], [], color=color, ls="-", label=label)   # legend: solid swatch
            for lp in summary.get("cases", {}).get(key, {}).get("limit_points", []):
                if column in lp and lp["kind"] == "load":
                    ax.plot(lp["constriction_nm"], lp[column], "o", color=color, mfc="none")
        ax.set_xlabel("constriction (nm)")
        ax.set_ylabel(ylabel)
        ax.legend(loc="best", fontsize="small", title=note, title_fontsize="x-small")
        ax.set_title(title, fontsize="medium")
        fig.savefig(fig_dir / name, dpi=150)

    if series:
        new("collar load: radial force / neck circumference (pN/nm)", "load_constriction.png",
            "radial_force_per_length_pN_per_nm")
        new("stiffness d(load)/d(constriction) (pN/nm²)", "stiffness.png", "stiffness_pN_per_nm2", robust=True)
        new("bending energy (pN·nm)", "bending_energy.png", "bending_energy_pNnm")
        new("energy: bending + tension work + axial work (pN·nm)", "energy.png", "energy_pNnm")
        new("tension work σΔA (pN·nm)", "tension_work.png", "tension_work_pNnm")
    _plot_shapes(run_dir, cfg, fig_dir, title)
    return summary


def _plot_shapes(run_dir: Path, cfg, fig_dir: Path, title: str) -> None:
    """Meridian shapes (r, z) at the saved points; H and λ along the profile (study Fig. S4)."""
    from matplotlib.figure import Figure

    from constrict.plotting import read_csv

    for name, case, _, label in runs_of(cfg):
        files = sorted(p for p in (run_dir / "profiles").glob(f"{name}_*.csv")
                       if p.stem[len(name) + 1:].isdigit())
        if not files:
            continue
        fig = Figure(figsize=(11.0, 4.0), layout="constrained")
        ax_shape, ax_h, ax_l = fig.subplots(1, 3)
        import matplotlib
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        cmap = matplotlib.colormaps["viridis"]
        index = [int(path.stem.rsplit("_", 1)[1]) for path in files]
        norm = Normalize(0, max(1, max(index)))
        for point, path in zip(index, files):
            p = read_csv(path)
            color = cmap(norm(point))
            ax_shape.plot(p["r_nm"], p["z_nm"], color=color, lw=1)
            ax_shape.plot(-p["r_nm"], p["z_nm"], color=color, lw=1)
            ax_h.plot(p["s_nm"], p["H_per_nm"], color=color, lw=1)
            ax_l.plot(p["s_nm"], p["tension_pN_per_nm"], color=color, lw=1)
        ax_shape.set_aspect("equal", adjustable="datalim")
        ax_shape.set_xlabel("r (nm)")
        ax_shape.set_ylabel("z (nm)")
        ax_h.set_xlabel("arc length s from the first edge (nm)")
        ax_h.set_ylabel("mean curvature H (1/nm)")
        ax_h.axhline(0.0, color="k", lw=0.5)
        ax_l.set_xlabel("arc length s from the first edge (nm)")
        ax_l.set_ylabel("local tension λ (pN/nm)")
        fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax_l, label="curve point (0 = unpinched)")
        fig.suptitle(f"{label} — {title}", fontsize="medium")
        fig.savefig(fig_dir / f"shapes_{name}.png", dpi=130, format="png")
