"""The critical point of the fixed-area ALE tube by extrapolating the n = 2 eigenvalue from round states.

    .venv/bin/python benchmarks/ale_stall/critical_theta.py [length=40] [radii=19.5,19.25,19.125,19.0625]
        [set:KEY=VALUE ...]

Why not only bisection (critical.py, or the study's control.critical_halvings): the chart mesh is not
axisymmetric, an imperfection, so near the critical point the round path's n = 2 amplitude grows as
1/θ₂, and on a finer mesh Newton from a stable round state may converge onto the stable buckled branch
below the critical point (measured on the 2/0.5 nm mesh: the states at 18.94–18.89 nm were flattened,
ring 17.7–20.1 nm, and stable): the bisection then brackets the path's verdict, not the round branch's.
Here the round path (radius control, the quick tube of critical.py, mesh equation "normal") is
stopped at ``radii`` (nm), all above the critical point, where the ring is still round (n = 2 amplitude
printed); at each, θ₂ (the lowest eigenvalue of an n = 2 mode: softest_modes, six nearest zero) and the
line load. The critical radius is the zero of θ₂(r) extrapolated from the last three radii by a
quadratic (the linear zero through the last two is printed too: their difference is the extrapolation's
error bar), and the line load, tension and bending energy there are the same quadratic extrapolations
of the path's values.
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np

from constrict.config import load_config
from solvers.continuation import StepRules, natural_parameter
from studies import neck3d

args = dict(a.split("=", 1) for a in sys.argv[1:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[1:] if a.startswith("set:")]
length = float(args.get("length", 40))
radii = [float(r) for r in args.get("radii", "19.5,19.25,19.125,19.0625").split(",")]
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="area"',
                                        f"geometry.tube_length={length}", f"collar.position={length / 2}",
                                        'fem.mesh_equation="normal"', "control.stability=false",
                                        "fem.remesh_quality=0"] + extra)
t0 = time.perf_counter()
twin = neck3d.AxisymTwin.traced(cfg, 17.0)
model = neck3d.build_model(cfg)
assert model.solve_at(0.0).converged
model.accept()
model.set_control("radius")
print(f"unpinched: r_c {model.ring_radius():.6f} nm, {model.num_dofs} dofs, mesh {cfg.fem.mesh_size}/"
      f"{cfg.fem.collar_mesh_size} nm, α {cfg.fem.penalty_alpha}, {time.perf_counter() - t0:.0f} s", flush=True)
rows = []
for radius in radii:
    for _ in natural_parameter(model, model.ring_radius(), radius, StepRules(0.25, 1e-3, 0.25)):
        pass
    inertia = model.stability()
    modes = model.softest_modes(6, target=0.0)
    theta = {n: min((m["theta"] for m in modes if m["mode_number"] == n), default=float("nan")) for n in (1, 2)}
    rec = model.record(neck3d.NECK_WINDOW)
    rows.append((rec["collar_radius_nm"], theta[2], rec["line_load_pN_per_nm"], rec["tension_pN_per_nm"],
                 rec["bending_energy_pNnm"]))
    print(f"r_c {rec['collar_radius_nm']:.5f} nm: θ₂ {theta[2]:.5e}, θ₁ {theta[1]:.5e} pN/nm³, {inertia.verdict} "
          f"(excess {inertia.excess}), line load {rec['line_load_pN_per_nm']:.5f} pN/nm (round path "
          f"{twin.line_load(rec['collar_radius_nm']):.5f}), tension {rec['tension_pN_per_nm']:.5f}, bending "
          f"{rec['bending_energy_pNnm']:.3f}, n = 2 amplitude {rec['mode2_amplitude']:.2e}, "
          f"t {time.perf_counter() - t0:.0f} s", flush=True)
r, th, load, tension, bending = (np.array(c) for c in zip(*rows))
quadratic = np.polyfit(r[-3:], th[-3:], 2)
roots = np.roots(quadratic).real
r_quad = float(roots[np.argmin(np.abs(roots - r[-1]))])
r_lin = float(r[-1] - th[-1] * (r[-1] - r[-2]) / (th[-1] - th[-2]))
at = {name: float(np.polyval(np.polyfit(r[-3:], values[-3:], 2), r_quad))
      for name, values in (("line load", load), ("tension", tension), ("bending", bending))}
print(f"critical radius by θ₂: {r_quad:.5f} nm (quadratic through the last three), {r_lin:.5f} nm (linear through "
      f"the last two; difference {abs(r_quad - r_lin):.5f} nm); there line load {at['line load']:.5f} pN/nm (round "
      f"path {twin.line_load(r_quad):.5f}), tension {at['tension']:.5f} pN/nm, bending {at['bending']:.3f} pN·nm",
      flush=True)
