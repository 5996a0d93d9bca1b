"""Drive the ALE tube (quick mesh by default) by radius control and save every converged state.

    .venv/bin/python benchmarks/ale_stall/save.py rmin=14 step=0.5 k=1 out=states.npz [mesh=4 cmesh=1 midedge=0 ring=0 tangent=penalty]

Saves w (displacement), N (the splitting field of the step), P (collar pressure) and r (target
collar radius) per step, for the other scripts of this folder (``states=..., idx=...``).
"""
import sys, time
import numpy as np
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[2]))
from constrict.config import load_config
from studies import neck3d
from geometry import charts, surfaces
from solvers import shell3d, ale3d
from solvers.continuation import StepRules, natural_parameter

args = dict(a.split("=") for a in sys.argv[1:])
rmin = float(args.get("rmin", 14.3)); step = float(args.get("step", 0.5))
mesh = float(args.get("mesh", 4)); cmesh = float(args.get("cmesh", 1)); out = args.get("out", "states.npz")
extra = [a for a in sys.argv[1:] if a.startswith("set:")]
cfg = load_config("neck3d_tube_quick", [f"fem.mesh_size={mesh}", f"fem.collar_mesh_size={cmesh}",
                                        'collar.direction="normal"', 'geometry.tension="reservoir"', "control.stability=false"] + [e[4:] for e in extra])
g, c = cfg.geometry, cfg.collar

def build(k=1.0):
    """The quick ALE tube with mesh stiffness k; the mid-edge rule's k_e from ``midedge=`` (pN/nm,
    default 100; ``midedge=0``: the model before the rule, as the diagnostics of benchmarks/ale3d.md); the
    ring rule's k_r from ``ring=`` (default 100, 0: off), the stability tangent from ``tangent=`` (reduced,
    the default, or penalty)."""
    profile = surfaces.RevolvedProfile.cylinder(g.radius, g.tube_length)
    chart = charts.ring_annulus_chart(1.0, profile.outer_chart_radius, profile.chart_size(neck3d._size_function(cfg)),
                                      rings=[float(profile.chart_radius(c.position))])
    edges = {charts.INNER: shell3d.EdgeCondition(), charts.OUTER: shell3d.EdgeCondition()}
    collar = dict(position=c.position, width=c.height, edge_width=c.edge_width, nominal_height=c.height)
    return ale3d.AleShellModel(chart, profile.embedding(), profile.coordinate(), cfg.membrane, cfg.fem, edges, collar,
                               mesh_stiffness=k, midedge_stiffness=float(args.get("midedge", 100.0)),
                               stability_tangent=args.get("tangent", "reduced"),
                               ring_stiffness=float(args.get("ring", 100.0)),
                               slaved_midedges=args.get("slaved", "0") == "1", mesh_equation=args.get("meq", "harmonic"),
                               mesh_length=g.radius)

if __name__ == "__main__":
    model = build(float(args.get("k", 1.0)))
    res = model.solve_at(0.0)
    model.reference_ring_radius = model.ring_radius()
    model.set_control("radius")
    states = []
    t0 = time.perf_counter()
    try:
        for st in natural_parameter(model, model.ring_radius(), rmin, StepRules(step, 0.01, step, max_failures=4)):
            rec = model.record(10.0)
            states.append((model.w.x.array.copy(), model.N.x.array.copy(), float(model.collar.pressure.value),
                           model.target_radius))
            print(f"r={rec['collar_radius_nm']:.4f} L={rec['line_load_pN_per_nm']:.5f} its={st.iterations} "
                  f"q={rec['min_element_quality']:.3f} t={time.perf_counter()-t0:.1f}", flush=True)
    except Exception as exc:
        print("STOP", exc)
    np.savez(out, w=np.array([s[0] for s in states]), N=np.array([s[1] for s in states]),
             P=np.array([s[2] for s in states]), r=np.array([s[3] for s in states]))
