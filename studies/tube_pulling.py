"""Driver of the tube-pulling study: a tether pulled from a flat patch (model.md §2, axisym 5 and 3D 1).

``run(cfg, run)`` runs each model of ``cfg.study.models`` into the run
directory; ``plot(run_dir, cfg)`` draws the figures and the summary from the
CSVs it wrote (``constrict plot`` calls it again on a finished run).

Models
------
``axisym``
    :func:`solvers.axisym.trace_force_height` traces the force-height curve
    up to ``loading.height_max`` (height control). Under force control the
    force is raised in ``axisym.points`` equal steps up to
    ``loading.force_max`` with :func:`solvers.axisym.solve_force`, each from
    the previous state; a force with no equilibrium on that branch (above the
    overshoot barrier the tether runs away) stops the trace and fails the
    model, keeping the rows written so far.
``3d``
    :class:`solvers.pulling3d.TubePulling3D` continuation; fields every
    ``output.every`` steps and at the last step, through :mod:`constrict.fields`.

Outputs: ``series_<model>.csv`` (one row per point), ``profile_axisym.csv``
(the last axisym profile), ``profile_3d.csv`` (r, z of every surface point
of the last 3D surface), ``fields/surface.xdmf`` + ``.h5`` (or ``.pvd`` + ``.vtu``),
``figures/*.png`` (and with ``output.movie`` the 3D pictures and movie),
``summary.json``. The plateau is the long-tether force f0 = 2π√(2σκ) and
radius R0 = √(κ/2σ) (Derényi, Jülicher, Prost, PRL 2002; study SI).
"""
from __future__ import annotations

import contextlib
import logging
import math
from pathlib import Path

from constrict.plotting import (plateau_force, plateau_radius, plot_energies, plot_force_height,
                                plot_profiles, read_csv)

logger = logging.getLogger(__name__)

__all__ = ["run", "plot", "movie", "summarize"]


class ModelFailed(RuntimeError):
    """One or more models of the study failed; the message lists them."""


# ---------------------------------------------------------------------------
# axisymmetric model
# ---------------------------------------------------------------------------
def _axisym_row(state) -> dict:
    return {
        "height_nm": float(state.height),
        "force_pN": float(state.force),
        "bending_energy_pNnm": float(state.bending_energy),
        "tension_work_pNnm": float(state.tension_work),
        "energy_pNnm": float(state.energy),
        "tension_pN_per_nm": float(state.tension),
        "area_nm2": float(state.area),
        "outer_radius_nm": float(state.outer_radius),
        "neck_radius_nm": float(state.neck_radius),
    }


def _write_profile(run, state) -> None:
    """The last axisymmetric profile as profile_axisym.csv (arc length s, r, z, ψ, H)."""
    from constrict.rundir import SeriesWriter

    writer = SeriesWriter(run.path / "profile_axisym.csv" if run.is_root else None)
    try:
        for s, r, z, psi, h in zip(state.s, state.r, state.z, state.psi, state.H):
            writer.append({"s_nm": float(s), "r_nm": float(r), "z_nm": float(z),
                           "psi_rad": float(psi), "H_per_nm": float(h)})
    finally:
        writer.close()


@contextlib.contextmanager
def _keep_last_profile(run, states: list):
    """If the block is interrupted (SIGINT/SIGTERM) or fails unexpectedly, write the last converged profile."""
    try:
        yield
    except BaseException as exc:
        if states and not isinstance(exc, ModelFailed):
            _write_profile(run, states[-1])
        raise


def run_axisym(cfg, run) -> None:
    """The axisymmetric shape equations along the loading path of ``cfg.loading``."""
    from solvers import axisym

    m, g, load = cfg.membrane, cfg.geometry, cfg.loading
    setup = axisym.PullingSetup(kappa=m.kappa, sigma=m.sigma, patch_radius=g.patch_radius,
                                hole_radius=g.hole_radius, edge=g.edge, kappa_gauss=m.kappa_gauss,
                                spontaneous_curvature=m.spontaneous_curvature)
    series = run.series("axisym")
    states = []
    if load.control == "height":
        with run.progress(1.0, "axisym") as bar:
            states = axisym.trace_force_height(setup, load.height_max, points=cfg.axisym.points,
                                               tol=cfg.axisym.tol, progress=bar.update_to)
            bar.update_to(1.0)
        for state in states:
            series.append(_axisym_row(state))
    else:
        n = cfg.axisym.points
        state = None
        with run.progress(load.force_max, "axisym (force control)") as bar, _keep_last_profile(run, states):
            for i in range(1, n + 1):
                force = load.force_max * i / n
                try:
                    state = axisym.solve_force(setup, force, guess=state, tol=cfg.axisym.tol)
                except axisym.AxisymSolveError as exc:
                    if states:
                        _write_profile(run, states[-1])
                    raise ModelFailed(f"axisym: no equilibrium at force {force:.4g} pN "
                                      f"(last converged {states[-1].force if states else 0:.4g} pN; above "
                                      f"the overshoot the tether runs away under force control): {exc}") from exc
                states.append(state)
                series.append(_axisym_row(state))
                bar.update_to(force)
    if not states:
        raise ModelFailed("axisym: the trace returned no state")
    last = states[-1]
    _write_profile(run, last)
    run.log.info("axisym: %d points, final height %.4g nm, force %.4g pN, neck radius %.4g nm",
                 len(states), last.height, last.force, last.neck_radius)


