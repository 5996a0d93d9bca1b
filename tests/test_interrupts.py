"""SIGINT and SIGTERM stop a real run cleanly: status "interrupted", rows and figures kept, exit 130 / 143.

Two cheap axisymmetric runs (force control, many points, so they are still
running when signalled) start at the same moment in the same directory: they
must also get two different run directories.
"""
from __future__ import annotations

import csv
import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import _env

#: force control writes a row per point as it goes; 20000 points take minutes, so the run is running when signalled
LONG_AXISYM = ["run", "quick", "--set", 'study.models=["axisym"]', "--set", "loading.control=force",
               "--set", "axisym.points=20000", "-q"]
SIGNAL_TO_EXIT_S = 5.0   # "within a few seconds" (measured ~1 s: the figures are drawn after the signal)


def _metadata(run_dir: Path) -> dict:
    try:
        return json.loads((run_dir / "metadata.json").read_text())
    except (OSError, ValueError):  # not written yet (or being replaced)
        return {}


def _data_rows(path: Path) -> int:
    try:
        return max(0, len(path.read_text().splitlines()) - 1)
    except OSError:
        return 0


def _wait_running(cwd: Path, procs: list[subprocess.Popen], timeout: float = 60.0) -> dict[int, Path]:
    """pid → run directory, once every run says "running" and has data rows in series_axisym.csv."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for p in procs:
            if p.poll() is not None:
                raise AssertionError(f"run exited early with {p.returncode}: {p.stderr.read()}")
        found = {}
        for run_dir in (cwd / "runs").glob("quick-*") if (cwd / "runs").is_dir() else ():
            meta = _metadata(run_dir)
            if meta.get("status") == "running" and _data_rows(run_dir / "series_axisym.csv") >= 3:
                found[meta["pid"]] = run_dir
        if set(found) == {p.pid for p in procs}:
            return found
        time.sleep(0.2)
    raise AssertionError(f"runs not running with data after {timeout} s")


def test_sigint_and_sigterm_record_an_interrupted_run(tmp_path):
    pytest.importorskip("solvers.axisym")
    cmd = [sys.executable, "-m", "constrict.cli", *LONG_AXISYM]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    try:
        dirs = _wait_running(tmp_path, procs)
        # started together, each has its own run directory
        assert len(set(dirs.values())) == 2
        assert len(list((tmp_path / "runs").iterdir())) == 2
        sent = {}
        for p, sig in zip(procs, (signal.SIGINT, signal.SIGTERM)):
            p.send_signal(sig)
            sent[p.pid] = (sig, time.monotonic())
        for p in procs:
            sig, t0 = sent[p.pid]
            out, err = p.communicate(timeout=30)
            elapsed = time.monotonic() - t0
            run_dir = dirs[p.pid]
            assert p.returncode == 128 + sig, (p.returncode, err)
            assert elapsed < SIGNAL_TO_EXIT_S, f"{sig.name}: exited {elapsed:.1f} s after the signal"
            assert "Traceback" not in err, err
            assert f"interrupted by {sig.name}" in err
            assert f"run directory: {run_dir}".replace(str(tmp_path) + "/", "") in out

            meta = _metadata(run_dir)
            assert meta["status"] == "interrupted"
            assert meta["error"] == f"interrupted by {sig.name}" and meta["signal"] == sig.name
            assert meta["end_time"] and meta["wall_time_s"] > 0

            with open(run_dir / "series_axisym.csv", newline="") as fh:
                table = list(csv.reader(fh))
            header, body = table[0], table[1:]
            assert header[:2] == ["height_nm", "force_pN"] and len(body) >= 3
            for row in body:  # every row complete: all columns, all numbers
                assert len(row) == len(header), row
                assert all(isinstance(float(v), float) for v in row)
            forces = [float(r[1]) for r in body]
            assert forces == sorted(forces) and math.isclose(forces[0], 12.0 / 20000)

            assert (run_dir / "profile_axisym.csv").stat().st_size > 0
            assert sorted(q.name for q in (run_dir / "figures").glob("*.png")) == [
                "energies.png", "force_height.png", "profile.png"]
            summary = json.loads((run_dir / "summary.json").read_text())
            assert summary["models"]["axisym"]["points"] == len(body)
            assert "interrupted by" in (run_dir / "run.log").read_text()
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.communicate()


def test_interrupt_in_process_restores_the_handlers(tmp_path, capsys, monkeypatch):
    """In-process: a KeyboardInterrupt from the driver is recorded, and the caller's handlers come back."""
    from constrict import cli

    import studies.tube_pulling as driver

    def interrupted_model(cfg, run):
        run.series("axisym").append({"height_nm": 1.0, "force_pN": 2.0})
        raise KeyboardInterrupt

    monkeypatch.setitem(driver.MODEL_RUNNERS, "axisym", interrupted_model)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    out = tmp_path / "run"
    rc = cli.main(["run", "quick", "--set", 'study.models=["axisym"]', "--set", "output.figures=false",
                   "--outdir", str(out), "-q"])
    assert rc == 130
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "interrupted" and meta["end_time"]
    assert (out / "series_axisym.csv").read_text().splitlines() == ["height_nm,force_pN", "1.0,2.0"]
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("constrict: interrupted by SIGINT")


def test_gmsh_session_keeps_the_handlers():
    charts = pytest.importorskip("geometry.charts")

    def handler(signum, frame):  # pragma: no cover - never called
        pass

    previous = signal.signal(signal.SIGINT, handler)
    try:
        charts._gmsh_session()
        assert signal.getsignal(signal.SIGINT) is handler
    finally:
        signal.signal(signal.SIGINT, previous)


def test_run_directories_are_unique(tmp_path):
    from constrict.rundir import choose_run_path

    paths = [choose_run_path("quick", base=tmp_path / "runs") for _ in range(5)]
    assert len(set(paths)) == 5 and all(p.is_dir() for p in paths)
    assert paths[1].name == paths[0].name + "-2"
