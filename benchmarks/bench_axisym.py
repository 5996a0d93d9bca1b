"""Benchmark of the axisymmetric force–height trace (solvers/axisym.py, issue #2 §7).

Target (issue #2 §7): the axisymmetric force–height curve (≥ 200 points)
under 10 s on the shared 2-core machine.  For each case and tolerance the
whole ``trace_force_height(setup, height_max, points=200, tol=tol)`` call
(coarse length-measuring pass + fine pass + exact end point) is timed
REPEATS times, the runs of one case interleaved so that changing load from
other jobs hits them alike (wall and CPU time of this process; median and
minimum wall time and median CPU time are reported).  Accuracy: every traced state with h > 0 is
re-solved by displacement control at the *same* height with tol = 1e-10
(``solve_height(setup, h, guess=..., tol=1e-10)``, the guess being the
previous reference state), and the table gives
max_i |F_i − F_ref(h_i)| / |F_ref(h_i)|.

Rows marked ``HEAD`` run the committed version of solvers/axisym.py and
solvers/continuation.py (``git show HEAD:...``, loaded as a separate
package), i.e. the code before the speed-up, with the same measurement.

Writes benchmarks/axisym.md (and prints it)::

    .venv/bin/python benchmarks/bench_axisym.py            # full table
    .venv/bin/python benchmarks/bench_axisym.py --quick    # 1 repeat, reference on every 10th state
    .venv/bin/python benchmarks/bench_axisym.py --note "..."   # add a note line to the .md

Run it alone on the shared machine; the load average and the other busy
processes seen at start and end are written into the .md.
"""
from __future__ import annotations

import importlib
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
import scipy  # noqa: E402

from solvers import axisym  # noqa: E402

CASES = {
    "study (κ=20, σ=0.1, R_p=20 nm, to 10 nm)": (dict(kappa=20.0, sigma=0.1, patch_radius=20.0), 10.0),
    "κ=40, σ=0.05, R_p=40 nm, to 20 nm": (dict(kappa=40.0, sigma=0.05, patch_radius=40.0), 20.0),
}
TOLS = (1e-8, 1e-7, 1e-6)       # 1e-8 is trace_force_height's default
HEAD_TOLS = (1e-8,)
REFERENCE_TOL = 1e-10
POINTS = 200
REPEATS = 5


def _head_module():
    """solvers/axisym.py as committed at HEAD (before the speed-up), or None without git."""
    tmp = Path(tempfile.mkdtemp(prefix="axisym_head_"))
    pkg = tmp / "axisym_head"
    pkg.mkdir()
    try:
        for name in ("axisym.py", "continuation.py"):
            text = subprocess.run(["git", "show", f"HEAD:solvers/{name}"], cwd=ROOT, check=True,
                                  capture_output=True, text=True).stdout
            (pkg / name).write_text(text)
    except (OSError, subprocess.CalledProcessError):
        return None
    (pkg / "__init__.py").write_text("")
    sys.path.insert(0, str(tmp))
    return importlib.import_module("axisym_head.axisym")


def _busy() -> str:
    """Load average and the processes using > 20 % CPU (other than this one)."""
    load = os.getloadavg()
    try:
        out = subprocess.run(["ps", "-eo", "pid,pcpu,etime,args", "--sort=-pcpu"], capture_output=True,
                             text=True, check=True).stdout.splitlines()[1:]
    except (OSError, subprocess.CalledProcessError):
        out = []
    rows = []
    for line in out:
        parts = line.split(None, 3)
        if len(parts) == 4 and float(parts[1]) > 20.0 and int(parts[0]) != os.getpid():
            rows.append(f"pid {parts[0]} ({parts[1]} % CPU averaged over its life, running {parts[2]}): "
                        f"`{parts[3][:90]}`")
    return f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; " + (
        "; ".join(rows) if rows else "no other process above 20 % CPU")


def _time_once(module, kwargs, height, tol):
    setup = module.PullingSetup(**kwargs)
    w0, c0 = time.perf_counter(), time.process_time()
    states = module.trace_force_height(setup, height, points=POINTS, tol=tol)
    return time.perf_counter() - w0, time.process_time() - c0, states


def _errors(kwargs, states, every):
    """Max relative force error of the traced states against tol-1e-10 solves at the same heights."""
    ref_setup = axisym.PullingSetup(**kwargs)
    errors, ref = [], None
    for k, state in enumerate(states):
        if state.height <= 0 or k % every:
            continue
        # guess: the previous reference (already on a fine mesh; the curve is single-valued in h),
        # else the traced state itself (its internal solution has the same fields in HEAD)
        guess = ref if ref is not None else state
        ref = axisym.solve_height(ref_setup, state.height, guess=guess, tol=REFERENCE_TOL)
        errors.append(abs(state.force / ref.force - 1.0))
    return max(errors), len(errors)


