"""Printing helpers shared by the ALE stall scripts."""
import time

from studies import neck3d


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
