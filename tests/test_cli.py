"""The `constrict` command end to end: list, bad input, a tiny axisym run, plot; the driver on stub solvers."""
from __future__ import annotations

import csv
import json
import sys
import types
from pathlib import Path

import pytest

from constrict import cli
from constrict.config import shipped_configs
from constrict.fields import Surface, read_series

TINY_AXISYM = ["--set", 'study.models=["axisym"]', "--set", "axisym.points=20"]


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# ---------------------------------------------------------------------------
# list / show / usage
# ---------------------------------------------------------------------------
def test_list(constrict_cmd):
    res = constrict_cmd("list")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[0].split() == ["NAME", "KIND", "TITLE"]
    names = [line.split()[0] for line in lines[1:]]
    assert names == sorted(shipped_configs())
    from constrict.config import STUDY_KINDS

    assert all(any(f" {kind} " in line for kind in STUDY_KINDS) for line in lines[1:])


def test_list_does_not_import_dolfinx():
    code = ("import sys; from constrict import cli; rc = cli.main(['list']); "
            "assert 'dolfinx' not in sys.modules, 'list imported dolfinx'; sys.exit(rc)")
    import subprocess

    from conftest import _env

    res = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_show_prints_resolved_config(constrict_cmd):
    res = constrict_cmd("show", "quick", "--set", "membrane.kappa=40")
    assert res.returncode == 0, res.stderr
    assert "kappa = 40.0" in res.stdout and "[fem]" in res.stdout


@pytest.mark.parametrize("args, message", [
    (["run", "quick", "--set", "membrane.kappa=-1"], "constrict: error: membrane.kappa = -1.0: must be in (0, 10000] (pN·nm)"),
    (["run", "quick", "--set", "geometry.radius=3"], "constrict: error: geometry.radius: unknown key; allowed:"),
    (["run", "quick", "--set", "geometry.edge=reservoir"], 'constrict: error: geometry.edge = "reservoir" is axisym only'),
    (["run", "quick", "--set", "kappa"], "constrict: error: --set kappa: expected SECTION.KEY=VALUE"),
    (["run", "no_such_config"], "constrict: error: config 'no_such_config': not a file and not a shipped config"),
    (["run"], "constrict: error: the following arguments are required: CONFIG"),
    (["frobnicate"], "constrict: error: argument COMMAND: invalid choice"),
    (["plot", "no_such_dir"], "constrict: error: no_such_dir: not a run directory"),
])
def test_bad_input_exits_2_with_one_line(constrict_cmd, tmp_path, args, message):
    res = constrict_cmd(*args, cwd=tmp_path)
    assert res.returncode == 2
    assert res.stdout == ""
    assert res.stderr.splitlines() == [res.stderr.strip()], res.stderr
    assert res.stderr.startswith(message), res.stderr
    assert "Traceback" not in res.stderr
    assert list(tmp_path.iterdir()) == []  # no runs/ directory


def test_bad_config_with_outdir_creates_nothing(constrict_cmd, tmp_path):
    out = tmp_path / "run"
    res = constrict_cmd("run", "quick", "--set", "fem.quadrature_degree=1", "--outdir", out, cwd=tmp_path)
    assert res.returncode == 2
    assert "fem.quadrature_degree = 1: must be in [2, 12]" in res.stderr
    assert not out.exists()


def test_used_outdir_is_refused(constrict_cmd, tmp_path):
    out = tmp_path / "used"
    out.mkdir()
    (out / "x").write_text("")
    res = constrict_cmd("run", "quick", "--outdir", out, cwd=tmp_path)
    assert res.returncode == 2
    assert "exists and is not an empty directory" in res.stderr
    assert sorted(p.name for p in out.iterdir()) == ["x"]


# ---------------------------------------------------------------------------
# a tiny real axisymmetric run
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def axisym_run(tmp_path_factory, constrict_cmd):
    pytest.importorskip("solvers.axisym")
    cwd = tmp_path_factory.mktemp("axisym")
    res = constrict_cmd("run", "quick", *TINY_AXISYM, "-q", cwd=cwd)
    assert res.returncode == 0, res.stderr
    run_dirs = list((cwd / "runs").iterdir())
    assert len(run_dirs) == 1 and run_dirs[0].name.startswith("quick-")
    return run_dirs[0], res


