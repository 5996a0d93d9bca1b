"""Driver of the 3D neck-constriction study (issue #7): a collar squeezes a tube in 3D.

``run(cfg, run)`` builds the case on the generic shell model
(:class:`solvers.shell3d.ShellModel`), solves the unpinched state at zero
load (with its shear relaxation: the start is the discrete equilibrium),
then follows the collar radius down to ``control.radius_min`` (radius
control, bordered Newton; or the pressure up to ``control.pressure_max``),
and, unless ``study.compare_axisym = false``, traces the axisymmetric curve of
the *same* problem (:func:`solvers.axisym_neck.trace_constriction`). With
``control.stability`` every step is checked (issue #8): the first unstable
state after a stable one gives a critical point (:mod:`solvers.critical`,
``control.critical_halvings``), and with ``control.follow = "stable"`` an
unstable state is left along its most negative mode by viscous relaxation
(:func:`solvers.relaxation.leave_saddle`): the path goes on along the
stable (buckled) branch.

The tube (model.md §2, case 2; the study's Fig. S4 geometry): cylinder R, L,
both ends clamped (u = 0: fixed height and radius, normal held radial), area
incompressible (λ free, starting at σ; ALE: the total area fixed and the
uniform tension unknown, or with ``geometry.tension = "reservoir"`` λ = σ). The axisymmetric twin is the tube
with ``tension = "area"`` and the collar as a band in the area coordinate
(2πR × the 3D band in reference arc length: the same material band).

The base (``study.case = "base"``, ALE only; benchmarks/neck3d_base.md): the axisymmetric model's unpinched
base revolved (:func:`reference_profile`), both edges clamped (the tube end's radius held, as the study's 3D
base; the twin's ``tube_end = "fixed"``), tension reservoir, the collar band in the current height (the
twin's ``measure = "spatial"``); the pinch radius on the chart's parallels
(:meth:`solvers.shell3d.ShellModel.neck_radius`), since the tube above the collar is narrower than the
unpinched neck. Its first solve backtracks when full Newton steps from the revolved profile fail.

The cap (``study.case = "cap"``, ALE only; benchmarks/neck3d_cap.md): the hemisphere R on a clamped rim
(z = 0), its pole a small hole (``geometry.hole_radius``, the study's 3D cap: 1 nm) held on the axis with its
normal held, but free to rise; area fixed (a sphere at zero pressure needs Λ = 0); the collar band in the
current height above the rim; the twin is the axisymmetric cap with ``rim = "clamped"``.

The whole tubule (``study.case = "tubule"``, ALE only; benchmarks/neck3d_tubule.md): the axisymmetric model's
unpinched tubule revolved (flat edge r = ``outer_radius`` at z = 0, a tip hole of ``hole_radius`` at z =
``tubule_height``), both edges clamped: the tip at a fixed height (the twin's ``height = "fixed"``), the tension
reservoir, the collar band in the current height; the pinch radius on the chart's parallels, as the base's.

Outputs: ``series_3d.csv`` (one row per converged step: line load, collar and
pinch radius, constriction, ovality, energies, axial force, area error,
element quality, Newton iterations, step size, the axisymmetric line load
at the same collar radius with the relative difference, and with
``control.stability`` the inertia verdict and the softest mode of the state:
:func:`stability_columns`), ``series_axisym.csv``,
``fields/neck3d.xdmf`` + ``.h5`` (time = constriction, nm), ``summary.json``,
figures; with ``control.follow = "both"`` also the round path's ``series_3d_round.csv`` and
``fields/neck3d_round.xdmf``, and ``summary.json`` ``round_path`` and ``stable_vs_round``.
"""
from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

logger = logging.getLogger(__name__)

__all__ = ["run", "plot", "movie", "build_model", "axisym_setup", "reference_profile",
           "unpinched_collar_radius"]

SERIES_NAME = "neck3d"
NECK_WINDOW = 10.0     # nm of reference arc length around the collar where the pinch radius is sought


class StudyFailed(RuntimeError):
    """The 3D continuation ended before its target; the message says where and why."""


def _size_of_distance(cfg):
    """3D element size h(d) (nm) at arc length d from the collar: collar_mesh_size within
    collar_refine_width, growing by size_growth per nm beyond, up to mesh_size."""
    import numpy as np

    f = cfg.fem

    def size(d):
        beyond = np.maximum(np.abs(np.asarray(d, float)) - f.collar_refine_width, 0.0)
        return np.minimum(f.mesh_size, f.collar_mesh_size + f.size_growth * beyond)
    return size


def _size_function(cfg, collar_arclength: float):
    """3D element size h(s) (nm) at reference arc length s (:func:`_size_of_distance` from the collar at
    ``collar_arclength``)."""
    import numpy as np

    size = _size_of_distance(cfg)
    return lambda s: size(np.asarray(s, float) - collar_arclength)


def reference_profile(cfg):
    """The unpinched reference meridian (:class:`geometry.surfaces.RevolvedProfile`, s = 0 at the first,
    bottom edge). Tube: the cylinder. Base, cap and tubule: the axisymmetric model's unpinched shape
    (:func:`solvers.axisym_neck.unpinched` of :func:`axisym_setup`: the base, the hemisphere from its rim to
    the pole hole, the tubule from its flat edge to its tip hole), so the 3D run starts at the discrete image
    of an exact equilibrium."""
    from geometry import surfaces

    g = cfg.geometry
    if cfg.study.case == "tube":
        return surfaces.RevolvedProfile.cylinder(g.radius, g.tube_length)
    from solvers.axisym_neck import unpinched

    state = unpinched(axisym_setup(cfg))
    return surfaces.RevolvedProfile(state.s, state.r, state.z)


def collar_arclength(cfg, profile) -> float:
    """The collar centre's reference arc length s (nm) on ``profile``: ``collar.position`` itself on the tube
    (s = z) and in the Lagrangian model (a material band), the arc length at the height ``collar.position``
    on the ALE base."""
    if cfg.fem.formulation == "ale" and cfg.study.case != "tube":
        return float(profile.arclength_at_height(cfg.collar.position))
    return float(cfg.collar.position)


def unpinched_collar_radius(cfg) -> float:
    """The reference surface's radius (nm) at the collar (:func:`collar_arclength`)."""
    profile = reference_profile(cfg)
    return float(profile.radius(collar_arclength(cfg, profile)))


