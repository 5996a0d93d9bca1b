"""The eigenvalues nearest zero of the ALE Newton Jacobian (pressure control, N̂ of the step) at
saved states, with the normal fraction nf of each eigenvector (SLEPc shift-invert, MUMPS).

    .venv/bin/python benchmarks/ale_stall/eig.py states=states.npz idx=0,5,9,-1
"""
import numpy as np
from save import build, args
from slepc4py import SLEPc
from constrict import compat
data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
nt = model.newton
idx = [int(i) for i in args.get("idx", "0,-1").split(",")]
for i in idx:
    model.w.x.array[:] = data["w"][i]; model.N.x.array[:] = data["N"][i]; model.collar.update(data["P"][i])
    x = compat.petsc_vec(model.w)
    nt._assemble_jacobian(nt.snes, x, nt.matrix, nt.matrix)
    A = nt.matrix
    eps = SLEPc.EPS().create()
    eps.setOperators(A)
    eps.setProblemType(SLEPc.EPS.ProblemType.NHEP)
    eps.setDimensions(6)
    eps.setTarget(0.0)
    eps.setWhichEigenpairs(SLEPc.EPS.Which.TARGET_MAGNITUDE)
    st = eps.getST(); st.setType("sinvert")
    ksp = st.getKSP(); ksp.setType("preonly"); pc = ksp.getPC(); pc.setType("lu"); pc.setFactorSolverType("mumps")
    eps.setTolerances(1e-8, 200)
    eps.solve()
    vals = []
    for j in range(eps.getConverged()):
        vr = A.createVecRight(); lam = eps.getEigenpair(j, vr)
        v = vr.array.reshape(-1, 3)
        Nn = model.N.x.array.reshape(-1, 3)
        vn = np.sum(v * Nn, axis=1)
        frac = float(np.sum(vn**2) / np.sum(v**2))
        vals.append((lam, frac))
    print(f"state {i} r={data['r'][i]:.3f}:", " ".join(f"{l.real:.4e}{l.imag:+.1e}j(nf={f:.2f})" for l, f in vals), flush=True)
