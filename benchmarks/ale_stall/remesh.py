"""The quick ALE tube driven by radius control, remeshed (solvers/remesh.py) whenever the element quality
falls below ``q=`` or a step fails; the line load against the axisymmetric twin at every step.

    .venv/bin/python benchmarks/ale_stall/remesh.py rmin=2 step=0.5 q=0.6 around=48 [transfer=profile] [stab=10]
        [set:KEY=VALUE ...]

``stab=R``: the stability check of the state (reduced tangent: the negative pivots beyond the constraint
rows, the lowest θ and its mode) at every step with a collar radius at most R nm, with ``both=1`` under
pressure control as well; ``log=1``: the
solvers' log (Newton, the settle homotopy) from the first remesh on.
"""
import math, sys, time
from pathlib import Path
sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from constrict.config import load_config
from studies import neck3d
from solvers import remesh
from solvers.continuation import ContinuationError, StepRules, natural_parameter
from report import print_stability

args = dict(a.split("=", 1) for a in sys.argv[1:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[1:] if a.startswith("set:")]
rmin = float(args.get("rmin", 2)); step = float(args.get("step", 0.5)); qmin = float(args.get("q", 0.6))
around = int(args.get("around", 48))
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"', "control.stability=false"]
                  + extra)
f = cfg.fem

def size(d):
    import numpy as np
    return np.minimum(f.mesh_size, f.collar_mesh_size + f.size_growth * np.maximum(d - f.collar_refine_width, 0.0))

twin = neck3d.AxisymTwin.traced(cfg, max(0.98 * rmin, 1.0))
t0 = time.perf_counter()
model = neck3d.build_model(cfg)
model.solve_at(0.0)
model.reference_ring_radius = model.ring_radius()
model.set_control("radius")
print(f"unpinched r={model.ring_radius():.5f} dofs={model.num_dofs} t={time.perf_counter()-t0:.1f}", flush=True)


r, dt, remeshed_here = model.ring_radius(), step, False
while r > rmin + 1e-9:
    try:
        for st in natural_parameter(model, r, rmin, StepRules(dt, 0.01, step, max_failures=4)):
            rec = model.record(10.0)
            r, dt, remeshed_here = st.load, st.step_size, False
            axi = twin.line_load(rec["collar_radius_nm"])
            print(f"r={rec['collar_radius_nm']:.4f} L={rec['line_load_pN_per_nm']:.5f} err={rec['line_load_pN_per_nm']/axi-1:+.4%} "
                  f"its={st.iterations} q={rec['min_element_quality']:.3f} pinch={rec['pinch_radius_nm']:.3f} "
                  f"m1={rec['mode1_amplitude']:.1e} t={time.perf_counter()-t0:.1f}", flush=True)
            stab_below = float(args.get("stab", 0))
            if rec["collar_radius_nm"] <= stab_below:
                print_stability(model, ("radius", "pressure") if args.get("both") else ("radius",))
            if rec["min_element_quality"] < qmin:
                break
        else:
            break
    except ContinuationError as exc:
        print("FAILED:", exc, flush=True)
        if remeshed_here:
            break
    t1 = time.perf_counter()
    model, mer = remesh.remesh(model, size, around, args.get("transfer", "field"),
                               slaved_midedges=f.remesh_slaved_midedges,
                               mesh_equation=f.remesh_mesh_equation)
    print(f"  fresh mesh before the solve: q={model.element_quality()['min_element_quality']:.3f}", flush=True)
    if "log" in args:
        import logging
        logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s", force=True)
    res = remesh.settle(model, r)
    remeshed_here = True
    rec = model.record(10.0)
    axi = twin.line_load(rec["collar_radius_nm"])
    print(f"REMESH at r={r:.4f}: dofs={model.num_dofs} modulus={math.log(model.chart.outer_radius):.3f} "
          f"ovality={mer.ovality.max():.1e} conv={res.converged} its={res.iterations} "
          f"L={rec['line_load_pN_per_nm']:.5f} err={rec['line_load_pN_per_nm']/axi-1:+.4%} q={rec['min_element_quality']:.3f} "
          f"({time.perf_counter()-t1:.1f} s)", flush=True)
    if not res.converged:
        break
print(f"END r={model.ring_radius():.4f} t={time.perf_counter()-t0:.1f}")