def build_model(cfg, comm=None):
    """The 3D shell of the config's case (:func:`reference_profile`), at its unpinched reference (not yet
    solved). Both edges clamped (u = 0, the normal held: the tubule's tip hole too), except the cap's pole
    hole (x = y = 0 and the normal held, free to rise); the collar ring at the collar's reference arc length
    ("lagrangian") or height ("ale")."""
    from geometry import charts
    from solvers import shell3d

    g, c = cfg.geometry, cfg.collar
    ale = cfg.fem.formulation == "ale"
    profile = reference_profile(cfg)
    s_collar = collar_arclength(cfg, profile)
    kwargs = {} if comm is None else {"comm": comm}
    size = _size_function(cfg, s_collar)
    if cfg.study.case in ("cap", "tubule"):
        # the pole (the tubule's tip): r falls to the hole's 1 nm, so the size is capped by the neck's rule
        # h ≤ 2πr/n, as every remesh has it; without it the quick mesh's 4 nm elements covered the hole's
        # region whole. The tube and the base keep their documented meshes (the cap would change the coarse
        # ones, whose 8 nm exceed 2πR/24)
        from solvers.remesh import around_capped_size

        size = around_capped_size(profile, size, cfg.fem.neck_elements_around)
    chart = charts.ring_annulus_chart(1.0, profile.outer_chart_radius, profile.chart_size(size),
                                      rings=[float(profile.chart_radius(s_collar))],
                                      rotation=math.radians(cfg.fem.mesh_rotation),
                                      symmetry=cfg.fem.mesh_symmetry, mirror=cfg.fem.mesh_mirror, **kwargs)
    edges = {charts.INNER: shell3d.EdgeCondition(), charts.OUTER: shell3d.EdgeCondition()}
    if cfg.study.case == "cap":     # the pole hole (the chart's inner edge) on the axis, free to rise
        edges[charts.INNER] = shell3d.EdgeCondition(components=(0, 1))
    collar = dict(position=c.position, width=c.height, edge_width=c.edge_width, direction=c.direction,
                  nominal_height=c.height)
    if ale:
        from solvers import ale3d

        def height(x):      # the ALE collar's coordinate: the reference height (solvers/remesh.py likewise)
            import numpy as np

            return profile.height(profile.arclength(np.hypot(x[0], x[1])))

        model = ale3d.AleShellModel(chart, profile.embedding(), height, cfg.membrane, cfg.fem, edges,
                                    collar, comm=comm, mesh_stiffness=cfg.fem.mesh_stiffness,
                                    tangential_stiffness=cfg.fem.tangential_stiffness,
                                    midedge_stiffness=cfg.fem.midedge_stiffness,
                                    ring_stiffness=cfg.fem.ring_stiffness,
                                    stability_tangent=cfg.fem.ale_stability,
                                    stability_basis=cfg.fem.ale_stability_basis,
                                    slaved_midedges=cfg.fem.slaved_midedges, mesh_equation=cfg.fem.mesh_equation,
                                    mesh_length=g.radius, tension=g.tension, pole_blend=cfg.fem.pole_blend,
                                    ring_blend=cfg.fem.ring_blend)
        if cfg.study.case != "tube":        # a flaring surface: the neck as the axisymmetric model finds it
            model.pinch_measure = "parallels"
        return model
    return shell3d.ShellModel(chart, profile.embedding(), profile.coordinate(), cfg.membrane, cfg.fem,
                              edges, collar, comm=comm)


def axisym_setup(cfg):
    """The axisymmetric problem identical to the 3D one. Lagrangian: area fixed, the collar band in the
    area coordinate (2πR × the 3D band in reference arc length). ALE: the normal band in the height z, and
    the tension of ``geometry.tension`` (area fixed, or the reservoir λ = σ); the base with its tube end's
    radius held (``tube_end = "fixed"``), as the 3D base's clamped edge holds it; the cap on its clamped rim
    (``rim = "clamped"``), area fixed, with the pole hole of the 3D chart and its held normal (``pole =
    "held"``: +0.34 % of line load after 0.125 nm of constriction against the smooth pole, for a 1 nm hole); the
    tubule with its tip hole at the fixed height (``height = "fixed"``: the tip's r, ψ = π and z held, as the
    clamped 3D hole holds them) and the reservoir."""
    from solvers.axisym_neck import Collar, NeckSetup

    g, c, m = cfg.geometry, cfg.collar, cfg.membrane
    common = dict(kappa=m.kappa, sigma=m.sigma, radius=g.radius, spontaneous_curvature=m.spontaneous_curvature,
                  kappa_gauss=m.kappa_gauss)
    if cfg.fem.formulation == "ale":
        collar = Collar(height=c.height, position=c.position, measure="spatial", edge_width=c.edge_width,
                        direction="normal", side="centred")
        if cfg.study.case == "base":
            return NeckSetup(case="base", length=g.base_height, outer_radius=g.outer_radius, tension="reservoir",
                             tube_end="fixed", collar=collar, **common)
        if cfg.study.case == "cap":
            return NeckSetup(case="cap", hole_radius=g.hole_radius, tension="area", rim="clamped", pole="held",
                             collar=collar, **common)
        if cfg.study.case == "tubule":
            return NeckSetup(case="tubule", length=g.tubule_height, outer_radius=g.outer_radius,
                             hole_radius=g.hole_radius, tension="reservoir", height="fixed", collar=collar, **common)
        return NeckSetup(case="tube", length=g.tube_length, tension=g.tension, collar=collar, **common)
    circumference = 2.0 * math.pi * g.radius
    collar = Collar(height=circumference * c.height, position=circumference * c.position, measure="area",
                    edge_width=circumference * c.edge_width, direction=c.direction, side="centred")
    return NeckSetup(case="tube", length=g.tube_length, tension="area", collar=collar, **common)


def _trace_axisym(cfg, run) -> tuple[list, str, list]:
    """(rows, stop reason, states) of the axisymmetric curve; a curve that stops early keeps its points."""
    from solvers.axisym_neck import NeckSolveError, trace_constriction

    k = cfg.control
    radius_min = k.radius_min if k.mode == "radius" else 0.1 * cfg.geometry.radius
    start = time.perf_counter()
    try:
        curve = trace_constriction(axisym_setup(cfg), radius_min, points=60, tol=k.axisym_tol)
    except NeckSolveError as exc:
        run.log.warning("axisymmetric curve: %s", exc)
        return [], str(exc), []
    r0 = curve.reference.collar_radius
    rows = [{"point": i, "collar_radius_nm": s.collar_radius, "constriction_nm": r0 - s.neck_radius,
             "pinch_radius_nm": s.neck_radius, "line_load_pN_per_nm": s.line_load,
             "pressure_pN_per_nm2": s.pressure, "bending_energy_pNnm": s.bending_energy,
             "axial_force_pN": s.axial_force, "edge_tension_pN_per_nm": s.edge_tension}
            for i, s in enumerate(curve.states)]
    run.log.info("axisymmetric curve: %d points in %.1f s, to collar radius %.3f nm", len(rows),
                 time.perf_counter() - start, rows[-1]["collar_radius_nm"])
    return rows, curve.stop, list(curve.states)