def test_axisym_run_writes_the_run_directory(axisym_run):
    run_dir, res = axisym_run
    assert f"run directory: runs/{run_dir.name}" in res.stdout
    assert "Traceback" not in res.stderr
    meta = json.loads((run_dir / "metadata.json").read_text())
    assert meta["status"] == "ok" and meta["error"] is None
    assert meta["mpi_size"] == 1 and meta["wall_time_s"] > 0
    assert set(meta["git"]) == {"commit", "dirty"}
    assert "dolfinx" in meta["versions"]
    resolved = (run_dir / "config.toml").read_text()
    assert 'models = ["axisym"]' in resolved and "points = 20" in resolved and "[fem]" in resolved
    series = rows(run_dir / "series_axisym.csv")
    assert len(series) >= 20
    assert list(series[0])[:2] == ["height_nm", "force_pN"]
    assert float(series[-1]["height_nm"]) == pytest.approx(10.0)
    profile = rows(run_dir / "profile_axisym.csv")
    assert list(profile[0]) == ["s_nm", "r_nm", "z_nm", "psi_rad", "H_per_nm"]
    assert (run_dir / "run.log").read_text().strip()
    assert sorted(p.name for p in (run_dir / "figures").glob("*.png")) == [
        "energies.png", "force_height.png", "profile.png"]
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["plateau_force_pN"] == pytest.approx(12.566370614359172)
    assert summary["models"]["axisym"]["final_height_nm"] == pytest.approx(10.0)
    assert not (run_dir / "series_3d.csv").exists()


def test_plot_recreates_figures(axisym_run, constrict_cmd):
    run_dir, _ = axisym_run
    for png in (run_dir / "figures").glob("*.png"):
        png.unlink()
    (run_dir / "summary.json").unlink()
    res = constrict_cmd("plot", run_dir)
    assert res.returncode == 0, res.stderr
    assert (run_dir / "figures" / "force_height.png").stat().st_size > 1000
    assert (run_dir / "figures" / "profile.png").exists()
    assert json.loads((run_dir / "summary.json").read_text())["models"]["axisym"]["points"] >= 20


# ---------------------------------------------------------------------------
# the driver's plumbing on stub solvers (fast; independent of the solvers' numerics)
# ---------------------------------------------------------------------------
class _AxisymSolveError(RuntimeError):
    pass


class _ContinuationError(RuntimeError):
    pass


def _stub_state(height: float, force: float):
    import numpy as np

    s = np.linspace(0.0, 20.0, 11)
    return types.SimpleNamespace(height=height, force=force, s=s, r=0.2 + s, z=height * (1 - s / 20.0),
                                 psi=np.zeros_like(s), H=np.zeros_like(s), tension=0.1, area=1256.0,
                                 outer_radius=20.0, bending_energy=height, tension_work=0.5 * height,
                                 energy=1.5 * height, neck_radius=float("nan"))


def _stub_axisym():
    mod = types.ModuleType("solvers.axisym")
    mod.AxisymSolveError = _AxisymSolveError
    mod.PullingSetup = lambda **kw: types.SimpleNamespace(**kw)

    def trace_force_height(setup, height_max, points=200, tol=1e-8, progress=None):
        out = []
        for i in range(points + 1):
            if progress:
                progress(i / points)
            out.append(_stub_state(height_max * i / points, 2.0 * i / points))
        return out

    def solve_force(setup, force, guess=None, tol=1e-8):
        if force > 10.0:
            raise _AxisymSolveError("no equilibrium")
        return _stub_state(force / 2.0, force)

    mod.trace_force_height = trace_force_height
    mod.solve_force = solve_force
    return mod


def _stub_pulling3d(fail_after: int | None = None):
    mod = types.ModuleType("solvers.pulling3d")
    mod.ContinuationError = _ContinuationError

    class TubePulling3D:
        def __init__(self, membrane, geometry, fem, control="height"):
            self.h = 0.0

        def continuation(self, loading, fem):
            target = loading.height_max if loading.control == "height" else loading.force_max
            n = 5
            for i in range(1, n + 1):
                if fail_after is not None and i > fail_after:
                    raise _ContinuationError("Newton diverged 6 times")
                self.h = target * i / n
                yield {"height_nm": self.h, "force_pN": 2.0 * i, "load": self.h,
                       "bending_energy_pNnm": 1.0 * i, "tension_work_pNnm": 0.5 * i, "area_error": 1e-9,
                       "newton_iterations": 3, "step_size": target / n}

        def surface(self):
            """One quadratic triangle at the current height (what the writer gets)."""
            points = [(0, 0, self.h), (1, 0, self.h), (0, 1, self.h), (0.5, 0, self.h), (0.5, 0.5, self.h),
                      (0, 0.5, self.h)]
            return Surface(points, "triangle6", [[0, 1, 2, 3, 4, 5]],
                           point_data={"tension_pN_per_nm": [0.1] * 6}, cell_data={"mean_curvature_per_nm": [0.0]})

        def reference_surface(self):
            h, self.h = self.h, 0.0
            try:
                return self.surface()
            finally:
                self.h = h

    mod.TubePulling3D = TubePulling3D
    return mod


