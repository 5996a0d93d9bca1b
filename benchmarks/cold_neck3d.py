"""Cold-JIT cost of a 3D neck model, stage by stage and form by form (issue #7 item 9, issue #8 item 7).

Run with an empty JIT cache (FFCx/dolfinx cache under ``$HOME/.cache/fenics``):

    HOME=$(mktemp -d) .venv/bin/python benchmarks/cold_neck3d.py [config [SECTION.KEY=VALUE ...]]

(e.g. ``neck3d_buckling_quick fem.jacobian_blocks=9``: the overrides as ``constrict run --set``)
prints the wall time of: the model build (residual, Jacobian, load and
scalar forms compiled), the first solve at zero load, the first stability
check (its Hessian compiled) and the first lowest mode (the mass and mode
forms); then every form that took more than a second to compile, by the
line of the project that asked for it (the blocks of a split form add up
under their one line). Run it alone on the machine.
"""
from __future__ import annotations

import collections
import sys
import time
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from constrict import compat  # noqa: E402
from constrict.config import load_config  # noqa: E402
from studies import neck3d  # noqa: E402

HERE = ("constrict/compat.py", "solvers/split_forms.py")


def timed_forms():
    """Patch ``compat.form`` to time every compile; returns {caller line: [seconds, count]}."""
    original, costs = compat.form, collections.defaultdict(lambda: [0.0, 0])

    def timed(expression, optimize=True):
        start = time.perf_counter()
        try:
            return original(expression, optimize)
        finally:
            frame = next(f for f in reversed(traceback.extract_stack()[:-1])
                         if not f.filename.endswith(HERE))
            where = f"{Path(frame.filename).parent.name}/{Path(frame.filename).name}:{frame.lineno}"
            cost = costs[f"{where} `{(frame.line or '').strip()[:90]}`"]
            cost[0] += time.perf_counter() - start
            cost[1] += 1

    compat.form = timed
    return costs


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    cfg = load_config(argv[0] if argv else "neck3d_tube_quick", argv[1:])
    costs = timed_forms()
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
    total = sum(c[0] for c in costs.values())
    print(f"compiling: {total:.1f} s in {sum(c[1] for c in costs.values())} forms")
    for where, (seconds, count) in sorted(costs.items(), key=lambda kv: -kv[1][0]):
        if seconds > 1.0:
            print(f"  {seconds:7.1f} s  {count:2d} form{'s' if count > 1 else ' '}  {where}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