def stability_columns(model, known=None) -> dict:
    """The stability of the model's current state under its control (series columns).

    ``negative_excess``: negative pivots of the tangent beyond its constraint rows (0: stable);
    ``stable`` 1/0; the constrained eigenvalue nearest zero (pN/nm³, M the normal mass of
    :meth:`solvers.shell3d.ShellModel.lowest_mode`), its mode's dominant azimuthal number at the
    collar ring and its fraction of normal motion, and the inverse iteration's relative residual.
    ``known``: (inertia, mode, shape) of the current state, if the caller has them (else computed).
    """
    inertia, mode, shape = known if known is not None else (model.stability(), *model.lowest_mode(max_it=40))
    return {"negative_excess": inertia.excess, "zero_pivots": inertia.zero, "stable": int(inertia.stable),
            "lowest_eigenvalue_pN_per_nm3": mode.value, "lowest_mode_n": shape["mode_number"],
            "lowest_mode_normal_fraction": shape["normal_fraction"], "lowest_mode_residual": mode.residual}


#: the record's quantities interpolated to a critical point (solvers/critical.py)
CRITICAL_KEYS = ("collar_radius_nm", "pinch_radius_nm", "constriction_nm", "line_load_pN_per_nm", "pressure_pN_per_nm2",
                 "tension_pN_per_nm", "bending_energy_pNnm", "internal_energy_pNnm", "internal_energy_continued_pNnm",
                 "axial_force_pN", "ring_half_min_width_nm", "mode2_amplitude")


#: the series column of the energy to compare between paths, where the model records it (ALE: Helfrich plus
#: the C0 edge terms, whose rise at fixed area is the collar's work; AleShellModel.record)
INTERNAL_ENERGY = "internal_energy_pNnm"
#: the internal energy continued across remeshes: minus the sum of its jumps at the path's remeshes so far
#: (a fresh mesh's discrete energy of the same state differs: measured +23 to +29 pN·nm per remesh, 1.5–2 %,
#: on the buckled path of neck3d_buckling_quick, before a remesh carried the area change instead of the area
#: number; the CI tube's jump fell from +20.8 to −3.9 pN·nm with it), so that its rise is the sum of rises
#: each on one mesh
CONTINUED_ENERGY = "internal_energy_continued_pNnm"


def energy_key(columns) -> str:
    """The energy column to compare in a series with ``columns``: ``internal_energy_continued_pNnm`` where
    there is one, else ``internal_energy_pNnm`` (its rise is wrong by the remesh jumps), else the Helfrich
    part alone, ``bending_energy_pNnm`` (which misses the collar's work by the edge terms' share: 4–6 % on
    the quick mesh, benchmarks/ale3d.md)."""
    for key in (CONTINUED_ENERGY, INTERNAL_ENERGY):
        if key in columns:
            return key
    return "bending_energy_pNnm"


class AxisymTwin:
    """The axisymmetric line load at any collar radius: :func:`solvers.axisym_neck.solve_radius` there, from
    the nearest state of a traced curve (``states``). Not an interpolation of the curve: its points are
    spaced by arc length of the (radius, load) curve, 3.6 nm apart in radius near the unpinched state, where
    a linear interpolation missed the line load by +19 % (at 19.5 nm, the ALE twin traced to 2 nm). On a
    curve that turns in radius (a fold) the nearest state chooses the branch the solve lands on."""

    def __init__(self, setup, states, tol: float = 1e-8):
        import numpy as np

        self.setup, self.states, self.tol = setup, list(states), tol
        self.radii = np.array([s.collar_radius for s in self.states])

    @classmethod
    def traced(cls, cfg, radius_min: float, points: int = 80, tol: float = 1e-8) -> "AxisymTwin":
        """The twin of ``cfg``'s 3D problem (:func:`axisym_setup`), its curve traced to ``radius_min`` (nm)."""
        from solvers.axisym_neck import trace_constriction

        setup = axisym_setup(cfg)
        return cls(setup, trace_constriction(setup, radius_min, points=points, tol=tol).states, tol)

    def state(self, radius: float):
        """The axisymmetric state (:class:`solvers.axisym_neck.NeckState`) at collar radius ``radius`` (nm);
        None outside the traced radii or where the solve fails."""
        import numpy as np

        from solvers.axisym_neck import NeckSolveError, solve_radius

        if not len(self.states) or not (self.radii.min() <= radius <= self.radii.max()):
            return None
        guess = self.states[int(np.argmin(np.abs(self.radii - radius)))]
        try:
            return solve_radius(self.setup, radius, guess=guess, tol=self.tol)
        except NeckSolveError:
            return None

    def line_load(self, radius: float) -> float:
        """The line load (pN/nm) at collar radius ``radius`` (nm); nan outside the traced radii or where the
        solve fails."""
        state = self.state(radius)
        return math.nan if state is None else state.line_load