@pytest.fixture
def stub_solvers(monkeypatch):
    import solvers

    def install(fail_after=None):
        for name, mod in (("axisym", _stub_axisym()), ("pulling3d", _stub_pulling3d(fail_after))):
            monkeypatch.setitem(sys.modules, f"solvers.{name}", mod)
            monkeypatch.setattr(solvers, name, mod, raising=False)

    return install


def test_driver_both_models_on_stubs(stub_solvers, tmp_path, capsys):
    stub_solvers()
    out = tmp_path / "run"
    rc = cli.main(["run", "quick", "--set", "output.every=2", "--set", "axisym.points=10",
                   "--outdir", str(out), "-q"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert f"run directory: {out}" in captured.out and "surface.xdmf" in captured.out
    assert len(rows(out / "series_axisym.csv")) == 11
    series3d = rows(out / "series_3d.csv")
    assert [r["step"] for r in series3d] == ["1", "2", "3", "4", "5"]
    assert "load_nm" in series3d[0] and "load" not in series3d[0]
    # every 2nd step and the last, in one XDMF time series (time = load)
    steps = list(read_series(out / "fields" / "surface.xdmf"))
    assert [t for t, _ in steps] == [4.0, 8.0, 10.0]
    assert steps[-1][1].points.shape == (6, 3) and steps[-1][1].points[:, 2].tolist() == [10.0] * 6
    assert len(rows(out / "profile_3d.csv")) == 6
    assert (out / "figures" / "profile.png").exists()
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["models"]) == {"axisym", "3d"}
    assert summary["models"]["3d"]["final_force_pN"] == 10.0


def test_output_every_zero_writes_last_only(stub_solvers, tmp_path, capsys):
    stub_solvers()
    out = tmp_path / "run"
    assert cli.main(["run", "quick", "--set", "output.every=0", "--set", 'study.models=["3d"]',
                     "--set", "output.figures=false", "--outdir", str(out), "-q"]) == 0
    assert [t for t, _ in read_series(out / "fields" / "surface.xdmf")] == [10.0]
    assert not (out / "figures").exists()


def test_failed_model_marks_the_run_failed(stub_solvers, tmp_path, capsys):
    stub_solvers(fail_after=2)
    out = tmp_path / "run"
    rc = cli.main(["run", "quick", "--set", "axisym.points=10", "--outdir", str(out), "-q"])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.strip().splitlines()[-1].startswith("constrict: error: run failed: 3d: continuation stopped after 2")
    assert "Traceback" not in err
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "failed" and "Newton diverged" in meta["error"]
    assert len(rows(out / "series_3d.csv")) == 2       # the converged steps are kept
    assert len(rows(out / "series_axisym.csv")) == 11  # the other model still ran
    assert [t for t, _ in read_series(out / "fields" / "surface.xdmf")] == [4.0]   # step 2 of 5 to 10 nm
    assert (out / "figures" / "force_height.png").exists()
    assert "Traceback" in (out / "run.log").read_text()  # the traceback goes to run.log


def test_force_control_axisym_stops_at_runaway(stub_solvers, tmp_path, capsys):
    stub_solvers()
    out = tmp_path / "run"
    rc = cli.main(["run", "quick", "--set", 'study.models=["axisym"]', "--set", "loading.control=force",
                   "--set", "loading.force_max=12", "--set", "axisym.points=12", "--outdir", str(out), "-q"])
    assert rc == 1
    assert "no equilibrium at force 11 pN" in json.loads((out / "metadata.json").read_text())["error"]
    assert len(rows(out / "series_axisym.csv")) == 10
    assert (out / "profile_axisym.csv").exists()


# ---------------------------------------------------------------------------
# every shipped config runs (slow)
# ---------------------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(shipped_configs()))
def test_shipped_config_runs(name, constrict_cmd, tmp_path):
    res = constrict_cmd("run", name, "-q", "--outdir", tmp_path / "run", cwd=tmp_path, timeout=3600)
    assert res.returncode == 0, res.stderr
    assert json.loads((tmp_path / "run" / "metadata.json").read_text())["status"] == "ok"


# ---------------------------------------------------------------------------
# `constrict plot` on a broken run directory: one line, exit 2, nothing written
# ---------------------------------------------------------------------------
def _snapshot(run_dir: Path) -> dict:
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}


