"""Pictures and movies of the 3D shapes of a run, off screen (pyvista), from its field files only.

``constrict movie RUN_DIR`` (and ``output.movie = true`` at the end of a run)
reads every surface series in ``RUN_DIR/fields`` (``*.xdmf`` or ``*.pvd``,
written by :mod:`constrict.fields`) and writes, per series ``<name>``:

* ``figures/<name>_frames/frame_NNNNN.png``: every step, the surface coloured
  by mean curvature (cell or point field ``mean_curvature_per_nm``), with one
  camera and one colour range for all steps, so the frames compare;
* ``figures/<name>_3d.png``: the last step;
* ``figures/<name>.mp4`` where an encoder is installed (imageio with
  imageio-ffmpeg, the ``viz`` extra), else ``figures/<name>.gif``;
* for neck cases (a cross-section height given), ``figures/<name>_sections.png``:
  the cross-sections of the surface with the plane z = height (the neck) at
  the saved steps.

Off-screen rendering: VTK's EGL window (Mesa, ``libegl1 libgl1-mesa-dri``) where
no X display is set; VTK's OSMesa window (``libosmesa6``) as the fallback. Which
one works is probed once in a subprocess (a crash of a broken driver then
costs nothing); when neither does, or pyvista is not installed,
:class:`RenderUnavailable` says what to install and the run goes on without
pictures.
"""
from __future__ import annotations

import importlib.util
import logging
import re
import os
import subprocess
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from constrict.fields import Surface, read_series

__all__ = ["RenderUnavailable", "render_run", "render_series", "write_movie", "probe_offscreen",
           "render_in_subprocess", "INSTALL_HINT"]

log = logging.getLogger(__name__)

INSTALL_HINT = ("install the viz extra: SETUP_EXTRAS=test,viz bash scripts/setup.sh "
                "(pyvista and imageio-ffmpeg from PyPI, Debian's libegl1 libgl1-mesa-dri libosmesa6)")
WINDOW = (960, 720)          # pixels; multiples of 16 (mp4 macro blocks)
VTK_CELL_TYPES = {"triangle6": 22, "quad": 9, "triangle": 5}
SCALAR = "mean_curvature_per_nm"
WINDOWS = ("vtkEGLRenderWindow", "vtkOSOpenGLRenderWindow")
_PROBE = """
import numpy as np, pyvista as pv
p = pv.Plotter(off_screen=True, window_size=(64, 48))
p.add_mesh(pv.Sphere(), color="red")
img = p.screenshot(return_img=True)
p.close()
assert img.std() > 1.0, "blank image"
print(type(p.ren_win).__name__ if p.ren_win is not None else "closed")
"""
_chosen_window: str | None = None


class RenderUnavailable(RuntimeError):
    """pyvista or an off-screen OpenGL is missing; the message says what to install."""


def probe_offscreen() -> str:
    """Choose the VTK render window that draws off screen here (set in ``VTK_DEFAULT_OPENGL_WINDOW``).

    A user's own ``VTK_DEFAULT_OPENGL_WINDOW`` or an X ``DISPLAY`` is tried first.
    Raises :class:`RenderUnavailable` if nothing draws a non-blank picture.
    """
    global _chosen_window
    if _chosen_window is not None:
        return _chosen_window
    if importlib.util.find_spec("pyvista") is None:
        raise RenderUnavailable(f"pyvista is not installed: {INSTALL_HINT}")
    candidates: list[str | None] = []
    if os.environ.get("VTK_DEFAULT_OPENGL_WINDOW") or os.environ.get("DISPLAY"):
        candidates.append(None)           # the environment's own choice
    candidates += list(WINDOWS)
    errors = []
    for window in candidates:
        env = dict(os.environ)
        if window is not None:
            env["VTK_DEFAULT_OPENGL_WINDOW"] = window
        try:
            res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                                 text=True, timeout=120)
        except subprocess.TimeoutExpired:
            errors.append(f"{window or 'default'}: timed out")
            continue
        if res.returncode == 0:
            if window is not None:
                os.environ["VTK_DEFAULT_OPENGL_WINDOW"] = window
            _chosen_window = window or os.environ.get("VTK_DEFAULT_OPENGL_WINDOW", "default")
            log.debug("off-screen rendering with %s", _chosen_window)
            return _chosen_window
        last = (res.stderr.strip().splitlines() or [f"exit {res.returncode}"])[-1]
        errors.append(f"{window or 'default'}: {last[:120]}")
    raise RenderUnavailable(f"no off-screen OpenGL works ({'; '.join(errors)}): {INSTALL_HINT}")


