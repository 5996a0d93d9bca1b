"""The reduced stability tangent (Hess Π on the kernel of the mesh rows; solvers/stability.py
ReducedInertia) at saved states: its count and lowest normal mode, timed, next to the penalty
tangent's at each k_t.

    .venv/bin/python benchmarks/ale_stall/reduced.py states=states_rule.npz idx=0,9,17 kt=100,10000
"""
import time

import numpy as np

from save import build, args

data = np.load(args["states"])
reduced = build(float(args.get("k", 1.0)))
kts = [float(s) for s in args.get("kt", "").split(",") if s]


def show(model, label):
    t0 = time.perf_counter()
    inertia = model.stability()
    t1 = time.perf_counter()
    mode, shape = model.lowest_mode()
    t2 = time.perf_counter()
    print(f"   {label}: negative {inertia.negative} (stable {inertia.expected}), zero {inertia.zero}: "
          f"{inertia.verdict}; lowest θ {mode.value:.4e} pN/nm³, n = {shape['mode_number']}, normal fraction "
          f"{shape['normal_fraction']:.3f}, z̄ {shape['axial_centre_nm']:.1f} nm ({t1 - t0:.1f} s + {t2 - t1:.1f} s)",
          flush=True)


def load(model, i):
    model.w.x.array[:] = data["w"][i]
    model.N.x.array[:] = data["N"][i]
    model.collar.update(data["P"][i])
    model.target_radius = data["r"][i]
    model.accept()


for model in [reduced]:
    model.reference_ring_radius = 20.0
    model.set_control("radius")
penalty = None
if kts:
    args["tangent"] = "penalty"
    penalty = build(float(args.get("k", 1.0)))
    penalty.reference_ring_radius = 20.0
    penalty.set_control("radius")
for i in [int(s) for s in args["idx"].split(",")]:
    print(f"state {i}: collar radius {data['r'][i]:.3f} nm", flush=True)
    load(reduced, i)
    show(reduced, "reduced")
    if penalty is not None:
        load(penalty, i)
        for kt in kts:
            penalty.tangential_stiffness.value = kt
            show(penalty, f"penalty k_t = {kt:g}")
