"""Shared fixtures: the repo root and a way to run the ``constrict`` command in a subprocess."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    # the package importable whether or not it is installed (e.g. /usr/bin/python3 -m pytest)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.pop("PYTHONSTARTUP", None)
    return env


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def constrict_cmd():
    """``constrict_cmd(*args, cwd=...)`` → CompletedProcess of ``python -m constrict.cli ARGS``."""

    def run(*args: str, cwd: Path | str | None = None, timeout: float = 600):
        return subprocess.run([sys.executable, "-m", "constrict.cli", *map(str, args)], cwd=cwd,
                              env=_env(), capture_output=True, text=True, timeout=timeout)

    return run


def mpirun_prefix(n: int) -> list[str]:
    """``mpirun -n N`` with what this machine needs: --oversubscribe (2 cores, maybe fewer
    slots) and --allow-run-as-root when root (CI runs as root)."""
    import shutil

    exe = shutil.which("mpirun") or shutil.which("mpiexec")
    if exe is None:
        pytest.fail("mpirun not found: scripts/setup.sh installs openmpi-bin with dolfinx")
    cmd = [exe, "-n", str(n), "--oversubscribe"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


@pytest.fixture(scope="session")
def run_constrict():
    """``run_constrict(args, outdir, nprocs=1, env=None)`` → CompletedProcess of ``constrict run``
    (under ``mpirun -n nprocs`` when nprocs > 1), in the repo's environment."""

    def run(args, outdir, nprocs: int = 1, env: dict | None = None, timeout: float = 900):
        cmd = [sys.executable, "-m", "constrict.cli", "run", *map(str, args), "--outdir", str(outdir), "-q"]
        if nprocs > 1:
            cmd = mpirun_prefix(nprocs) + cmd
        full_env = {**_env(), **(env or {})}
        return subprocess.run(cmd, env=full_env, capture_output=True, text=True, timeout=timeout)

    return run


def neck3d_study(run_constrict, outdir: Path, config: str, timeout: float = 1800):
    """Run the 3D neck config ``config`` into ``outdir`` (one process) and read what it wrote: (summary.json,
    the rows of series_3d.csv, the rows of series_axisym.csv) as dicts of strings."""
    import csv
    import json

    res = run_constrict([config], outdir, timeout=timeout)
    assert res.returncode == 0, res.stderr[-3000:]

    def rows(name):
        with open(outdir / name, newline="") as fh:
            return list(csv.DictReader(fh))
    return json.loads((outdir / "summary.json").read_text()), rows("series_3d.csv"), rows("series_axisym.csv")
