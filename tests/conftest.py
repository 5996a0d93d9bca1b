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