def _truncate(path: Path) -> None:
    text = path.read_text()
    path.write_text(text[: len(text) - len(text.splitlines()[-1]) // 2 - 1])


def _non_numeric(path: Path) -> None:
    lines = path.read_text().splitlines()
    lines[3] = "abc" + lines[3][lines[3].index(","):]
    path.write_text("\n".join(lines) + "\n")


def _drop_column(path: Path) -> None:
    table = rows(path)
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, [c for c in table[0] if c != "bending_energy_pNnm"], extrasaction="ignore")
        writer.writeheader()
        writer.writerows(table)


@pytest.mark.parametrize("damage, file, message", [
    (_truncate, "series_axisym.csv", "series_axisym.csv: line 24: 5 values for 9 columns (truncated or damaged file)"),
    (_non_numeric, "series_axisym.csv", "series_axisym.csv: line 4: 'abc' is not a number"),
    (_drop_column, "series_axisym.csv", "series_axisym.csv: no column 'bending_energy_pNnm'"),
    (lambda p: p.write_bytes(b"\x89PNG\x00\xff" * 10), "profile_axisym.csv", "profile_axisym.csv: not a text file"),
    (lambda p: p.write_text("[membrane\n"), "config.toml", "config.toml: invalid TOML"),
    (lambda p: p.write_text("[membrane]\nkappa = -1\n"), "config.toml",
     "config.toml: membrane.kappa = -1.0: must be in (0, 10000]"),
])
def test_plot_broken_run_dir_is_one_line_and_writes_nothing(axisym_run, tmp_path, capsys, damage, file, message):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(axisym_run[0], run_dir)
    damage(run_dir / file)
    before = _snapshot(run_dir)
    rc = cli.main(["plot", str(run_dir)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("constrict: error: ") and "Traceback" not in err, err
    assert message in err, err
    assert _snapshot(run_dir) == before   # nothing written, nothing left behind
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]  # no staging folder left


def test_plot_read_only_run_dir(axisym_run, constrict_cmd):
    """A read-only run directory (as root: run as user nobody, root writes anywhere)."""
    import os
    import shutil
    import tempfile

    as_nobody: list[str] = []
    if os.geteuid() == 0:
        setpriv = shutil.which("setpriv")
        if setpriv is None:
            pytest.skip("root without setpriv: cannot make a directory read-only")
        as_nobody = [setpriv, "--reuid=65534", "--regid=65534", "--clear-groups"]
    top = Path(tempfile.mkdtemp(prefix="constrict-ro-"))  # pytest's tmp_path is root-only (0700)
    try:
        top.chmod(0o755)
        run_dir = top / "run"
        shutil.copytree(axisym_run[0], run_dir)
        before = _snapshot(run_dir)
        for path in [run_dir, *run_dir.rglob("*")]:
            path.chmod(0o555 if path.is_dir() else 0o444)
        if as_nobody:
            from conftest import _env

            import subprocess

            res = subprocess.run([*as_nobody, sys.executable, "-m", "constrict.cli", "plot", str(run_dir)],
                                 env={**_env(), "HOME": str(top), "MPLCONFIGDIR": str(top)},
                                 capture_output=True, text=True, timeout=120)
        else:
            res = constrict_cmd("plot", run_dir)
        assert res.returncode == 2, res.stderr
        assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr, res.stderr
        assert res.stderr.startswith(f"constrict: error: {run_dir}: cannot write the figures: not writable")
        assert _snapshot(run_dir) == before
    finally:
        for path in top.rglob("*"):
            path.chmod(0o755)
        shutil.rmtree(top)


def test_plot_in_place_of_a_good_run_replaces_the_figures(axisym_run, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(axisym_run[0], run_dir)
    (run_dir / "figures" / "force_height.png").write_bytes(b"old")
    assert cli.main(["plot", str(run_dir)]) == 0
    assert (run_dir / "figures" / "force_height.png").read_bytes()[:4] == b"\x89PNG"
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]
