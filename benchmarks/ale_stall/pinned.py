"""Where the tangential indefiniteness lives: the inertia of Hess Π (no penalty) with a nodal
tangential penalty k_node (I − N̂N̂ᵀ) on the vertex nodes only, the mid-edge nodes only, or all
P2 nodes, at saved states (serial; radius border's sign in brackets).

    .venv/bin/python benchmarks/ale_stall/pinned.py states=states.npz idx=0,9,13 kn=10,1000
"""
import numpy as np
from petsc4py import PETSc
import dolfinx.fem.petsc as fp
from save import build, args
from constrict import compat
from solvers.stability import _default_options
from solvers.newton import projected_options
data = np.load(args.get("states", "states.npz"))
model = build(1.0)
model.reference_ring_radius = 20.0; model.set_control("radius")
H = compat.form(model._hessian)
V = model.V_u
ncell = model.mesh.topology.index_map(2).size_local
cd = compat.cell_dofs(V)[:ncell]
vertex = np.unique(cd[:, :3]); mid = np.unique(cd[:, 3:])
fixed = set(model.fixed_dofs.tolist())
print("vertex nodes", len(vertex), "mid nodes", len(mid))
ksp = PETSc.KSP().create(); ksp.setOptionsPrefix("vt_")
opts = _default_options(False)
for i in [int(s) for s in args.get("idx", "9,13").split(",")]:
    model.w.x.array[:] = data["w"][i]; model.N.x.array[:] = data["N"][i]; model.collar.update(data["P"][i])
    model.target_radius = data["r"][i]; model.accept()
    N = model.N.x.array.reshape(-1, 3)
    g = model._radius_constraint()[1]
    for which, nodes in (("none", []), ("vertices", vertex), ("mid-edge", mid), ("all", np.concatenate([vertex, mid]))):
        for kn in [float(s) for s in args.get("kn", "10,1000").split(",")] if which != "none" else [0.0]:
            A = fp.assemble_matrix(H, model.bcs); A.assemble()
            A.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, False)
            for n in nodes:
                rows = [3 * n, 3 * n + 1, 3 * n + 2]
                if any(r in fixed for r in rows):
                    continue
                P = kn * (np.eye(3) - np.outer(N[n], N[n]))
                A.setValues(rows, rows, P.ravel(), addv=PETSc.InsertMode.ADD_VALUES)
            A.assemble(); A.setOption(PETSc.Mat.Option.SYMMETRIC, True)
            with projected_options("vt_", opts):
                ksp.setFromOptions(); ksp.setOperators(A); ksp.setUp()
            neg, zero, pos = ksp.getPC().getFactorMatrix().getInertia()
            sol = g.duplicate(); ksp.solve(g, sol); schur = -g.dot(sol)
            print(f"state {i} r={data['r'][i]:.3f}: penalty on {which:9s} k_node={kn:g}: negative {neg} (+border {'-' if schur < 0 else '+'}) zero {zero}", flush=True)
            A.destroy()