def _measure_case(runs, kwargs, height, repeats, every):
    """Time every run ``repeats`` times, interleaved (so that varying load hits all alike)."""
    walls = {key: [] for key in runs}
    cpus = {key: [] for key in runs}
    last = {}
    for _ in range(repeats):
        for key, (module, tol) in runs.items():
            wall, cpu, states = _time_once(module, kwargs, height, tol)
            walls[key].append(wall)
            cpus[key].append(cpu)
            last[key] = states
    out = {}
    for key in runs:
        err, checked = _errors(kwargs, last[key], every)
        out[key] = dict(states=len(last[key]), wall_med=float(np.median(walls[key])),
                        wall_min=min(walls[key]), cpu_med=float(np.median(cpus[key])), err=err,
                        checked=checked, nodes=max(st.s.size for st in last[key]))
    return out


def main(argv):
    quick = "--quick" in argv
    note = argv[argv.index("--note") + 1] if "--note" in argv else ""
    repeats, every = (1, 10) if quick else (REPEATS, 1)
    head = _head_module()
    busy_start = _busy()
    rows = []
    for name, (kwargs, height) in CASES.items():
        runs = {}
        if head is not None:
            runs.update({("HEAD", tol): (head, tol) for tol in HEAD_TOLS})
        runs.update({("current", tol): (axisym, tol) for tol in TOLS})
        for (label, tol), r in _measure_case(runs, kwargs, height, repeats, every).items():
            rows.append((name, label, tol, r))
            print(f"{name} | {label} | tol {tol:g} | {r}", file=sys.stderr, flush=True)
    busy_end = _busy()
    cmd = ".venv/bin/python benchmarks/bench_axisym.py" + (" --quick" if quick else "") + (" --note \"...\"" if note else "")
    lines = [
        "# Axisymmetric force–height trace: wall time and force accuracy",
        "",
        f"Command: `{cmd}` (writes this file).",
        "",
        f"Machine: shared 2-core VM, {platform.platform()}, python {platform.python_version()}, "
        f"numpy {np.__version__}, scipy {scipy.__version__}.  Target (issue #2 §7): ≥ 200 points "
        "under 10 s.",
        "",
        f"Timed call: `trace_force_height(PullingSetup(κ, σ, R_p), h_max, points={POINTS}, tol=tol)` "
        "(hole 0.2 nm, traction edge; coarse pass + fine pass + end point), "
        f"{repeats} repeat(s), the rows of a case interleaved: median and min wall time, median CPU "
        "time of this process (min wall is the least disturbed by other load). "
        f"Force error: max over the traced states with h > 0 ({'every 10th' if every > 1 else 'all'}) "
        f"of |F − F_ref|/F_ref, F_ref = `solve_height(setup, h, tol={REFERENCE_TOL:g})` at the same h. "
        "`HEAD` = the committed solver before the speed-up (loaded from `git show HEAD:`).",
        "",
        f"Other load at start: {busy_start}.",
        "",
        f"Other load at end: {busy_end}.",
        "",
        "| case | code | tol | states | wall median (s) | wall min (s) | CPU median (s) | max nodes "
        "| max rel. force error vs tol 1e-10 | states checked |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, label, tol, r in rows:
        lines.append(f"| {name} | {label} | {tol:g} | {r['states']} | {r['wall_med']:.2f} | "
                     f"{r['wall_min']:.2f} | {r['cpu_med']:.2f} | {r['nodes']} | {r['err']:.1e} | "
                     f"{r['checked']} |")
    for name in CASES:
        by = {(label, tol): r for n, label, tol, r in rows if n == name}
        if ("HEAD", 1e-8) in by and ("current", 1e-8) in by:
            old, new = by[("HEAD", 1e-8)], by[("current", 1e-8)]
            lines.append("")
            lines.append(f"Speed-up at tol 1e-8, {name}: min wall {old['wall_min'] / new['wall_min']:.2f}×, "
                         f"median wall {old['wall_med'] / new['wall_med']:.2f}×, "
                         f"CPU {old['cpu_med'] / new['cpu_med']:.2f}× (force error {old['err']:.1e} → "
                         f"{new['err']:.1e}).")
    if note:
        lines += ["", f"Note: {note}"]
    text = "\n".join(lines) + "\n"
    out = ROOT / "benchmarks" / "axisym.md"
    out.write_text(text)
    print(text)


if __name__ == "__main__":
    main(sys.argv[1:])