def run(cfg, run) -> dict:
    """The 3D curve (and its axisymmetric twin); summary and figures from what was written. With
    ``control.follow = "both"`` the round path (``series_3d_round.csv``, fields ``neck3d_round``) is traced
    first, then the stable one (``series_3d.csv``) from the round path's last stable state before its first
    unstable one (:class:`Branch`: up to there the two are one continuation, whose rows, remeshes and critical
    point the stable path takes over), and the summary compares them at their common collar radii
    (:func:`compare_paths`)."""
    m, k = cfg.membrane, cfg.control
    run.log.info("3D neck (%s): κ = %g pN·nm, σ = %g pN/nm, collar %g nm %s, %s control",
                 cfg.study.case, m.kappa, m.sigma, cfg.collar.height, cfg.collar.direction, k.mode)
    if cfg.study.case == "cap":
        run.log.warning("the 3D cap is checked against its twin on the quick mesh only (its critical point on "
                        "two meshes), to a collar radius of 12.5 nm (benchmarks/neck3d_cap.md)")
    axisym_rows, axisym_stop, axisym_states = (_trace_axisym(cfg, run) if cfg.study.compare_axisym
                                               else ([], "not run", []))
    twin = AxisymTwin(axisym_setup(cfg), axisym_states, k.axisym_tol)
    if run.is_root and axisym_rows:
        series = run.series("axisym")
        for row in axisym_rows:
            series.append(row)
        series.close()

    start = time.perf_counter()
    model = build_model(cfg)
    built = time.perf_counter() - start
    run.log.info("3D shell: %d dofs, built in %.1f s (JIT included)", model.num_dofs, built)
    reference = model.save()
    first = model.solve_at(0.0)
    if not first.converged:
        # the reference is the exact (tube) or axisymmetric (base) equilibrium, not the discrete one: on the
        # quick base mesh full Newton steps from it diverge (the first moves the neck sideways by 3 nm)
        run.log.info("unpinched state: full Newton steps did not converge (%s); again with a backtracking "
                     "line search", first.reason_name)
        model.restore(reference)
        first = model.solve_at(0.0, line_search="bt")
    if not first.converged:
        raise StudyFailed(f"the unpinched {cfg.study.case} did not converge: {first.reason_name}")
    r0 = model.ring_radius()
    run.log.info("unpinched state: collar radius %.6f nm (reference %.6f nm), |F| = %.2e pN",
                 r0, model.reference_ring_radius, model.residual_norm())
    model.reference_ring_radius = r0
    unpinched = model.save()
    follows = ("round", "stable") if k.follow == "both" else (k.follow,)
    paths, branch = {}, None
    for follow in follows:
        both = len(follows) > 1
        if branch is None:
            model.restore(unpinched)
        if both:
            run.log.info("the %s path%s", follow, "" if branch is None else
                         f", from the round path's last stable state before its critical point (collar radius "
                         f"{branch.load:.4f} nm, step {branch.index})")
        paths[follow] = _trace_path(cfg, run, model, first.iterations, r0, follow, twin,
                                    key="3d_round" if both and follow == "round" else "3d",
                                    name=f"{SERIES_NAME}_round" if both and follow == "round" else SERIES_NAME,
                                    branch=branch)
        branch = paths[follow]["branch"]
    main = paths[follows[-1]]
    rows, last = main["rows"], main["rows"][-1]
    summary = {"case": cfg.study.case, "dofs": main["dofs"], "build_time_s": built,
               "curve_time_s": main["elapsed"], "steps": len(rows) - 1,
               "final_collar_radius_nm": last["collar_radius_nm"],
               "final_line_load_pN_per_nm": last["line_load_pN_per_nm"],
               "final_pinch_radius_nm": last["pinch_radius_nm"],
               "max_mode_amplitude": max(max(r[f"mode{n}_amplitude"] for n in range(1, 7)) for r in rows),
               "axisym_points": len(axisym_rows), "axisym_stop": axisym_stop,
               "stability_checked": bool(k.stability),
               "stability_test": model.stability_test if k.stability else None,
               "first_unstable_collar_radius_nm": next((r["collar_radius_nm"] for r in rows if not r.get("stable", 1)),
                                                       None),
               "remeshes": main["remeshes"], "failed_remeshes": main["failed_remeshes"], "follow": k.follow,
               "critical_points": main["criticals"],
               "saddle_exits": main["exits"], "stopped": main["stopped"]}
    if len(follows) > 1:
        rnd = paths["round"]
        summary["round_path"] = {"steps": len(rnd["rows"]) - 1, "curve_time_s": rnd["elapsed"],
                                 "final_collar_radius_nm": rnd["rows"][-1]["collar_radius_nm"],
                                 "critical_points": rnd["criticals"], "remeshes": rnd["remeshes"],
                                 "failed_remeshes": rnd["failed_remeshes"], "stopped": rnd["stopped"]}
        summary["stable_path_branched_at_collar_radius_nm"] = (rnd["branch"].load if rnd["branch"] is not None
                                                               else None)
        summary["stable_vs_round"] = compare_paths(rnd["rows"], rows)
    if run.is_root:
        (run.path / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        if cfg.output.figures:
            plot(run.path, cfg)
    for follow in follows:
        path = paths[follow]
        if path["error"] is not None:
            where = f"the {follow} path" if len(follows) > 1 else "3d"
            raise StudyFailed(f"{where}: continuation stopped after {len(path['rows']) - 1} converged steps at collar "
                              f"radius {path['rows'][-1]['collar_radius_nm']:.4g} nm: {path['error']}") from path["error"]
    run.log.info("3d: %d steps in %.1f s, final collar radius %.4g nm, line load %.4g pN/nm", len(rows) - 1,
                 main["elapsed"], last["collar_radius_nm"], last["line_load_pN_per_nm"])
    if cfg.output.movie and cfg.output.fields and run.is_root:
        from constrict.render import render_in_subprocess

        ok, message = render_in_subprocess(run.path)
        (run.log.info if ok else run.log.warning)("3d pictures and movie: %s", message)
    return summary


@dataclass
class Branch:
    """Where the stable path of ``control.follow = "both"`` leaves the round one: the round path's last stable
    state before its first unstable one (``model`` and its ``snapshot`` at collar radius ``load``, nm, step
    ``index``), the step size that led on to the unstable state, the round path's rows up to there (the
    stable path's own: up to there the two are one continuation), the internal energy's jumps so far
    (``energy_shift``, pN·nm), its ``remeshes`` and the element quality of each fresh mesh, and the critical
    point the round path located next (None when it did not)."""

    model: object
    load: float
    snapshot: object
    index: int
    step_size: float
    rows: list
    energy_shift: float
    remeshes: list
    fresh_quality: list
    critical: dict | None = None


def _trace_path(cfg, run, model, first_iterations: int, r0: float, follow: str, twin, key: str, name: str,
                branch: Branch | None = None) -> dict:
    """One 3D path from the model's unpinched state (collar radius ``r0``, nm), or from ``branch`` (the round
    path's state where the stable path of ``follow = "both"`` leaves it; its model, rows, remeshes and
    critical point carried on): the continuation of ``control``, its steps checked (``control.stability``)
    and, with ``follow = "stable"``, its saddles left. Writes ``series_<key>.csv`` and the field series
    ``<name>`` (from a branch: from the branch's state on); returns its rows, critical points, saddle exits,
    remeshes, the stop (``error``: the ContinuationError, or None), its wall time and, for the round path of
    ``follow = "both"``, the :class:`Branch` where the stable path leaves it (None if it stays stable)."""
    from constrict.fields import SurfaceSeries
    from solvers.continuation import ContinuationError, StepRules, natural_parameter

    k = cfg.control
    tag = f"{follow}: " if k.follow == "both" else ""
    if branch is not None:
        model = branch.model
        model.restore(branch.snapshot)
    fields = run.fields_dir() if cfg.output.fields else None
    writer = None
    if fields is not None:
        reference = model.reference_surface()          # collective: gathered on rank 0
        if run.is_root:
            meshes = len(branch.remeshes) if branch is not None else 0
            writer = SurfaceSeries(fields, f"{name}_mesh{meshes}" if meshes else name, cfg.output.format, reference)
    series = run.series(key)

    def measured() -> dict:
        """The model's record, with the internal energy continued across the path's remeshes so far."""
        rec = model.record(NECK_WINDOW)
        if INTERNAL_ENERGY in rec:
            rec[CONTINUED_ENERGY] = rec[INTERNAL_ENERGY] - energy_shift[0]
        return rec

    def record(step: int, load: float, iterations: int, step_size: float) -> dict:
        rec = measured()
        rec.update(mesh_index=len(path.remeshes) if path is not None else 0, dofs=model.num_dofs)
        axi = twin.line_load(rec["collar_radius_nm"])
        rec.update(step=step, newton_iterations=iterations, relax_iterations=model.relax_iterations,
                   relax_change=model.relax_change, shear_force_norm_pN=model.shear_force_norm(),
                   step_size=step_size, control_value=load, axisym_line_load_pN_per_nm=axi,
                   line_load_rel_diff=(rec["line_load_pN_per_nm"] / axi - 1.0)
                   if step > 0 and axi and math.isfinite(axi) else math.nan)   # no relative error of a zero load
        if k.stability:
            rec.update(stability_columns(model, checked.pop(step, None)))
        saddle = exits[-1] if exits and exits[-1]["step"] == step else None
        rec.update(left_saddle=int(bool(saddle and saddle["converged"])),
                   saddle_flow_steps=saddle["flow_steps"] if saddle else 0)
        return rec

    # stability = true: each step is checked by after_step (below), which locates the critical points
    # and, with follow = "stable", leaves the saddles; what it computed is reused by record()
    checked, exits = {}, []
    criticals = [dict(branch.critical)] if branch is not None and branch.critical is not None else []
    # the sum of the internal energy's jumps at the remeshes so far (pN·nm)
    energy_shift = [branch.energy_shift if branch is not None else 0.0]
    last_stable = None            # (model, load, snapshot, probe) of the previous step, if it was stable
    # the round path of follow = "both": where the stable path will leave it (set at its first unstable state)
    capture = [None] if follow == "round" and k.follow == "both" else None
    inherited = [branch is not None]  # the first unstable state from a branch: its critical point is the round path's
    fresh_quality = list(branch.fresh_quality) if branch is not None else [math.inf]   # the first mesh: the bound alone

    def probe():
        """The current state's stability (solvers.critical.Probe), its check kept for record()."""
        from solvers.critical import Probe

        inertia = model.stability()
        mode, shape = model.lowest_mode(max_it=40)
        rec = measured()
        return Probe(inertia.stable, mode.value, {key: rec[key] for key in CRITICAL_KEYS if key in rec},
                     {"n": shape["mode_number"], "normal_fraction": shape["normal_fraction"], "excess": inertia.excess},
                     known=(inertia, mode, shape))

    def after_step(step) -> bool:
        """natural_parameter's hook (stability = true): check the step; at the path's first unstable state
        after a stable one, locate the critical point (solvers/critical.py); with follow = "stable", leave
        an unstable state along its most negative mode to a stable one at the same collar radius
        (solvers.relaxation.leave_saddle) and return True. A flow that fails leaves the saddle in place,
        recorded as unstable."""
        nonlocal last_stable
        from solvers.critical import locate_critical
        from solvers.relaxation import leave_saddle

        here = probe()
        if here.stable:
            last_stable, checked[step.index] = (model, step.load, model.save(), here), here.known
            return False
        previous, last_stable = last_stable, None
        if capture is not None and capture[0] is None and previous is not None:
            capture[0] = Branch(previous[0], previous[1], previous[2], step.index - 1,
                                abs(step.load - previous[1]), [dict(r) for r in rows], energy_shift[0],
                                [dict(r) for r in path.remeshes] if path is not None else [], list(fresh_quality))
        if k.critical_halvings and previous is not None:
            if previous[0] is model:
                found = locate_critical(model, (previous[1], previous[2]), (step.load, model.save()), probe,
                                        k.critical_halvings, previous[3], here)
                criticals.append({"step": step.index, **found.summary()})
                if found.estimate == "secant of θ":
                    kind = ("a symmetry-breaking bifurcation" if found.unstable_end.mode["n"] else
                            "axisymmetric: a limit point or an axisymmetric bifurcation")
                else:              # the mode nearest zero is not the one that went unstable
                    kind = "the mode nearest zero keeps its sign: another one went unstable"
                run.log.info("critical point in [%.5f, %.5f] nm: %.5f nm (%s), line load %.5g pN/nm, mode nearest "
                             "zero n = %d (%s)", found.unstable_load, found.stable_load, found.load, found.estimate,
                             found.record["line_load_pN_per_nm"], found.unstable_end.mode["n"], kind)
                here = probe()                 # the factors are the last midpoint's
                if capture is not None and capture[0] is not None and capture[0].critical is None:
                    capture[0].critical = dict(criticals[-1])
            else:
                run.log.info("step %d: unstable after a remesh; the critical point is not located", step.index)
        elif inherited[0]:
            run.log.info("step %d: unstable, as the round path was here%s", step.index,
                         f" (its critical point: {criticals[-1]['collar_radius_nm']:.5f} nm)" if criticals else "")
        inherited[0] = False
        if follow != "stable":
            checked[step.index] = here.known
            return False
        run.log.info("step %d: collar radius %.4f nm is unstable (excess %d): leaving the saddle", step.index,
                     model.ring_radius(), here.mode["excess"])
        def flow_progress(entry):
            run.log.info("  flow step %d: friction %.3g pN/nm³, Newton %d, moved %.3e nm (in all %.3f nm)",
                         entry["step"], entry["friction_pN_per_nm3"], entry["iterations"], entry["step_motion_nm"],
                         entry["travel_nm"])

        out = leave_saddle(model, k.saddle_seed, k.saddle_friction, progress=flow_progress)
        flow = out.flow
        if criticals and criticals[-1]["step"] == step.index:     # the mode that went unstable there
            criticals[-1].update(unstable_mode_n=out.mode_number, unstable_mode_theta_pN_per_nm3=out.theta)
        exits.append({"step": step.index, "collar_radius_nm": model.ring_radius(), "theta_pN_per_nm3": out.theta,
                      "mode_n": out.mode_number, "converged": out.converged, "flow_steps": flow.steps if flow else 0,
                      "travel_nm": flow.travel if flow else 0.0, "reason": flow.reason if flow else "no negative mode",
                      "seed_mirror_deg": out.mirror_deg})
        if not out.converged:
            run.log.warning("step %d: the flow from the saddle failed (%s); the path stays on it", step.index,
                            exits[-1]["reason"])
            return False
        run.log.info("step %d: left the saddle along n = %d (θ = %.3e pN/nm³) in %d flow steps, largest normal "
                     "motion %.3f nm", step.index, out.mode_number, out.theta, flow.steps, flow.travel)
        here = probe()
        last_stable, checked[step.index] = (model, step.load, model.save(), here), here.known
        return True

    after_step = after_step if k.stability else None

    def write_fields(time_value: float):
        surface = model.surface()   # collective
        if writer is not None:
            writer.write(time_value, surface)

    path = None
    model.set_control(k.mode)          # before the first record: its stability check is under this control
    stop_value = k.radius_min if k.mode == "radius" else k.pressure_max
    start_value = r0 if k.mode == "radius" else 0.0
    if branch is None:
        rows = [record(0, 0.0, first_iterations, 0.0)]
        series.append(rows[0])
        write_fields(0.0)
        from_value, offset, first_step = start_value, 0, k.initial_step
    else:                 # the round path's rows up to the branch are this path's own
        rows = [dict(r) for r in branch.rows]
        for r in rows:
            series.append(r)
        write_fields(rows[-1]["constriction_nm"])
        from_value, offset, first_step = branch.load, branch.index, branch.step_size
    rules = StepRules(first_step, k.min_step, k.max_step, max_failures=k.max_failures)
    if after_step is not None and offset:          # step indices count on from the branch's
        check = after_step

        def after_step(step) -> bool:
            return check(dataclasses.replace(step, index=step.index + offset))
    steps = natural_parameter(model, from_value, stop_value, rules, easy_iterations=k.easy_iterations,
                              after_step=after_step)
    if cfg.fem.formulation == "ale" and cfg.fem.remesh_quality > 0.0:
        from solvers.relaxation import RelaxationRules
        from solvers.remesh import RemeshingPath, remesh

        size, f = _size_of_distance(cfg), cfg.fem

        def needs_remesh(current) -> bool:
            """Below the bound, and below 95 % of what the mesh had when new (no remesh per step when
            gmsh's own mesh is under the bound)."""
            q = current.element_quality()["min_element_quality"]
            return q < f.remesh_quality and q < 0.95 * fresh_quality[-1]

        def on_remesh(old, new):
            nonlocal model, writer, last_stable
            model = new
            fresh_quality.append(new.element_quality()["min_element_quality"])
            info = path.remeshes[-1]
            # the same state at the same collar radius on both meshes (collective)
            info["internal_energy_jump_pNnm"] = jump = new.internal_energy() - old.internal_energy()
            energy_shift[0] += jump
            if k.stability:
                # the remeshed state (the same collar radius, solved again; its record continued across the
                # jump above) is the stable end of a bracket on the new mesh: else a verdict that changes in
                # the step after a remesh has no bracket on one mesh, and the critical point is not located
                here = probe()
                last_stable = (new, info["load"], new.save(), here) if here.stable else None
                run.log.info("remesh %d: the remeshed state is %s (θ nearest zero = %.3e pN/nm³, n = %d)",
                             len(path.remeshes), "stable" if here.stable else "unstable", here.theta,
                             here.mode["n"])
            run.log.info("remesh %d at collar radius %.4f nm (%s): %d -> %d dofs, Newton %d, %.1f s, quality %.3f, "
                         "internal energy %+.3f pN·nm", len(path.remeshes), info["load"], info["why"], info["old_dofs"],
                         info["dofs"], info["iterations"], info["time_s"], fresh_quality[-1], jump)
            if fields is not None:
                reference = new.reference_surface()          # collective
                if writer is not None:
                    writer.close()
                    writer = SurfaceSeries(fields, f"{name}_mesh{len(path.remeshes)}", cfg.output.format,
                                           reference)

        path = RemeshingPath(model, lambda current: remesh(current, size, f.neck_elements_around, f.remesh_transfer,
                                                           f.mesh_symmetry, slaved_midedges=f.remesh_slaved_midedges,
                                                           mesh_equation=f.remesh_mesh_equation)[0],
                             needs_remesh, on_remesh,
                             flow=RelaxationRules(initial=f.remesh_flow) if f.remesh_flow > 0.0 else None,
                             flow_first=f.remesh_settle == "flow")
        if branch is not None:
            path.remeshes = [dict(r) for r in branch.remeshes]
        steps = path.steps(from_value, stop_value, rules, after_step=after_step,
                           easy_iterations=k.easy_iterations)
    error = None
    curve_start = time.perf_counter()
    try:
        with run.progress(abs(stop_value - start_value), key) as bar:
            bar.update_to(abs(from_value - start_value))
            for step in steps:
                step = dataclasses.replace(step, index=step.index + offset)
                rec = record(step.index, step.load, step.iterations, step.step_size)
                rows.append(rec)
                series.append(rec)
                if run.want_fields(step.index, last=False):
                    write_fields(rec["constriction_nm"])
                bar.update_to(abs(step.load - start_value))
                verdict = ""
                if k.stability:
                    verdict = (f", {'stable' if rec['stable'] else 'UNSTABLE'} (θ nearest zero = "
                               f"{rec['lowest_eigenvalue_pN_per_nm3']:.3e} pN/nm³, n = {rec['lowest_mode_n']})")
                run.log.info("%sstep %d: collar radius %.4f nm, line load %.5g pN/nm (axisym %.5g), pinch %.4f nm, "
                             "mode-2 amplitude %.2e, min quality %.3f, Newton %d + %d%s",
                             tag, step.index, rec["collar_radius_nm"], rec["line_load_pN_per_nm"],
                             rec["axisym_line_load_pN_per_nm"], rec["pinch_radius_nm"], rec["mode2_amplitude"],
                             rec["min_element_quality"], step.iterations, model.relax_iterations, verdict)
    except ContinuationError as exc:
        error = exc
    finally:
        series.close()
    if rows[-1]["step"] and not run.want_fields(rows[-1]["step"], last=False) and cfg.output.fields:
        write_fields(rows[-1]["constriction_nm"])
    if writer is not None:
        writer.close()
    elapsed = time.perf_counter() - curve_start
    return {"rows": rows, "criticals": criticals, "exits": exits, "dofs": model.num_dofs,
            "remeshes": path.remeshes if path is not None else [],
            "failed_remeshes": path.failed_remeshes if path is not None else [], "error": error,
            "stopped": str(error) if error else "", "elapsed": elapsed,
            "branch": capture[0] if capture is not None else None}


def compare_paths(round_rows: list, stable_rows: list, keys=("line_load_pN_per_nm", "bending_energy_pNnm")) -> list:
    """The stable path against the round one at the stable path's collar radii at or below the round path's
    first unstable state: per radius, each of ``keys`` on both paths and their ratio, and the ratio of the
    energy's rise above the unpinched state (the energy barrier). The energy is the discrete internal
    energy ``internal_energy_pNnm`` where the rows have it (ALE: Helfrich plus the C0 edge terms, the
    energy whose rise is the collar's work at fixed area; the Helfrich part alone misses it by several per
    cent on the quick mesh), continued across remeshes where the rows have that (``CONTINUED_ENERGY``), else
    ``bending_energy_pNnm``; ``energy_key`` says which. The round path's value
    is its own state at the same collar radius where there is one (within 1e-6 nm; both paths take the same
    radius steps until one of them fails a step), else the linear interpolation between its two neighbours
    in radius (``interpolated`` true)."""
    import numpy as np

    if len(round_rows) < 2:
        return []
    energy = energy_key(round_rows[0])
    radii = np.array([r["collar_radius_nm"] for r in round_rows])
    order = np.argsort(radii)
    unstable = [r["collar_radius_nm"] for r in round_rows if not r.get("stable", 1)]
    below = max(unstable) if unstable else -math.inf       # the round path's stable part is not compared
    out = []
    for row in stable_rows[1:]:
        radius = row["collar_radius_nm"]
        if radius > below + 1e-9 or not (radii.min() <= radius <= radii.max()):
            continue
        nearest = int(np.argmin(np.abs(radii - radius)))
        matched = abs(radii[nearest] - radius) < 1e-6
        entry = {"collar_radius_nm": radius, "interpolated": not matched, "stable": row.get("stable", 1),
                 "energy_key": energy}
        for q in dict.fromkeys(keys + (energy,)):
            value = (round_rows[nearest][q] if matched else
                     float(np.interp(radius, radii[order], np.array([r[q] for r in round_rows])[order])))
            entry[f"round_{q}"], entry[f"stable_{q}"] = value, row[q]
            entry[f"{q}_ratio"] = row[q] / value if value else math.nan
        rise = entry[f"round_{energy}"] - round_rows[0][energy]
        entry["energy_rise_ratio"] = (entry[f"stable_{energy}"] - stable_rows[0][energy]) / rise if rise else math.nan
        out.append(entry)
    return out


def movie(run_dir: Path, cfg) -> list:
    """3D pictures, the movie and the neck cross-sections of the run's field series (``constrict movie``)."""
    from constrict.render import render_run

    return render_run(run_dir, time_label="constriction (nm)", names=[SERIES_NAME],
                      sections={SERIES_NAME: cfg.collar.position}, title=cfg.study.title)


def plot(run_dir: Path, cfg, figures: bool = True) -> dict:
    """Line load, stiffness, bending energy and ovality against constriction, 3D and axisymmetric;
    with the stability columns, the lowest constrained eigenvalue (by mode number) and the inertia."""
    import numpy as np

    from constrict.plotting import existing, read_csv

    run_dir = Path(run_dir)
    path3 = run_dir / "series_3d.csv"
    if not path3.exists():
        return {}
    s3 = read_csv(path3)
    sa = read_csv(run_dir / "series_axisym.csv") if (run_dir / "series_axisym.csv").exists() else None
    sr = read_csv(run_dir / "series_3d_round.csv") if (run_dir / "series_3d_round.csv").exists() else None
    out = {"steps": int(len(s3["step"]) - 1)}
    if not figures:
        return out
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig_dir = run_dir / "figures"
    fig_dir.mkdir(exist_ok=True)
    checked = "lowest_eigenvalue_pN_per_nm3" in s3
    fig, axes = plt.subplots(2, 3 if checked else 2, figsize=(14.5 if checked else 10, 7.5), squeeze=False)
    a_load, a_stiff = axes[0, 0], axes[0, 1]
    a_energy, a_oval = axes[1, 0], axes[1, 1]

    def stiffness(c, load):
        return np.gradient(load, c) if len(c) > 2 else np.full_like(c, np.nan)

    c3 = s3["constriction_nm"]
    a_load.plot(c3, s3["line_load_pN_per_nm"], "o-", ms=3, label="3D")
    a_stiff.plot(c3, stiffness(c3, s3["line_load_pN_per_nm"]), "o-", ms=3, label="3D")
    e3 = energy_key(s3)
    a_energy.plot(c3, s3[e3], "o-", ms=3, label="3D")
    if sr is not None:
        cr, stable_r = sr["constriction_nm"], sr["stable"] > 0.5
        _plot_branch(a_load, cr, sr["line_load_pN_per_nm"], stable_r, "C1", "3D round path")
        _plot_branch(a_stiff, cr, stiffness(cr, sr["line_load_pN_per_nm"]), stable_r, "C1", "3D round path")
        _plot_branch(a_energy, cr, sr[e3], stable_r, "C1", "3D round path")
    if sa is not None:
        ca = sa["constriction_nm"]
        a_load.plot(ca, sa["line_load_pN_per_nm"], "k--", label="axisymmetric")
        a_stiff.plot(ca, stiffness(ca, sa["line_load_pN_per_nm"]), "k--", label="axisymmetric")
        a_energy.plot(ca, sa["bending_energy_pNnm"], "k--", label="axisymmetric")
    for n in range(1, 7):
        a_oval.semilogy(c3, np.maximum(s3[f"mode{n}_amplitude"], 1e-17), label=f"n = {n}")
    if checked:
        unstable = s3["stable"] < 0.5
        if np.any(unstable):
            a_load.plot(c3[unstable], s3["line_load_pN_per_nm"][unstable], "rx", ms=7, label="3D unstable")
        if "left_saddle" in s3 and np.any(s3["left_saddle"] > 0.5):
            moved = s3["left_saddle"] > 0.5
            a_load.plot(c3[moved], s3["line_load_pN_per_nm"][moved], "g*", ms=10,
                        label="3D: left a saddle (viscous relaxation)")
        a_eig, a_count = axes[0, 2], axes[1, 2]
        for n in np.unique(s3["lowest_mode_n"]).astype(int):
            sel = s3["lowest_mode_n"] == n
            a_eig.plot(c3[sel], s3["lowest_eigenvalue_pN_per_nm3"][sel], "o", ms=4, label=f"lowest mode: n = {n}")
        a_eig.axhline(0.0, color="k", lw=0.8)
        a_eig.set_ylabel("lowest constrained eigenvalue θ (pN/nm³)")
        a_count.step(c3, s3["negative_excess"], where="post", label="negative pivots beyond the constraints")
        a_count.plot(c3, s3["lowest_mode_normal_fraction"], "s", ms=3, label="lowest mode: normal fraction")
        a_count.set_ylabel("count / fraction")
    a_load.set_ylabel("line load P·h (pN/nm)")
    a_stiff.set_ylabel("stiffness d(line load)/d(constriction) (pN/nm²)")
    a_energy.set_ylabel(ENERGY_LABELS[e3])
    a_oval.set_ylabel("collar ring: |c_n|/c_0")
    for ax in axes.flat:
        ax.set_xlabel("constriction (nm)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    summary_path = run_dir / "summary.json"
    criticals = json.loads(summary_path.read_text()).get("critical_points", []) if summary_path.exists() else []
    for point in criticals:
        a_load.plot([point["constriction_nm"]], [point["line_load_pN_per_nm"]], "kD", ms=7, mfc="none",
                    label=f"critical point (n = {_critical_mode(point)})")
    a_load.legend(fontsize=8)
    fig.suptitle(cfg.study.title, fontsize=10)
    fig.tight_layout()
    target = fig_dir / "neck3d_curves.png"
    fig.savefig(target, dpi=120)
    plt.close(fig)
    figures = [target]
    if checked:
        figures.append(_plot_against_collar_radius(fig_dir, cfg, s3, sa, criticals, sr))
    out["figures"] = [str(p) for p in existing(figures)]
    return out


#: axis labels of the 3D energy columns (energy_key; the axisymmetric curve beside it is its Helfrich energy)
ENERGY_LABELS = {CONTINUED_ENERGY: "energy (pN·nm; 3D: Helfrich + C0 edge terms, continued across remeshes)",
                 INTERNAL_ENERGY: "energy (pN·nm; 3D: Helfrich + C0 edge terms)",
                 "bending_energy_pNnm": "bending energy (pN·nm)"}


def _critical_mode(point: dict) -> int:
    """The azimuthal number of the mode that went unstable at a critical point of summary.json: the saddle
    exit's seed mode if the path left it there, else the mode nearest zero at the bracket's unstable end."""
    return point.get("unstable_mode_n", point["mode_at_unstable_end"]["n"])


def _plot_branch(ax, x, y, stable, color: str, label: str):
    """One path: solid through its stable states, dashed where a state at either end of a segment is
    unstable (issue #8's convention), unstable states as open circles."""
    import numpy as np

    x, y, stable = np.asarray(x), np.asarray(y), np.asarray(stable, bool)
    ax.plot(x[stable], y[stable], "o", ms=3, color=color, label=f"{label}: stable")
    if np.any(~stable):
        ax.plot(x[~stable], y[~stable], "o", ms=4, mfc="none", color=color, label=f"{label}: unstable")
    for i in range(len(x) - 1):
        ax.plot(x[i:i + 2], y[i:i + 2], "-" if stable[i] and stable[i + 1] else "--", color=color, lw=1.2)


def _plot_against_collar_radius(fig_dir: Path, cfg, s3, sa, criticals, sr=None) -> Path:
    """Line load and energy (:func:`energy_key`) against the collar radius (the controlled quantity: 3D and round
    path compared at the same collar, where a buckled neck's pinch radius mixes its flattening and its
    sideways shift with its narrowing), unstable states crossed, the critical points marked; and the
    collar ring's half least width and centroid offset (how far the neck really narrowed, and moved). ``sr``:
    the round path of a ``follow = "both"`` run, dashed where unstable."""
    import numpy as np
    import matplotlib.pyplot as plt

    fig, (a_load, a_energy, a_ring) = plt.subplots(1, 3, figsize=(14.5, 4.2))
    r3, unstable = s3["collar_radius_nm"], s3["stable"] < 0.5
    e3 = energy_key(s3)
    for ax, key, axisym_key, label in (
            (a_load, "line_load_pN_per_nm", "line_load_pN_per_nm", "line load P·h (pN/nm)"),
            (a_energy, e3, "bending_energy_pNnm", ENERGY_LABELS[e3])):
        ax.plot(r3, s3[key], "o-", ms=3, label="3D (stable path)" if sr is not None else "3D")
        if np.any(unstable):
            ax.plot(r3[unstable], s3[key][unstable], "rx", ms=7, label="3D unstable")
        if sr is not None:
            _plot_branch(ax, sr["collar_radius_nm"], sr[key], sr["stable"] > 0.5, "C1", "3D round path")
        if sa is not None:
            ax.plot(sa["collar_radius_nm"], sa[axisym_key], "k--", label="axisymmetric (round)")
        for point in criticals:
            if key in point:
                ax.plot([point["collar_radius_nm"]], [point[key]], "kD", ms=7, mfc="none",
                        label=f"critical point (n = {_critical_mode(point)})")
        ax.set_ylabel(label)
    if "ring_half_min_width_nm" in s3:
        a_ring.plot(r3, s3["ring_half_min_width_nm"], "o-", ms=3, label="collar ring: half least width")
        a_ring.plot(r3, s3["pinch_radius_nm"], "s-", ms=3, label="pinch radius (from the axis)")
        a_ring.plot(r3, s3["ring_centre_offset_nm"], "^-", ms=3, label="collar ring: centroid off the axis")
        a_ring.set_ylabel("nm")
    for ax in (a_load, a_energy, a_ring):
        ax.set_xlabel("collar radius (nm)")
        ax.invert_xaxis()
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.suptitle(f"{cfg.study.title}: against the collar radius", fontsize=10)
    fig.tight_layout()
    target = fig_dir / "neck3d_collar_radius.png"
    fig.savefig(target, dpi=120)
    plt.close(fig)
    return target