# ---------------------------------------------------------------------------
# 3D model
# ---------------------------------------------------------------------------
def run_3d(cfg, run) -> None:
    """The 3D fluid-shell continuation; fields as ``cfg.output`` asks (one series, kept valid per step).

    Fields go through :class:`constrict.fields.SurfaceSeries` (``fields/surface.xdmf``
    or ``.pvd``, time = the load); ``profile_3d.csv`` holds r, z of every node of
    the last converged surface (of the last field step if the run is interrupted:
    the solver then holds a half-iterated state). ``output.movie`` renders the
    series at the end (:mod:`constrict.render`).
    """
    from constrict.fields import SurfaceSeries
    from solvers import pulling3d

    load = cfg.loading
    target = load.height_max if load.control == "height" else load.force_max
    load_column = "load_nm" if load.control == "height" else "load_pN"
    series = run.series("3d")
    solver = pulling3d.TubePulling3D(cfg.membrane, cfg.geometry, cfg.fem, control=load.control)
    fields = run.fields_dir() if cfg.output.fields else None
    reference = solver.reference_surface() if fields is not None else None  # collective
    writer = None
    last_surface = None       # rank 0: the surface of the last field step
    written: set[int] = set()
    step, last_load = 0, 0.0

    def write(step: int, load_value: float) -> None:
        nonlocal writer, last_surface
        surface = solver.surface()   # collective: gathered on rank 0
        if run.is_root:
            if writer is None:
                writer = SurfaceSeries(fields, "surface", cfg.output.format, reference)
            writer.write(load_value, surface)
        last_surface = surface
        written.add(step)

    error = None
    try:
        with run.progress(target, "3d") as bar:
            try:
                for step, rec in enumerate(solver.continuation(load, cfg.fem), start=1):
                    last_load = float(rec["load"])
                    row = {"step": step}
                    for key, value in rec.items():
                        row[load_column if key == "load" else key] = value
                    series.append(row)
                    if run.want_fields(step, last=False):
                        write(step, last_load)
                    bar.update_to(last_load)
                    run.log.debug("3d step %d: load %.6g, force %.6g pN, Newton %s", step, last_load,
                                  float(rec["force_pN"]), rec.get("newton_iterations"))
            except pulling3d.ContinuationError as exc:
                error = exc
        # the solver holds the last converged state (a failed step is restored before the error)
        if step and step not in written and run.want_fields(step, last=True):
            write(step, last_load)
        if step and step not in written:
            last_surface = solver.surface()
    finally:
        if writer is not None:
            writer.close()
        if run.is_root and last_surface is not None:
            _write_3d_profile(run, last_surface)
    if error is not None:
        raise ModelFailed(f"3d: continuation stopped after {step} converged steps at load {last_load:.6g}: "
                          f"{error}") from error
    if step == 0:
        raise ModelFailed("3d: the continuation yielded no converged step")
    run.log.info("3d: %d steps, final load %.4g", step, last_load)
    if cfg.output.movie and fields is not None and run.is_root:
        from constrict.render import render_in_subprocess

        ok, message = render_in_subprocess(run.path)
        if ok:
            run.log.info("3d pictures and movie:\n%s", message)
        else:   # a missing renderer is a warning, not a failed run
            run.log.warning("no 3D pictures: %s", message)


def movie(run_dir: Path, cfg) -> list:
    """3D pictures and the movie of the run's field series (``constrict movie``).

    Raises :class:`constrict.render.RenderUnavailable` when pyvista or an off-screen OpenGL is missing.
    """
    from constrict.render import render_run

    label = "tip height (nm)" if cfg.loading.control == "height" else "axial force (pN)"
    return render_run(run_dir, time_label=label, title=cfg.study.title)


def _write_3d_profile(run, surface) -> None:
    """r = √(x² + y²) and z of every node of ``surface``, for the profile figure."""
    from constrict.rundir import SeriesWriter

    writer = SeriesWriter(run.path / "profile_3d.csv")
    try:
        for x, y, z in surface.points:
            writer.append({"r_nm": math.hypot(x, y), "z_nm": float(z)})
    finally:
        writer.close()


MODEL_RUNNERS = {"axisym": run_axisym, "3d": run_3d}


