"""Where the vertex elements lose their shape: the worst cells of the last saved state, with their
position and the aspect of their meridional to azimuthal extent (the 4√3·area/Σ|e|² quality of
solvers/shell3d.element_quality).

    .venv/bin/python benchmarks/ale_stall/quality.py states=states.npz idx=-1
"""
import numpy as np

from save import build, args
from constrict import compat
from solvers.shell3d import cell_qualities

data = np.load(args.get("states", "states.npz"))
model = build(float(args.get("k", 1.0)))
X = model.X0.x.array.reshape(-1, 3)
vertices = compat.cell_dofs(model.V_u)[:model.mesh.topology.index_map(2).size_local, :3]
for i in [int(s) for s in args.get("idx", "-1").split(",")]:
    x = X + data["w"][i].reshape(-1, 3)
    p = x[vertices]                                     # (cells, 3 vertices, xyz)
    q = cell_qualities(x, model.V_u)
    z = p[:, :, 2]
    r = np.hypot(p[:, :, 0], p[:, :, 1])
    theta = np.unwrap(np.arctan2(p[:, :, 1], p[:, :, 0]), axis=1)
    dz, darc = np.ptp(z, axis=1), np.ptp(theta, axis=1) * r.mean(axis=1)
    print(f"state {i} r={data['r'][i]:.3f}: quality min {q.min():.3f}, mean {q.mean():.3f}", flush=True)
    for c in np.argsort(q)[:int(args.get("cells", 6))]:
        print(f"   cell {c}: q {q[c]:.3f}, z {z[c].min():.2f}..{z[c].max():.2f}, r {r[c].mean():.2f}, "
              f"axial extent {dz[c]:.2f} nm, azimuthal extent {darc[c]:.2f} nm")
    for lo, hi in ((0, 20), (20, 40), (40, 46), (46, 54), (54, 60), (60, 80), (80, 100)):
        sel = (z.mean(axis=1) >= lo) & (z.mean(axis=1) < hi)
        print(f"   z in [{lo}, {hi}): quality min {q[sel].min():.3f} mean {q[sel].mean():.3f}, "
              f"mean axial/azimuthal extent {np.mean(dz[sel]) / np.mean(darc[sel]):.2f}")
