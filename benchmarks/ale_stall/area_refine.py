"""The fixed-area ALE tube: line load, tension and axial force at a collar radius against the twin, per mesh.

    .venv/bin/python benchmarks/ale_stall/area_refine.py FAR COLLAR RADIUS [KEY=VALUE ...]

FAR, COLLAR: fem.mesh_size and fem.collar_mesh_size (nm) of the quick tube (ALE, normal collar,
geometry.tension = "area"); radius control from the unpinched state to RADIUS (nm) in steps of 0.5 nm on
the first mesh (no remesh); the twin solved at the collar radius reached. Further config overrides as
KEY=VALUE. One line of output.
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from constrict.config import load_config
from studies import neck3d
from solvers.continuation import StepRules, natural_parameter
from solvers.axisym_neck import solve_radius

far, near, target = float(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
extra = sys.argv[4:]
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="area"',
                                        "control.stability=false",
                                        f"fem.mesh_size={far}", f"fem.collar_mesh_size={near}"] + extra)
t0 = time.perf_counter()
model = neck3d.build_model(cfg)
assert model.solve_at(0.0).converged
model.accept()
model.set_control("radius")
for step in natural_parameter(model, model.ring_radius(), target, StepRules(0.5, 0.01, 0.5)):
    pass
rec = model.record(neck3d.NECK_WINDOW)
st = solve_radius(neck3d.axisym_setup(cfg), model.ring_radius())
print(f"far {far} near {near} dofs {model.num_dofs}: r_c {model.ring_radius():.6f} line load {rec['line_load_pN_per_nm']:.6f} "
      f"(twin {st.line_load:.6f}, {100*(rec['line_load_pN_per_nm']/st.line_load-1):+.3f} %), tension {rec['tension_pN_per_nm']:.6f} "
      f"(twin {st.edge_tension:.6f}), axial force {rec['axial_force_pN']:.4f} (twin {st.axial_force:.4f}), "
      f"{time.perf_counter()-t0:.0f} s", flush=True)