# ---------------------------------------------------------------------------
# the study
# ---------------------------------------------------------------------------
def run(cfg, run) -> dict:
    """Run every model of ``cfg.study.models``; figures and summary from what was written.

    A failing model does not stop the others; the run fails (``ModelFailed``)
    at the end if any did, after figures and summary are written. An interrupt
    (``RunInterrupted`` from SIGINT/SIGTERM, or ``KeyboardInterrupt``) stops the
    models, then the partial 3D profile, the summary and the figures are still
    written from what is on disk and the interrupt is re-raised.
    """
    from constrict.rundir import pending_interrupt

    m = cfg.membrane
    run.log.info("tube pulling: κ = %g pN·nm, σ = %g pN/nm, patch %g nm, hole %g nm, edge %s; "
                 "f0 = %.4f pN, R0 = %.4g nm", m.kappa, m.sigma, cfg.geometry.patch_radius,
                 cfg.geometry.hole_radius, cfg.geometry.edge, plateau_force(m.kappa, m.sigma),
                 plateau_radius(m.kappa, m.sigma))
    failures = []
    interrupt: BaseException | None = None
    for model in cfg.study.models:
        run.log.info("model %s: start", model)
        try:
            MODEL_RUNNERS[model](cfg, run)
        except Exception as exc:  # noqa: BLE001 - recorded, the other models still run
            run.log.error("model %s failed: %s", model, exc, exc_info=run.log.isEnabledFor(logging.DEBUG))
            failures.append(f"{model}: {exc}" if not str(exc).startswith(f"{model}:") else str(exc))
        except BaseException as exc:  # RunInterrupted, KeyboardInterrupt: stop, write what we have
            run.log.warning("model %s: %s; writing the partial results", model, str(exc) or type(exc).__name__)
            interrupt = exc
        finally:
            series = run.series(model)
            series.close()
        if interrupt is None and pending_interrupt() is not None:  # a library turned it into an error
            from constrict.rundir import RunInterrupted

            interrupt = RunInterrupted(pending_interrupt())
        if interrupt is not None:
            break
    summary = {}
    if run.is_root:   # (on an interrupt run_3d has written profile_3d.csv from its last field step)
        try:
            summary = plot(run.path, cfg, figures=cfg.output.figures)
        except Exception as exc:  # noqa: BLE001 - after an interrupt the CSVs may be partial
            if interrupt is None:
                raise
            run.log.error("figures after the interrupt failed: %s", exc)
    if interrupt is not None:
        raise interrupt
    if failures:
        raise ModelFailed("; ".join(failures))
    return summary


def summarize(run_dir: Path, cfg) -> dict:
    """Final height and force of each model against the plateau force (summary.json content)."""
    m = cfg.membrane
    f0 = plateau_force(m.kappa, m.sigma)
    out = {"plateau_force_pN": f0, "plateau_radius_nm": plateau_radius(m.kappa, m.sigma), "models": {}}
    for model in cfg.study.models:
        path = Path(run_dir) / f"series_{model}.csv"
        if not path.exists():
            continue
        cols = read_csv(path)
        if not cols or not len(cols.get("force_pN", ())):
            continue
        force = cols["force_pN"]
        out["models"][model] = {
            "points": int(len(force)),
            "final_height_nm": float(cols["height_nm"][-1]),
            "final_force_pN": float(force[-1]),
            "max_force_pN": float(force.max()),
            "final_force_over_plateau": float(force[-1] / f0),
            "max_force_over_plateau": float(force.max() / f0),
        }
    return out


def plot(run_dir: Path, cfg, figures: bool = True) -> dict:
    """Figures (figures/*.png) and summary.json of a run, from its CSV files only."""
    import json

    run_dir = Path(run_dir)
    summary = summarize(run_dir, cfg)
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if not figures:
        return summary
    fig_dir = run_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    series = {}
    for model in cfg.study.models:
        path = run_dir / f"series_{model}.csv"
        if path.exists():
            series[model] = read_csv(path)
    m = cfg.membrane
    title = f"{cfg.study.title}\nκ = {m.kappa:g} pN·nm, σ = {m.sigma:g} pN/nm, R_p = {cfg.geometry.patch_radius:g} nm"
    f0 = summary["plateau_force_pN"]
    plot_force_height(series, f0, fig_dir / "force_height.png", title=title)
    plot_energies(series, fig_dir / "energies.png", title=title)
    prof_ax = run_dir / "profile_axisym.csv"
    prof_3d = run_dir / "profile_3d.csv"
    if prof_ax.exists() or prof_3d.exists():
        plot_profiles(read_csv(prof_ax) if prof_ax.exists() else None,
                      read_csv(prof_3d) if prof_3d.exists() else None, fig_dir / "profile.png", title=title)
    return summary
