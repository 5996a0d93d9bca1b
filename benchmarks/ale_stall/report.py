"""Printing helpers shared by the ALE stall scripts, and the short fixed-area tube they study."""
import time

from studies import neck3d


def fixed_area_tube(length: float, options: list, twin_min: float):
    """The quick tube (``neck3d_tube_quick``) in ALE with a normal collar, area fixed (``geometry.tension =
    "area"``), ``length`` nm long with the collar at mid-height, ``options`` (config overrides) on top;
    solved unpinched, accepted and put under radius control. Returns (cfg, twin, model, t0): the twin is
    the axisymmetric round path traced to ``twin_min`` nm, t0 the perf_counter before it."""
    from constrict.config import load_config

    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"',
                                            'geometry.tension="area"', f"geometry.tube_length={length}",
                                            f"collar.position={length / 2}", "control.stability=false"] + options)
    t0 = time.perf_counter()
    twin = neck3d.AxisymTwin.traced(cfg, twin_min)
    model = neck3d.build_model(cfg)
    assert model.solve_at(0.0).converged
    model.accept()
    model.set_control("radius")
    print(f"unpinched: r_c {model.ring_radius():.6f} nm, tension {float(model.tension.value):.6f} pN/nm, "
          f"{model.num_dofs} dofs, mesh {cfg.fem.mesh_size}/{cfg.fem.collar_mesh_size} nm, "
          f"{time.perf_counter() - t0:.0f} s", flush=True)
    return cfg, twin, model, t0


def print_stability(model, controls=("radius",)):
    """The stability check of the model's state (:func:`studies.neck3d.stability_columns`) under each control
    of ``controls``: "radius" (the collar radius bordered) or "pressure" (the collar pressure held, the study's
    force control); the model is left under radius control."""
    for control in controls:
        ts = time.perf_counter()
        model.set_control(control)
        cols = neck3d.stability_columns(model)
        print(f"  stability ({control}): excess {cols['negative_excess']}, zero {cols['zero_pivots']}, lowest θ "
              f"{cols['lowest_eigenvalue_pN_per_nm3']:.4e} pN/nm³, n = {cols['lowest_mode_n']}, normal fraction "
              f"{cols['lowest_mode_normal_fraction']:.2f} ({time.perf_counter() - ts:.1f} s)", flush=True)
    model.set_control("radius")


def print_modes(model, count: int):
    """The ``count`` eigenpairs nearest zero of the last stability check's tangent (pressure-control spectrum,
    :meth:`solvers.shell3d.ShellModel.softest_modes`): θ, the azimuthal number n at the ring, the normal fraction
    and the axial centre of the normal motion."""
    ts = time.perf_counter()
    modes = model.softest_modes(count)
    print(f"  {len(modes)} modes nearest zero ({time.perf_counter() - ts:.1f} s): θ (pN/nm³), n, normal fraction, z̄ (nm)")
    for m in modes:
        print(f"    {m['theta']:+.4e}  n={m['mode_number']}  {m['normal_fraction']:.2f}  z={m['axial_centre_nm']:.1f}",
              flush=True)


def describe_state(model, twin, label: str, start: float) -> dict:
    """One line on the model's state under its control: collar radius, line load against the round path's
    (``twin``: :class:`studies.neck3d.AxisymTwin` at the same collar radius), tension, bending energy, the
    ring's min/max radius and n = 2 amplitude, the verdict and the eigenvalue nearest zero with its n;
    ``start``: the run's perf_counter origin. Returns the inertia, mode, shape and record."""
    inertia = model.stability()
    mode, shape = model.lowest_mode(max_it=60)
    rec = model.record(neck3d.NECK_WINDOW)
    round_load = twin.line_load(rec["collar_radius_nm"])
    print(f"{label}: r_c {rec['collar_radius_nm']:.5f} nm, line load {rec['line_load_pN_per_nm']:.5f} pN/nm "
          f"(round path {round_load:.5f}, {100 * (rec['line_load_pN_per_nm'] / round_load - 1):+.2f} %), tension "
          f"{rec['tension_pN_per_nm']:.4f} pN/nm, bending {rec['bending_energy_pNnm']:.2f} pN·nm, ring "
          f"{rec['ring_min_radius_nm']:.4f}–{rec['ring_max_radius_nm']:.4f} nm (n=2 amplitude "
          f"{rec['mode2_amplitude']:.2e}), {inertia.verdict} (excess {inertia.excess}), θ {mode.value:.4e} "
          f"pN/nm³ n = {shape['mode_number']} (normal fraction {shape['normal_fraction']:.2f}), "
          f"t {time.perf_counter() - start:.0f} s", flush=True)
    return {"inertia": inertia, "mode": mode, "shape": shape, "record": rec}
