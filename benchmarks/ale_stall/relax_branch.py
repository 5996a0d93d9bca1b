"""The buckled branch of the fixed-area ALE tube, entered by viscous relaxation (solvers/relaxation.py).

    .venv/bin/python benchmarks/ale_stall/relax_branch.py [length=40] [radius=18.5] [seed=0.2] [sign=1] [friction=4]
        [end=17] [step=0.125] [quality=0.3] [stay_stable=1] [out=branch.csv] [set:KEY=VALUE ...]

The quick tube (ALE, normal collar, ``geometry.tension = "area"``, ``fem.mesh_equation = "normal"``) of
length ``length`` nm, the round path by radius control to about ``radius`` (whole steps of 0.25 nm), past
its critical point (benchmarks/ale_stall/critical.py). There the most negative mode φ (θ < 0, scaled to a
largest normal displacement of 1 nm) is added to the round state, ``sign``·``seed``·φ, and the viscous
flow under radius control (the collar radius and the area held; solvers/relaxation.py, its friction
starting at ``friction``·|θ|) relaxes the state to a stable equilibrium. Then radius control along that
branch to ``end`` in steps of ``step`` (halved after a failure), remeshed (solvers/remesh.py, the field
moved as it is) when the least element quality falls below ``quality`` or a step fails. With
``stay_stable`` a state the step finds unstable is relaxed in the same way (seeded by its most negative
mode): the path a slowly squeezed neck takes, through every further loss of stability.

Per state one line: line load against the round path's (the axisymmetric twin at the same collar radius),
tension, bending energy, the ring's min/max radius and n = 2 amplitude, the verdict and the eigenvalue
nearest zero with its n; then the round path's line load and bending energy at the same pinch radius (the
neck's least distance from the axis: the constriction), the element quality, and a row of ``out`` (CSV;
the collar ring's nodes, sorted by angle, in ``out`` with the suffix .rings.npz, one array per row), and
the ring's centroid offset from the axis and half least width: a neck that moves sideways has a small
pinch radius without narrowing.
The mesh equation is "normal" (the nodes move along the normal): with "harmonic" the round path cannot
pass 19.0 nm (benchmarks/ale3d.md, "The buckled branch").
"""
import csv
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parent))
import numpy as np

from solvers.continuation import StepRules, natural_parameter
from solvers.relaxation import leave_saddle
from solvers.remesh import remesh, settle
from studies import neck3d
from report import describe_state, fixed_area_tube