def _grid(surface: Surface):
    import pyvista as pv

    n = surface.cells.shape[1]
    cells = np.hstack([np.full((surface.cells.shape[0], 1), n), surface.cells]).ravel()
    types = np.full(surface.cells.shape[0], VTK_CELL_TYPES[surface.cell_type], dtype=np.uint8)
    grid = pv.UnstructuredGrid(cells, types, surface.points)
    for name, values in surface.point_data.items():
        grid.point_data[name] = values
    for name, values in surface.cell_data.items():
        grid.cell_data[name] = values
    # curved P2 triangles drawn smoothly: subdivide the nonlinear cells
    import inspect

    keep_today = {"algorithm": "dataset_surface"} if "algorithm" in inspect.signature(
        grid.extract_surface).parameters else {}   # newer pyvista warns of a changing default
    return grid.extract_surface(nonlinear_subdivision=2, **keep_today)


def _scalar_of(surface: Surface) -> np.ndarray | None:
    if SCALAR in surface.cell_data:
        return surface.cell_data[SCALAR]
    return surface.point_data.get(SCALAR)


def colour_range(steps: Sequence[tuple[float, Surface]]) -> tuple[float, float]:
    """One colour range for all steps: the 2–98 % percentiles of H over all of them.

    (The tube-pulling hole edge has |H| far above the rest; percentiles keep
    the tether's own curvature readable.) Symmetric about 0 when H changes sign.
    """
    values = np.concatenate([v for _, s in steps if (v := _scalar_of(s)) is not None] or [np.zeros(1)])
    lo, hi = (float(x) for x in np.percentile(values, [2.0, 98.0]))
    if lo < 0.0 < hi:
        lim = max(-lo, hi)
        return -lim, lim
    if hi <= lo:
        hi = lo + 1e-12
    return lo, hi


def render_series(steps: Sequence[tuple[float, Surface]], frame_dir: Path, *, time_label: str = "load",
                  title: str = "") -> list[Path]:
    """One PNG per step, with the camera and colour range of the whole series."""
    import pyvista as pv

    probe_offscreen()
    frame_dir.mkdir(parents=True, exist_ok=True)
    bounds = np.array([s.points.min(axis=0) for _, s in steps] + [s.points.max(axis=0) for _, s in steps])
    lo, hi = bounds.min(axis=0), bounds.max(axis=0)
    clim = colour_range(steps)
    cmap = "coolwarm" if clim[0] < 0.0 < clim[1] else "viridis"
    # a fixed camera on the box of all steps: isometric view of its centre
    centre = 0.5 * (lo + hi)
    extent = float(np.linalg.norm(hi - lo)) or 1.0
    camera = [tuple(centre + extent * np.array([1.4, -1.7, 1.1])), tuple(centre), (0.0, 0.0, 1.0)]
    frames = []
    for k, (time, surface) in enumerate(steps):
        # a new plotter per frame: reusing one and swapping its actors crashed VTK 9.7's
        # scalar bar (a bad_alloc in its label layout) on the second frame
        plotter = pv.Plotter(off_screen=True, window_size=WINDOW)
        try:
            plotter.set_background("white")
            scalars = SCALAR if _scalar_of(surface) is not None else None
            plotter.add_mesh(_grid(surface), scalars=scalars, clim=clim, cmap=cmap, smooth_shading=True,
                             color=None if scalars else "lightgray", show_scalar_bar=bool(scalars),
                             scalar_bar_args={"title": "mean curvature H (1/nm)", "color": "black",
                                              "n_labels": 5})
            label = f"{time_label} = {time:.4g}"
            plotter.add_text(f"{title}\n{label}" if title else label, font_size=11, color="black")
            plotter.camera_position = camera
            plotter.camera.view_angle = 30.0
            path = frame_dir / f"frame_{k:05d}.png"
            plotter.screenshot(str(path))
            frames.append(path)
        finally:
            plotter.close()
    return frames


def write_movie(frames: Sequence[Path], stem: Path, fps: float = 6.0) -> Path:
    """frames → ``stem.mp4`` (imageio + ffmpeg) where an encoder is installed, else ``stem.gif`` (Pillow)."""
    from PIL import Image

    images = [np.asarray(Image.open(f).convert("RGB")) for f in frames]
    if importlib.util.find_spec("imageio") and importlib.util.find_spec("imageio_ffmpeg"):
        import imageio.v2 as imageio

        path = stem.with_suffix(".mp4")
        with imageio.get_writer(path, fps=fps, codec="libx264", quality=7, macro_block_size=16) as writer:
            for image in images:
                writer.append_data(image)
        return path
    path = stem.with_suffix(".gif")
    pictures = [Image.fromarray(image) for image in images]
    pictures[0].save(path, save_all=True, append_images=pictures[1:], duration=int(1000 / fps), loop=0)
    return path


