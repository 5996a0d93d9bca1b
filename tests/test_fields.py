"""Field files, 3D pictures and PETSc options (issue #10).

* the writer (constrict.fields): XDMF and VTU series read back by meshio, the
  per-step geometry read by VTK's XDMF reader (the reader ParaView uses);
* a real 3D run: its XDMF time series has one step per converged step, the P2
  nodes as points, ``triangle6`` cells and the documented fields; a run with
  fields off writes the identical series;
* pictures (constrict.render): a non-blank PNG of the tube-pulling surface and
  a movie; skipped with the reason where pyvista or an off-screen OpenGL is absent;
* PETSc: a user's option (PETSC_OPTIONS) overrides the project's default, and
  the project leaves nothing in the options database.
"""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from constrict.fields import Surface, SurfaceSeries, read_series, revolved_surface

QUICK_3D_1NM = ["quick", "--set", 'study.models=["3d"]', "--set", "loading.height_max=1",
                "--set", "output.every=1"]


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# ---------------------------------------------------------------------------
# the writer on synthetic surfaces
# ---------------------------------------------------------------------------
def _cone_states(n=3):
    r, z = np.linspace(1.0, 2.0, 25), np.linspace(0.0, 3.0, 25)
    return [revolved_surface(r * (1.0 + 0.1 * k), z, {"mean_curvature_per_nm": r * k}, segments=12)
            for k in range(n)]


@pytest.mark.parametrize("fmt, opened", [("xdmf", "cone.xdmf"), ("vtu", "cone.pvd")])
def test_series_round_trip(tmp_path, fmt, opened):
    states = _cone_states()
    series = SurfaceSeries(tmp_path, "cone", fmt, states[0])
    for k, state in enumerate(states):
        series.write(0.5 * k, state)
    series.close()
    assert series.path.name == opened
    steps = list(read_series(series.path))
    assert [t for t, _ in steps] == [0.0, 0.5, 1.0]
    for (_, got), want in zip(steps, states):
        assert got.cell_type == "quad" and np.array_equal(got.cells, want.cells)
        np.testing.assert_allclose(got.points, want.points, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got.point_data["mean_curvature_per_nm"], want.point_data["mean_curvature_per_nm"])
        np.testing.assert_allclose(got.point_data["displacement_nm"], want.points - states[0].points, atol=1e-12)
    if fmt == "xdmf":
        assert sorted(p.name for p in tmp_path.iterdir()) == ["cone.h5", "cone.xdmf"]


def test_xdmf_steps_carry_their_geometry_for_vtk(tmp_path):
    """VTK's XDMF reader (ParaView's "XDMF Reader") plays the steps with each step's own shape."""
    vtk = pytest.importorskip("vtk", reason="vtk (from the viz extra) is not installed")
    states = _cone_states()
    series = SurfaceSeries(tmp_path, "cone", "xdmf", states[0])
    for k, state in enumerate(states):
        series.write(float(k), state)
    series.close()
    reader = vtk.vtkXdmfReader()
    reader.SetFileName(str(tmp_path / "cone.xdmf"))
    reader.UpdateInformation()
    times = reader.GetOutputInformation(0).Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    assert list(times) == [0.0, 1.0, 2.0]
    for t, state in zip(times, states):
        reader.UpdateTimeStep(t)
        grid = reader.GetOutputDataObject(0)
        assert grid.GetNumberOfPoints() == state.points.shape[0]   # one block: the series
        x_max = max(grid.GetPoint(i)[0] for i in range(grid.GetNumberOfPoints()))
        assert x_max == pytest.approx(state.points[:, 0].max(), rel=1e-12)


def test_series_refuses_a_changed_topology(tmp_path):
    a = _cone_states(1)[0]
    series = SurfaceSeries(tmp_path, "cone", "xdmf", a)
    b = revolved_surface([1.0, 2.0], [0.0, 1.0], {}, meridian_points=5, segments=12)
    with pytest.raises(ValueError, match="topology changed"):
        series.write(0.0, b)
    series.close()


def test_surface_checks_field_lengths():
    with pytest.raises(ValueError, match="point field h: 2 values for 3 points"):
        Surface(np.zeros((3, 3)), "triangle", [[0, 1, 2]], point_data={"h": [1.0, 2.0]})


# ---------------------------------------------------------------------------
# a real 3D run
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def run_3d(tmp_path_factory, run_constrict):
    out = tmp_path_factory.mktemp("fields") / "run"
    res = run_constrict(QUICK_3D_1NM, out)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


