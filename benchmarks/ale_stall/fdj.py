"""Finite-difference check of the ALE Newton Jacobian at saved states: ‖(F(x+εd) − F(x))/ε − J d‖/‖J d‖
for a random d and ε = 1e-3 … 1e-6 (an exact Jacobian gives an error ∝ ε).

    .venv/bin/python benchmarks/ale_stall/fdj.py states=states.npz idx=0,-1
"""
import numpy as np
from save import build, args
from constrict import compat
data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
nt = model.newton
rng = np.random.default_rng(1)
for i in [int(s) for s in args.get("idx", "0,-1").split(",")]:
    model.w.x.array[:] = data["w"][i]; model.N.x.array[:] = data["N"][i]; model.collar.update(data["P"][i])
    x = compat.petsc_vec(model.w).copy()
    F0 = nt.vector.duplicate(); nt._assemble_residual(nt.snes, x, F0)
    nt._assemble_jacobian(nt.snes, x, nt.matrix, nt.matrix)
    d = x.duplicate(); d.array[:] = rng.standard_normal(d.getLocalSize())
    fixed = model.fixed_dofs
    d.array[fixed[fixed < d.getLocalSize()]] = 0.0      # the Dirichlet dofs stay
    Jd = x.duplicate(); nt.matrix.mult(d, Jd)
    out = []
    for e in (1e-3, 1e-4, 1e-5, 1e-6):
        x2 = x.copy(); x2.axpy(e, d); F1 = F0.duplicate(); nt._assemble_residual(nt.snes, x2, F1)
        F1.axpy(-1, F0); F1.scale(1 / e); F1.axpy(-1, Jd)
        out.append(f"{e:g}:{F1.norm()/Jd.norm():.2e}")
    print(f"state {i} r={data['r'][i]:.3f} |F0|={F0.norm():.2e} |Jd|={Jd.norm():.2e} FD rel err", " ".join(out), flush=True)
    nt._sync(x)