def plot_sections(steps: Sequence[tuple[float, Surface]], height: float, path: Path, *,
                  time_label: str = "load", title: str = "") -> Path:
    """Cross-sections of the surface with the plane z = ``height`` (the neck), one line per step."""
    import matplotlib
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    cmap = matplotlib.colormaps["viridis"]
    for k, (time, surface) in enumerate(steps):
        section = _grid(surface).triangulate().slice(normal="z", origin=(0.0, 0.0, height))
        if section.n_points == 0:
            continue
        xy = np.asarray(section.points)[:, :2]
        angle = np.arctan2(xy[:, 1], xy[:, 0])
        order = np.argsort(angle)
        loop = np.vstack([xy[order], xy[order][:1]])
        ax.plot(loop[:, 0], loop[:, 1], color=cmap(k / max(1, len(steps) - 1)), lw=1,
                label=f"{time_label} {time:.3g}" if k in (0, len(steps) - 1) else None)
    ax.set_aspect("equal")
    ax.set_xlabel("x (nm)")
    ax.set_ylabel("y (nm)")
    ax.set_title(f"{title}\ncross-section at z = {height:.3g} nm" if title else f"cross-section at z = {height:.3g} nm",
                 fontsize="medium")
    ax.legend(loc="upper right", fontsize="small")
    fig.savefig(path, dpi=130)
    return path


def render_run(run_dir: Path, *, time_label: str = "load", sections: dict[str, float] | None = None,
               title: str = "", names: Sequence[str] | None = None) -> list[Path]:
    """Frames, last picture, movie (and neck cross-sections) of the field series of a run.

    ``names``: the series to render (default all); ``sections`` maps a series
    name to the height (nm) of its neck cross-section.
    Returns the files written. Raises :class:`RenderUnavailable` (nothing written)
    when pyvista or an off-screen OpenGL is missing, FileNotFoundError when the
    run has no field series.
    """
    probe_offscreen()
    run_dir = Path(run_dir)
    fields = run_dir / "fields"
    series = sorted(fields.glob("*.xdmf")) or sorted(fields.glob("*.pvd"))
    # a remeshed run continues series <name> in <name>_mesh1, <name>_mesh2, ... (studies/neck3d.py)
    groups: dict[str, list[tuple[int, Path]]] = {}
    for path in series:
        match = re.fullmatch(r"(.+)_mesh(\d+)", path.stem)
        base, part = (match.group(1), int(match.group(2))) if match else (path.stem, 0)
        groups.setdefault(base, []).append((part, path))
    if names is not None:
        groups = {name: parts for name, parts in groups.items() if name in names}
    if not groups:
        raise FileNotFoundError(f"{fields}: no field series (*.xdmf or *.pvd); was output.fields off?")
    figures = run_dir / "figures"
    figures.mkdir(exist_ok=True)
    written = []
    for name, parts in groups.items():
        steps = [step for _, path in sorted(parts) for step in read_series(path)]
        if not steps:
            continue
        frames = render_series(steps, figures / f"{name}_frames", time_label=time_label, title=title or name)
        last = figures / f"{name}_3d.png"
        last.write_bytes(frames[-1].read_bytes())
        written += [last, write_movie(frames, figures / name)]
        if sections and name in sections:
            written.append(plot_sections(steps, sections[name], figures / f"{name}_sections.png",
                                         time_label=time_label, title=title or name))
        log.info("%s: %d frames, %s", name, len(frames), ", ".join(p.name for p in written[-2:]))
    return written


def render_in_subprocess(run_dir: Path, timeout: float = 1800.0) -> tuple[bool, str]:
    """``constrict movie RUN_DIR`` in a child process: what ``output.movie`` runs at the end of a run.

    Measured: VTK 9.7 (PyPI) aborted (std::bad_alloc in its scalar-bar layout)
    when it rendered inside a neck-study run (a process that had loaded
    dolfinx and PETSc for the run metadata), while the same frames rendered
    in a fresh process; the exact trigger was not isolated. A child keeps that, and any driver
    crash, away from the run, whose results are complete by then. Returns
    (ok, the child's last stderr line or its stdout).
    """
    cmd = [sys.executable, "-m", "constrict.cli", "movie", str(run_dir), "-q"]
    try:
        res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return False, f"constrict movie timed out after {timeout:.0f} s"
    if res.returncode == 0:
        return True, res.stdout.strip()
    lines = [line for line in res.stderr.strip().splitlines() if line.strip()]
    return False, (lines[-1] if lines else f"constrict movie exited with status {res.returncode}")
