"""Cold-JIT cost of a 3D neck model, stage by stage (issue #7 item 9, issue #8 item 7).

Run with an empty JIT cache (FFCx/dolfinx cache under ``$HOME/.cache/fenics``):

    HOME=$(mktemp -d) .venv/bin/python benchmarks/cold_neck3d.py [config [SECTION.KEY=VALUE ...]]

(e.g. ``neck3d_buckling_quick fem.jacobian_blocks=9``: the overrides as ``constrict run --set``)

prints the wall time of: the model build (residual, Jacobian, load and
scalar forms compiled), the first solve at zero load, the first stability
check (its cell-integral correction compiled) and the first lowest mode (the
mass and mode forms). Run it alone on the machine.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict.config import load_config  # noqa: E402
from studies import neck3d  # noqa: E402


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    cfg = load_config(argv[0] if argv else "neck3d_tube_quick", argv[1:])
    t0 = time.perf_counter()
    model = neck3d.build_model(cfg)
    t1 = time.perf_counter()
    model.solve_at(0.0)
    t2 = time.perf_counter()
    model.stability()
    t3 = time.perf_counter()
    model.lowest_mode()
    t4 = time.perf_counter()
    print(f"{model.num_dofs} dofs: build {t1 - t0:.1f} s, first solve {t2 - t1:.1f} s, "
          f"first stability {t3 - t2:.1f} s, first lowest mode {t4 - t3:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
