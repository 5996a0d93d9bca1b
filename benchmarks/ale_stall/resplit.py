"""The residual a converged state has once N̂ is moved to its own normal (what the next step starts
from), split into its physics and mesh parts, and where it is largest.

    .venv/bin/python benchmarks/ale_stall/resplit.py states=states.npz idx=0,9,-1
"""
import numpy as np
from save import build, args
from petsc4py import PETSc
from constrict import compat
import dolfinx.fem.petsc as fp
data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
nt = model.newton
def parts():
    b1 = fp.assemble_vector(model.residual_form); b1.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    b2 = fp.assemble_vector(model.mesh_forms[0]); b2.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)
    for b in (b1, b2):
        fp.set_bc(b, model.bcs, compat.petsc_vec(model.w), 0.0)
    return b1.array.copy(), b2.array.copy()
X = model.X0.x.array.reshape(-1, 3)
for i in [int(s) for s in args.get("idx", "0,-1").split(",")]:
    model.w.x.array[:] = data["w"][i]; model.N.x.array[:] = data["N"][i]; model.collar.update(data["P"][i])
    p, m = parts()
    Nold = model.N.x.array.copy()
    model.accept()
    p2, m2 = parts()
    dN = np.linalg.norm((model.N.x.array - Nold).reshape(-1, 3), axis=1)
    x = X + data["w"][i].reshape(-1, 3)
    tot = np.linalg.norm((p2 + m2).reshape(-1, 3), axis=1)
    j = np.argsort(tot)[-5:]
    print(f"state {i} r={data['r'][i]:.3f}: before |phys+mesh|={np.linalg.norm(p+m):.2e}; after resplit |phys|={np.linalg.norm(p2):.2e} "
          f"|mesh|={np.linalg.norm(m2):.2e} |sum|={np.linalg.norm(p2+m2):.2e}; max|dN|={dN.max():.2e} at z={x[np.argmax(dN),2]:.1f} r={np.hypot(*x[np.argmax(dN),:2]):.2f}", flush=True)
    print("   largest residual nodes: z=", np.round(x[j, 2], 1), "r=", np.round(np.hypot(x[j, 0], x[j, 1]), 2), "|R|=", tot[j])
