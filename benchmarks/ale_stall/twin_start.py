"""The ALE tube solved at one collar radius on a fresh conformal chart of the axisymmetric twin's own shape
there: the 3D discretisation error of a fresh mesh at that radius, with no path and no transfer behind it.

    .venv/bin/python benchmarks/ale_stall/twin_start.py R [factor=1] [around=48] [stab=1] [set:KEY=VALUE ...]

``factor`` scales the quick mesh's sizes (4 nm, 1 nm at the collar) and divides ``around`` (the least
number of elements around the neck): factor 1, 0.7, 0.5 is a refinement study of the fresh mesh at R.
Prints the line load against the twin's (err), the Newton iterations of the settle homotopy, dofs, the
least element quality, the pinch radius and the n = 1 amplitude; ``worst=K`` lists the K worst cells after the solve; ``log=1`` shows the solvers' log; ``stab=1`` adds the stability check (``stab=2``: under pressure control too; ``modes=K``: and the K eigenpairs nearest zero); ``scaled=1`` scales the config's sizes by
min(r/R0, 1) (R0 the unpinched radius): the element sizes of the first chart carried along by the conformal map.
"""
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from constrict.config import load_config  # noqa: E402
from solvers import remesh  # noqa: E402
from solvers.axisym_neck import solve_radius, trace_constriction  # noqa: E402
from studies import neck3d  # noqa: E402

radius = float(sys.argv[1])
args = dict(a.split("=", 1) for a in sys.argv[2:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[2:] if a.startswith("set:")]
factor = float(args.get("factor", 1.0))
if args.get("log"):
    import logging
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s", force=True)
around = int(round(int(args.get("around", 48)) / factor))
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="reservoir"', "control.stability=false",
                                        f"fem.mesh_size={4.0 * factor}", f"fem.collar_mesh_size={1.0 * factor}"]
                  + extra)
t0 = time.perf_counter()
setup = neck3d.axisym_setup(cfg)
curve = trace_constriction(setup, 0.98 * radius, points=80, tol=1e-8)
radii = np.array([s.collar_radius for s in curve.states])
state = solve_radius(setup, radius, guess=curve.states[int(np.argmin(np.abs(radii - radius)))], tol=1e-8)
unpinched = curve.states[0]
profile = remesh.state_profile(state)
s_ring = float(profile.arclength_at_height(cfg.collar.position))
size = neck3d._size_of_distance(cfg)


scaled = bool(int(args.get("scaled", 0)))


def size_at(q):
    h = size(np.abs(q - s_ring))
    if scaled:                           # the first chart's sizes carried by the conformal factor: h ∝ r
        h = h * np.minimum(profile.radius(q) / cfg.geometry.radius, 1.0)
    return h


first = neck3d.build_model(cfg)
model = remesh.model_on_profile(first, profile, s_ring, size_at, around)
del first
model.set_control("radius")
model.collar.update(state.pressure)
model.target_radius = radius
model.reference_ring_radius = unpinched.collar_radius
print(f"R={radius} factor={factor} around={around} scaled={scaled} dofs={model.num_dofs} modulus={math.log(profile.outer_chart_radius):.4f} "
      f"q0={model.element_quality()['min_element_quality']:.3f} built t={time.perf_counter() - t0:.1f}", flush=True)
from solvers.shell3d import cell_qualities  # noqa: E402
from constrict import compat  # noqa: E402
q_before = cell_qualities(model.X0.x.array.reshape(-1, 3), model.V_u)
result = remesh.settle(model, radius)
rec = model.record(10.0)
print(f"converged={result.converged} its={result.iterations} r={rec['collar_radius_nm']:.5f} "
      f"L={rec['line_load_pN_per_nm']:.6f} twin={state.line_load:.6f} err={rec['line_load_pN_per_nm'] / state.line_load - 1:+.4%} "
      f"q={rec['min_element_quality']:.3f} pinch={rec['pinch_radius_nm']:.4f} m1={rec['mode1_amplitude']:.1e} "
      f"t={time.perf_counter() - t0:.1f}", flush=True)
if args.get("worst"):                    # the worst cells after the solve: where, and how the nodes moved
    X0, u = model.X0.x.array.reshape(-1, 3), model.w.x.array.reshape(-1, 3)
    q_after = cell_qualities(X0 + u, model.V_u)
    corners = compat.cell_dofs(model.V_u)[:len(q_after), :3]
    centre = (X0 + u)[corners].mean(axis=1)
    n_hat = model.N.x.array.reshape(-1, 3)
    u_n = np.einsum("ij,ij->i", u, n_hat)
    u_t = np.linalg.norm(u - u_n[:, None] * n_hat, axis=1)
    rho = np.hypot(*model.V_u.tabulate_dof_coordinates()[corners, :2].mean(axis=1).T)
    print("worst cells: q before, q after, z, r (nm), chart rho, max |u_t|, max |u_n| at the corners (nm)")
    for c in np.argsort(q_after)[:int(args["worst"])]:
        print(f"  {q_before[c]:.3f} {q_after[c]:.3f} z={centre[c, 2]:.3f} r={np.hypot(*centre[c, :2]):.3f} "
              f"rho={rho[c]:.4f} ut={u_t[corners[c]].max():.3f} un={np.abs(u_n[corners[c]]).max():.4f}")
    print(f"all nodes: max |u_t| {u_t.max():.3f} nm, max |u_n| {np.abs(u_n).max():.4f} nm", flush=True)
if args.get("stab") and result.converged:  # stab=1: radius control; stab=2: and pressure control
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from report import print_modes, print_stability  # noqa: E402
    print_stability(model, ("radius", "pressure")[:int(args["stab"])])
    if args.get("modes"):
        model.set_control("pressure")
        model.stability()
        print_modes(model, int(args["modes"]))
if args.get("quad"):                     # the collar band's integral ∫φ(z − z_c) dA at several quadrature degrees
    import ufl
    from constrict import compat
    from solvers.newton import assemble_scalar
    from weakforms import helfrich as hf
    x = model.X0 + model.w
    kin = hf.kinematics(x)
    for q in (4, 6, 8, 12, 16):
        dxq = ufl.Measure("dx", domain=model.mesh, metadata={"quadrature_degree": q})
        band = assemble_scalar(compat.form(model.collar.density(x) * kin.area_density * dxq))
        work = assemble_scalar(compat.form(model.collar.energy(x, kin, dxq, pressure=1.0)))
        print(f"quadrature {q}: ∫φ dA = {band:.8f} nm², V_c = {work:.8f} nm³", flush=True)