args = dict(a.split("=", 1) for a in sys.argv[1:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[1:] if a.startswith("set:")]
length, radius = float(args.get("length", 40)), float(args.get("radius", 18.5))
seed, sign = float(args.get("seed", 0.2)), float(args.get("sign", 1.0))
friction = float(args.get("friction", 4.0))
end, step = float(args.get("end", 17.0)), float(args.get("step", 0.125))
out_path = args.get("out", "")
quality = float(args.get("quality", 0.3))
stay_stable = args.get("stay_stable", "1") == "1"
cfg, twin, model, t0 = fixed_area_tube(length, ['fem.mesh_equation="normal"'] + extra, 2.0)
start = model.ring_radius()
radius = start - round((start - radius) / 0.25) * 0.25      # whole steps of 0.25 nm: no tiny last step
for _ in natural_parameter(model, start, radius, StepRules(0.25, 1e-3, 0.25)):
    pass
comm = model.comm
rows, rings = [], []


def describe(label: str):
    """describe_state, then the round path at the same pinch radius, and a CSV row."""
    out = describe_state(model, twin, label, t0)
    rec = out["record"]
    same_pinch = twin.state(rec["pinch_radius_nm"])
    round_load = same_pinch.line_load if same_pinch else float("nan")
    round_bending = same_pinch.bending_energy if same_pinch else float("nan")
    same_collar = twin.state(rec["collar_radius_nm"])
    print(f"  pinch radius {rec['pinch_radius_nm']:.4f} nm (constriction {rec['constriction_nm']:.3f} nm): round path "
          f"there {round_load:.5f} pN/nm, bending {round_bending:.2f} pN·nm; 3D/round line load "
          f"{rec['line_load_pN_per_nm'] / round_load:.4f}, bending {rec['bending_energy_pNnm'] / round_bending:.4f}; "
          f"round bending at the same collar radius {same_collar.bending_energy if same_collar else float('nan'):.2f}; "
          f"element quality {rec['min_element_quality']:.3f}",
          flush=True)
    rows.append({"label": label, "verdict": out["inertia"].verdict, "excess": out["inertia"].excess,
                 "theta_pN_per_nm3": out["mode"].value, "mode_n": out["shape"]["mode_number"],
                 **{k: rec[k] for k in ("collar_radius_nm", "pinch_radius_nm", "constriction_nm", "line_load_pN_per_nm",
                                        "pressure_pN_per_nm2", "tension_pN_per_nm", "bending_energy_pNnm",
                                        "ring_min_radius_nm", "ring_max_radius_nm", "mode2_amplitude")},
                 "round_line_load_same_collar": twin.line_load(rec["collar_radius_nm"]),
                 "round_line_load_same_pinch": round_load, "round_bending_same_pinch": round_bending})
    ring = np.concatenate(comm.allgather(model._ring_points()))
    rings.append(ring[np.argsort(np.arctan2(ring[:, 1], ring[:, 0]))])
    rows[-1].update(ring_centre_offset_nm=rec["ring_centre_offset_nm"], ring_half_min_width_nm=rec["ring_half_min_width_nm"])
    print(f"  ring centroid {rec['ring_centre_offset_nm']:.3f} nm off the axis, half least width "
          f"{rec['ring_half_min_width_nm']:.3f} nm", flush=True)
    if out_path and comm.rank == 0:
        np.savez(Path(out_path).with_suffix(".rings.npz"), *rings)
        with open(out_path, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    return out


def seed_and_relax(label: str) -> bool:
    """Leave the saddle along its most negative mode (solvers.relaxation.leave_saddle: ``sign``·``seed`` nm
    of it, friction ``friction``·|θ|) to a stable state; False if there is no negative mode or the flow
    fails."""
    exit_ = leave_saddle(model, sign * seed, friction, progress=progress)
    if exit_.flow is None:
        print(f"{label}: no negative mode among the four nearest −0.05 pN/nm³", flush=True)
        return False
    print(f"{label} relaxation from θ {exit_.theta:+.4e} pN/nm³ (n = {exit_.mode_number}): "
          f"{'converged' if exit_.converged else 'FAILED: ' + exit_.flow.reason} after {exit_.flow.steps} steps, "
          f"largest normal motion {exit_.flow.travel:.3f} nm", flush=True)
    return exit_.converged


def progress(entry):
    print(f"  flow step {entry['step']}: friction {entry['friction_pN_per_nm3']:.3g} pN/nm³, {entry['iterations']} its, "
          f"moved {entry['step_motion_nm']:.3e} nm (travel {entry['travel_nm']:.3f}), pressure "
          f"{entry['pressure_pN_per_nm2']:.5f} pN/nm², t {time.perf_counter() - t0:.0f} s", flush=True)


def remeshed(why: str) -> bool:
    """The model on a fresh conformal chart of its surface (solvers/remesh.py, the field moved as it is),
    settled at its collar radius; False (the old model kept) if the new one does not converge."""
    global model
    new = remesh(model, size, cfg.fem.neck_elements_around, "field", slaved_midedges=cfg.fem.remesh_slaved_midedges,
                 mesh_equation=cfg.fem.remesh_mesh_equation)[0]
    result = settle(new, model.target_radius)
    print(f"remesh at {model.target_radius:.4f} nm ({why}): {model.num_dofs} -> {new.num_dofs} dofs, "
          f"{'converged' if result.converged else 'FAILED: ' + result.reason_name}, quality "
          f"{new.element_quality()['min_element_quality']:.3f}", flush=True)
    if result.converged:
        model = new
    return result.converged


describe("round")
if not seed_and_relax("round"):
    sys.exit(1)
describe("buckled")
size = neck3d._size_of_distance(cfg)
radius, h, fresh = model.target_radius, step, False
while radius - h >= end - 1e-9:
    snapshot = model.save()
    result = model.solve_at(radius - h)
    if not result.converged:
        model.restore(snapshot)
        if not fresh and remeshed(f"the step to {radius - h:.4f} nm failed"):
            fresh = True
            continue
        h /= 2
        if h < 1e-3:
            print(f"the branch stopped at {radius:.4f} nm: {result.reason_name}", flush=True)
            break
        continue
    model.accept()
    radius, fresh = radius - h, False
    inertia = model.stability()
    if not inertia.stable and stay_stable:
        print(f"  {radius:.4f} nm: unstable (excess {inertia.excess}): relaxing", flush=True)
        snapshot = model.save()
        if not seed_and_relax("branch"):
            model.restore(snapshot)
    describe("buckled step")
    if model.element_quality()["min_element_quality"] < quality and remeshed("element quality"):
        fresh = True