def test_run_writes_an_xdmf_time_series(run_3d):
    import meshio

    series = _rows(run_3d / "series_3d.csv")
    assert sorted(p.name for p in (run_3d / "fields").iterdir()) == ["surface.h5", "surface.xdmf"]
    with meshio.xdmf.TimeSeriesReader(str(run_3d / "fields" / "surface.xdmf")) as reader:
        points, cells = reader.read_points_cells()
        assert reader.num_steps == len(series) == 2
        assert [c.type for c in cells] == ["triangle6"]
        n_cells = cells[0].data.shape[0]
        # the points are the P2 nodes (vertices and edge midpoints), every one in some cell
        assert np.unique(cells[0].data).size == points.shape[0]
        times = []
        for k in range(reader.num_steps):
            t, point_data, cell_data = reader.read_data(k)
            times.append(t)
            assert set(point_data) == {"tension_pN_per_nm", "displacement_nm"}
            assert point_data["displacement_nm"].shape == points.shape
            assert set(cell_data) == {"mean_curvature_per_nm"} and cell_data["mean_curvature_per_nm"][0].shape == (n_cells,)
    assert times == pytest.approx([float(r["load_nm"]) for r in series], rel=1e-12)
    # the last step's shape: its tip (the hole edge, the highest points) at the tip height
    last = list(read_series(run_3d / "fields" / "surface.xdmf"))[-1][1]
    assert last.points[:, 2].max() == pytest.approx(float(series[-1]["height_nm"]), rel=1e-9)
    assert last.points.shape[0] == len(_rows(run_3d / "profile_3d.csv"))


def test_fields_off_gives_the_same_series(run_3d, run_constrict, tmp_path):
    out = tmp_path / "nofields"
    res = run_constrict(QUICK_3D_1NM + ["--set", "output.fields=false"], out)
    assert res.returncode == 0, res.stderr[-2000:]
    assert not (out / "fields").exists()
    assert (out / "series_3d.csv").read_text() == (run_3d / "series_3d.csv").read_text()


def test_user_petsc_option_overrides_the_default(run_3d, run_constrict, tmp_path):
    """PETSC_OPTIONS="-pull3d_snes_max_it 2": the default (12) lets the 0.5 → 1 nm step take 3
    iterations; with 2 that step fails and is cut back, and the run still reaches 1 nm."""
    default = _rows(run_3d / "series_3d.csv")
    assert max(int(r["newton_iterations"]) for r in default) == 3
    out = tmp_path / "maxit2"
    res = run_constrict(QUICK_3D_1NM + ["--set", "output.fields=false"], out,
                        env={"PETSC_OPTIONS": "-pull3d_snes_max_it 2"})
    assert res.returncode == 0, res.stderr[-2000:]
    rows = _rows(out / "series_3d.csv")
    assert max(int(r["newton_iterations"]) for r in rows) <= 2
    assert min(float(r["step_size"]) for r in rows) < float(default[-1]["step_size"])   # cut back
    assert float(rows[-1]["height_nm"]) == pytest.approx(1.0, rel=1e-12)
    assert "step to 1 failed (DIVERGED_MAX_IT)" in (out / "run.log").read_text()


def test_project_defaults_leave_the_options_database():
    """Defaults go in only where the user set nothing, and come out after the solve."""
    from petsc4py import PETSc

    from constrict import config as C
    from solvers.pulling3d import PETSC_PREFIX, TubePulling3D

    opts = PETSc.Options()
    opts[PETSC_PREFIX + "snes_rtol"] = 1e-9          # the user's
    try:
        fem = C.FemSection(mesh_size=2.0)
        problem = TubePulling3D(C.MembraneSection(), C.GeometrySection(), fem)
        result = problem.solve_at(0.1)
        assert result.converged
        rtol, atol, _, max_it = problem.solver.snes.getTolerances()
        assert rtol == 1e-9 and atol == fem.newton_atol and max_it == fem.newton_max_it
        left = {k for k in opts.getAll() if k.startswith(PETSC_PREFIX)}
        assert left == {PETSC_PREFIX + "snes_rtol"}
    finally:
        opts.delValue(PETSC_PREFIX + "snes_rtol")


# ---------------------------------------------------------------------------
# pictures
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def renderer():
    from constrict.render import RenderUnavailable, probe_offscreen

    try:
        return probe_offscreen()
    except RenderUnavailable as exc:
        pytest.skip(str(exc))


def test_movie_renders_the_tube_pulling_surface(run_3d, renderer, constrict_cmd):
    from PIL import Image

    res = constrict_cmd("movie", run_3d)
    assert res.returncode == 0, res.stderr[-2000:]
    picture = run_3d / "figures" / "surface_3d.png"
    image = np.asarray(Image.open(picture).convert("RGB")).astype(float)
    background = np.all(image > 250, axis=2)            # white
    assert 0.05 < 1.0 - background.mean() < 0.95, "the surface covers part of the picture"
    assert image[~background].std() > 10.0, "the surface is not a flat colour"
    frames = sorted((run_3d / "figures" / "surface_frames").glob("frame_*.png"))
    assert len(frames) == 2
    movies = [p for p in (run_3d / "figures").iterdir() if p.suffix in (".mp4", ".gif")]
    assert len(movies) == 1 and movies[0].stat().st_size > 1000
    assert f"written: {movies[0]}" in res.stdout


def test_movie_without_fields_is_a_one_line_error(tmp_path, constrict_cmd, run_constrict, renderer):
    out = tmp_path / "nofields"
    res = run_constrict(["quick", "--set", 'study.models=["axisym"]', "--set", "axisym.points=5",
                         "--set", "output.fields=false"], out)
    assert res.returncode == 0, res.stderr
    res = constrict_cmd("movie", out)
    assert res.returncode == 2
    assert res.stderr.strip().splitlines() == [res.stderr.strip()]
    assert "no field series" in res.stderr and "Traceback" not in res.stderr
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["status"] == "ok"
