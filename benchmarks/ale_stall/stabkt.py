"""Stability count (negative pivots, radius border) and lowest normal mode against the tangential
penalty k_t at saved states; optionally the six softest SLEPc pairs at one k_t.

    .venv/bin/python benchmarks/ale_stall/stabkt.py states=states_k100.npz k=100 idx=16,20,24 \
        kt=100,1000,10000 slepc=10000
"""
import numpy as np
from save import build, args
data = np.load(args["states"])
model = build(float(args.get("k", 1.0)))
model.reference_ring_radius = 20.0
model.set_control("radius")
for i in [int(s) for s in args["idx"].split(",")]:
    model.w.x.array[:] = data["w"][i]; model.N.x.array[:] = data["N"][i]; model.collar.update(data["P"][i])
    model.target_radius = data["r"][i]; model.accept()
    for kt in [float(s) for s in args.get("kt", "100,1000,10000").split(",")]:
        model.tangential_stiffness.value = kt
        inert = model.stability()
        mode, shape = model.lowest_mode()
        sh = {k: (round(v, 3) if isinstance(v, float) else v) for k, v in shape.items() if not k.startswith("mode") or k in ("mode_n",)}
        print(f"state {i} r={data['r'][i]:.3f} k_t={kt:g}: neg={inert.negative} (expected {inert.expected}); lowest theta={mode.value:.4e} {sh}", flush=True)
    if args.get("slepc"):
        model.tangential_stiffness.value = float(args["slepc"]); model.stability()
        for m in model.softest_modes(6):
            print("   ", {k: (round(v, 4) if isinstance(v, float) else v) for k, v in m.items() if k in ("theta", "n", "dominant_n", "normal_fraction", "z_centre", "axial_centre_nm")})
