"""The buckled branch of the fixed-area ALE tube past its critical point, found by an amplitude sweep.

    .venv/bin/python benchmarks/ale_stall/branch.py [length=40] [radius=19.0] [da=0.1] [amax=3]
        [end=17] [step=0.125] [set:KEY=VALUE ...]

The quick tube (ALE, normal collar, ``geometry.tension = "area"``) of length ``length`` nm, radius control
to about ``radius`` (whole steps of 0.25 nm; past the critical point: benchmarks/ale_stall/critical.py), φ the lowest mode there (scaled
to a largest normal displacement of 1 nm). At that collar radius, the amplitude a of φ in the displacement
is prescribed, a = 0, da, 2da, ... (u = u₀ + aφ + w), its unknown a force μ Mφ along the mode (M the
reference mass: a load of n = 2 shape, which an axisymmetric pressure lacks; a nodal term of the Newton
solver), next to the collar pressure (the radius's unknown) and Λ (the area's): three borders. μ(a) = 0 is
an equilibrium: where μ changes sign the sweep stops, and the state at the smaller |μ| is solved again
without the push (plain radius control) to land on the branch. Then radius control along it to ``end``:
per state the line load against the round path's (the axisymmetric twin at the same collar radius), the
ring's min/max radius and n = 2 amplitude, the verdict with the radius held. One line per state.

Status (2026-12-17): it does not work, and benchmarks/ale_stall/relax_branch.py (viscous relaxation,
solvers/relaxation.py) replaces it. Its first amplitude step fails at 19.0 nm ("linear solve failed
(-11)": MUMPS INFOG(1) = −9, and −10 with ICNTL(14) = 1000) because the first bordered update is
enormous (‖F‖ 3 → 1.5e10): the bordered solves' J⁻¹G peak at 5e2 nm of *tangential* motion at one node
10 nm from the collar, 30× their normal part, a near-null mode of the harmonic mesh equation's Jacobian
(benchmarks/ale3d.md, "The buckled branch"). Kept as the record of that attempt, not as a result.
"""
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import numpy as np
import ufl
import dolfinx.fem as fem
import dolfinx.fem.petsc as fem_petsc
from mpi4py import MPI
from petsc4py import PETSc

from constrict import compat
from constrict.config import load_config
from solvers.continuation import ContinuationError, StepRules, natural_parameter
from solvers.newton import Border, BorderedNewton
from studies import neck3d
from report import describe_state

args = dict(a.split("=", 1) for a in sys.argv[1:] if not a.startswith("set:"))
extra = [a[4:] for a in sys.argv[1:] if a.startswith("set:")]
length, radius = float(args.get("length", 40)), float(args.get("radius", 19.0))
da, amax = float(args.get("da", 0.1)), float(args.get("amax", 3.0))
end, step = float(args.get("end", 17.0)), float(args.get("step", 0.125))
cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"', 'geometry.tension="area"',
                                        f"geometry.tube_length={length}", f"collar.position={length / 2}",
                                        "control.stability=false"] + extra)
t0 = time.perf_counter()
twin = neck3d.AxisymTwin.traced(cfg, max(end - 1.0, 1.0))
model = neck3d.build_model(cfg)
assert model.solve_at(0.0).converged
model.accept()
model.set_control("radius")
start = model.ring_radius()
radius = start - round((start - radius) / 0.25) * 0.25      # whole steps of 0.25 nm: no tiny last step, which near
for _ in natural_parameter(model, start, radius, StepRules(0.25, 1e-3, 0.25)):   # the critical point fails
    pass
comm = model.comm


def describe(label: str):
    out = describe_state(model, twin, label, t0)
    return out["mode"], out["shape"]


mode, _ = describe("round")
owned = mode.vector.getLocalSize()
phi = mode.vector.array_r.copy()
phi[model.fixed_dofs[model.fixed_dofs < owned]] = 0.0
normal = np.abs(np.sum(phi.reshape(-1, 3) * model.N.x.array.reshape(-1, 3)[: owned // 3], axis=1))
phi /= comm.allreduce(float(normal.max()), op=MPI.MAX)
phiphi = comm.allreduce(float(phi @ phi), op=MPI.SUM)
base = model.w.x.array[:owned].copy()

# the push μ Mφ: a nodal term of the Newton residual (constant in u), its load form ∂F/∂μ = Mφ
phi_f = fem.Function(model.V_u)
phi_f.x.array[:owned] = phi
phi_f.x.scatter_forward()
v = ufl.TestFunction(model.V_u)
push_form = compat.form(ufl.inner(phi_f, v) * ufl.dx(domain=model.mesh))
push = fem_petsc.assemble_vector(push_form)
push.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
push.array[model.fixed_dofs[model.fixed_dofs < owned]] = 0.0
mu = fem.Constant(model.mesh, PETSc.ScalarType(0.0))


class Push:
    def add_residual(self, b):
        b.axpy(float(mu.value), push)

    def add_jacobian(self, A):
        """Constant in u: nothing."""


target = {"a": 0.0}
gradient = mode.vector.duplicate()
gradient.array[:] = phi / phiphi


def amplitude():
    value = comm.allreduce(float((model.w.x.array[:owned] - base) @ phi), op=MPI.SUM) / phiphi
    return value - target["a"], gradient


push_term = Push()
model.newton.nodal = tuple(model.newton.nodal) + (push_term,)
solver = BorderedNewton(model.newton, model.borders() + [Border(mu, push_form, amplitude, 1e-9, name="amplitude")],
                        model.fixed_dofs)
model.target_radius = model.ring_radius()
a, previous = 0.0, None
while a < amax - 1e-12:
    snapshot, mu_before = model.save(), float(mu.value)
    model.accept()
    model.w.x.array[:owned] += da * phi
    model.w.x.scatter_forward()
    target["a"] = a + da
    result = solver.solve()
    if not result.converged:
        print(f"amplitude {a + da:.3f} nm: {result.failure}", flush=True)
        model.restore(snapshot)
        mu.value = mu_before
        sys.exit("the amplitude sweep failed before μ changed sign")
    a += da
    rec = model.record(neck3d.NECK_WINDOW)
    print(f"amplitude {a:.3f} nm: μ {float(mu.value):+.4e} pN/nm², pressure {rec['pressure_pN_per_nm2']:.5f} pN/nm², "
          f"tension {rec['tension_pN_per_nm']:.4f}, ring {rec['ring_min_radius_nm']:.4f}–{rec['ring_max_radius_nm']:.4f} "
          f"nm ({result.iterations} its)", flush=True)
    if previous is not None and np.sign(float(mu.value)) != np.sign(previous[1]):
        if abs(float(mu.value)) > abs(previous[1]):
            model.restore(previous[0])
        break
    previous = (model.save(), float(mu.value))
else:
    sys.exit("μ kept its sign: no buckled equilibrium up to the largest amplitude")

# drop the push: plain radius control from the state nearest μ = 0
model.newton.nodal = tuple(t for t in model.newton.nodal if t is not push_term)
mu.value = 0.0
result = model.solve_at(model.target_radius)
print(f"without the push at {model.target_radius:.5f} nm: converged {result.converged} ({result.iterations} its)",
      flush=True)
if not result.converged:
    sys.exit(1)
model.accept()
describe("buckled")
try:
    for st in natural_parameter(model, model.target_radius, end, StepRules(step, 1e-3, step)):
        describe("buckled step")
except ContinuationError as exc:
    print(f"the branch stopped: {exc}", flush=True)
