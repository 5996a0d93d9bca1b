"""The run directory: one folder per run, written only here and by the drivers through :class:`Run`.

Layout (``runs/<config-name>-<YYYYmmdd-HHMMSS>/`` by default)::

    config.toml         the resolved config, every default filled in
    metadata.json       git commit and dirty flag, library versions, MPI size,
                        python, host, start/end time, wall time, status
    run.log             the log of the run (rank 0)
    series_<model>.csv  one row per continuation step, units in the header
    profile_<model>.csv the last profile (axisym) / surface points (3D)
    summary.json        final height and force against the plateau force
    fields/             3D fields for ParaView: surface_*.vtu + surface.pvd
    figures/*.png       figures drawn from the CSVs (``constrict plot`` redraws them)

Only MPI rank 0 writes files here; the path is chosen on rank 0 and
broadcast, so every rank agrees on it (3D field writers are collective).
"""
from __future__ import annotations

import contextlib
import csv
import datetime as _dt
import json
import logging
import math
import os
import platform
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Iterator, Mapping

from constrict.config import dump_toml

__all__ = ["Run", "SeriesWriter", "Progress", "choose_run_path", "git_info", "RunDirError", "RunInterrupted",
           "interrupts_raise", "pending_interrupt"]

logger = logging.getLogger(__name__)

REPO_ROOT = Path(__file__).resolve().parents[1]


class RunDirError(ValueError):
    """The run directory cannot be used (e.g. ``--outdir`` exists and is not empty)."""


def _comm():
    """MPI COMM_WORLD when mpi4py is importable, else None (serial)."""
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover - mpi4py comes with dolfinx
        return None
    return MPI.COMM_WORLD


def _now() -> _dt.datetime:
    return _dt.datetime.now().astimezone()


def choose_run_path(config_name: str, outdir: str | Path | None = None, base: str | Path = "runs") -> Path:
    """The directory a run will use, created here (empty) so no other run can take it.

    ``outdir`` must not exist or be an empty directory. Without it the path is
    ``base/<config_name>-<YYYYmmdd-HHMMSS>`` with a ``-2``, ``-3``... suffix if
    that exists already; the directory is made with ``mkdir(exist_ok=False)``,
    so two runs started in the same second never share one (the loser of the
    race takes the next suffix).
    """
    if outdir is not None:
        path = Path(outdir)
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise RunDirError(f"--outdir {path}: exists and is not an empty directory")
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RunDirError(f"--outdir {path}: cannot create the directory: {exc.strerror or exc}") from None
        return path
    stamp = _now().strftime("%Y%m%d-%H%M%S")
    base = Path(base)
    try:
        base.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunDirError(f"{base}: cannot create the runs directory: {exc.strerror or exc}") from None
    for n in range(1, 10000):
        path = base / (f"{config_name}-{stamp}" if n == 1 else f"{config_name}-{stamp}-{n}")
        try:
            path.mkdir(exist_ok=False)
        except FileExistsError:
            continue
        except OSError as exc:
            raise RunDirError(f"{path}: cannot create the run directory: {exc.strerror or exc}") from None
        return path
    raise RunDirError(f"{base}: no free run directory name {config_name}-{stamp}-N")  # pragma: no cover


# ---------------------------------------------------------------------------
# Interrupts: SIGINT / SIGTERM become an exception the drivers cannot swallow
# ---------------------------------------------------------------------------
class RunInterrupted(BaseException):
    """The run was stopped by a signal (SIGINT: Ctrl-C; SIGTERM: timeout, a batch scheduler, docker stop).

    A ``BaseException`` (like ``KeyboardInterrupt``), so the drivers' per-model
    ``except Exception`` handlers do not take it for a model failure.
    ``exit_status`` is the shell convention 128 + signal number (130, 143).
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = int(signum)

    @property
    def signame(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:  # pragma: no cover
            return f"signal {self.signum}"

    @property
    def exit_status(self) -> int:
        return 128 + self.signum

    def __str__(self) -> str:
        return f"interrupted by {self.signame}"


_PENDING: list[int] = []  # signals received inside interrupts_raise(), first first


def pending_interrupt() -> int | None:
    """The signal number that interrupted the run, if one did (also when a library swallowed the exception)."""
    return _PENDING[0] if _PENDING else None


@contextlib.contextmanager
def signal_handlers_kept(signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Put the Python handlers of ``signals`` back after the block (``import gmsh`` sets SIGINT to SIG_DFL)."""
    saved = {sig: signal.getsignal(sig) for sig in signals}
    try:
        yield
    finally:
        for sig, handler in saved.items():
            if handler is not None:
                try:
                    signal.signal(sig, handler)
                except ValueError:  # not the main thread
                    pass


@contextlib.contextmanager
def interrupts_raise(signals: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Within the block, each of ``signals`` raises :class:`RunInterrupted`; the previous handlers come back after.

    Outside the main thread (where Python cannot set handlers) this does nothing.
    """
    def handler(signum, frame):  # noqa: ARG001 - signal API
        _PENDING.append(signum)
        raise RunInterrupted(signum)

    _PENDING.clear()
    saved = {}
    try:
        for sig in signals:
            saved[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread
        for sig, previous in saved.items():
            signal.signal(sig, previous)
        saved = {}
    try:
        yield
    finally:
        for sig, previous in saved.items():
            signal.signal(sig, previous if previous is not None else signal.SIG_DFL)


def git_info(root: Path = REPO_ROOT) -> dict[str, Any]:
    """Commit and dirty flag of the source tree (``unknown`` outside a git checkout)."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=10, check=True).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return {"commit": "unknown", "dirty": None}
    return {"commit": commit, "dirty": dirty}


class SeriesWriter:
    """A CSV file written one row at a time (flushed, so a crashed run keeps its rows).

    The header is the keys of the first row; later rows must have the same keys.
    """

    def __init__(self, path: Path | None):
        self.path = path
        self._fh = None
        self._writer = None
        self._columns: list[str] | None = None
        self.rows = 0

    def append(self, row: Mapping[str, Any]) -> None:
        if self._columns is None:
            self._columns = list(row)
            if self.path is not None:
                self._fh = open(self.path, "w", newline="")
                self._writer = csv.writer(self._fh)
                self._writer.writerow(self._columns)
        if list(row) != self._columns:
            raise ValueError(f"{self.path}: row keys {list(row)} differ from the header {self._columns}")
        if self._writer is not None:
            self._writer.writerow([_csv_value(row[c]) for c in self._columns])
            self._fh.flush()
        self.rows += 1

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _csv_value(value: Any) -> Any:
    if isinstance(value, float):
        return repr(value)
    if hasattr(value, "item"):  # numpy scalar
        return _csv_value(value.item())
    return value


class Progress:
    """Progress of one continuation: a tqdm bar on a terminal, else a log line every ~10 % or 30 s."""

    def __init__(self, total: float, desc: str, log: logging.Logger, bar: bool, enabled: bool = True):
        self.total = float(total)
        self.desc = desc
        self.log = log
        self.enabled = enabled
        self.value = 0.0
        self._bar = None
        self._last_fraction = 0.0
        self._last_time = time.monotonic()
        if enabled and bar:
            try:
                from tqdm import tqdm
            except ImportError:  # plain /usr/bin/python3 without the venv
                tqdm = None
            if tqdm is not None:
                self._bar = tqdm(total=self.total, desc=desc, file=sys.stderr, leave=True,
                                 dynamic_ncols=True, bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} [{elapsed}<{remaining}]")

    def update_to(self, value: float) -> None:
        """Set the progress to ``value`` (same units as ``total``)."""
        self.value = float(value)
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.update(max(0.0, min(self.value, self.total)) - self._bar.n)
            return
        fraction = self.value / self.total if self.total > 0 else 1.0
        now = time.monotonic()
        if fraction - self._last_fraction >= 0.1 or now - self._last_time >= 30.0:
            self.log.info("%s: %.0f%% (%.4g / %.4g)", self.desc, 100 * fraction, self.value, self.total)
            self._last_fraction, self._last_time = fraction, now

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class Run:
    """One run directory and what drivers need to fill it.

    ``path`` is the directory; ``config`` the validated config; ``log`` the
    logger drivers write to. Use :meth:`series` for per-step CSVs,
    :meth:`fields_dir` and :meth:`want_fields` for 3D output and
    :meth:`progress` for progress reporting.
    """

    def __init__(self, path: Path, config, *, show_progress: bool = True, comm=None):
        self.comm = comm if comm is not None else _comm()
        self.rank = self.comm.rank if self.comm is not None else 0
        self.size = self.comm.size if self.comm is not None else 1
        self.is_root = self.rank == 0
        self.path = Path(path)
        self.config = config
        self.log = logging.getLogger("constrict.run")
        self.show_progress = show_progress
        self._series: dict[str, SeriesWriter] = {}
        self._start = _now()
        self._t0 = time.perf_counter()
        self.metadata: dict[str, Any] = {}

    # -- lifecycle -------------------------------------------------------------
    def create(self) -> None:
        """Create the directory and write config.toml and metadata.json (status "running")."""
        if self.is_root:
            self.path.mkdir(parents=True, exist_ok=True)  # made by choose_run_path already (atomically)
            (self.path / "config.toml").write_text(dump_toml(
                self.config, header=f"Resolved config of run {self.path.name} (config '{self.config.name}');\n"
                                    f"re-run with: constrict run {self.path / 'config.toml'}"))
        self.metadata = self._initial_metadata()
        self._write_metadata()
        if self.comm is not None:
            self.comm.barrier()

    def _initial_metadata(self) -> dict[str, Any]:
        meta: dict[str, Any] = {
            "config": self.config.name,
            "kind": self.config.study.kind,
            "status": "running",
            "error": None,
            "start_time": self._start.isoformat(timespec="seconds"),
            "end_time": None,
            "wall_time_s": None,
            "git": git_info() if self.is_root else {},
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "hostname": socket.gethostname(),
            "mpi_size": self.size,
            "pid": os.getpid(),
            "argv": sys.argv,
        }
        try:  # lazily: importing compat imports dolfinx; versions() imports gmsh, which resets SIGINT
            from constrict.compat import versions

            with signal_handlers_kept():
                meta["versions"] = versions()
        except Exception as exc:  # noqa: BLE001 - metadata must never stop a run
            meta["versions"] = {"error": f"{type(exc).__name__}: {exc}"}
        try:
            import constrict

            meta["versions"]["constrict"] = constrict.__version__
        except Exception:  # noqa: BLE001
            pass
        return meta

    def _write_metadata(self) -> None:
        if self.is_root:
            tmp = self.path / "metadata.json.tmp"
            tmp.write_text(json.dumps(self.metadata, indent=2, default=str) + "\n")
            os.replace(tmp, self.path / "metadata.json")

    def finish(self, status: str = "ok", error: str | None = None, **extra: Any) -> None:
        """Close the series and record the end of the run in metadata.json."""
        for writer in self._series.values():
            writer.close()
        end = _now()
        self.metadata.update(status=status, error=error, end_time=end.isoformat(timespec="seconds"),
                             wall_time_s=round(time.perf_counter() - self._t0, 3), **extra)
        self._write_metadata()

    # -- driver API --------------------------------------------------------------
    def series(self, name: str) -> SeriesWriter:
        """The CSV ``series_<name>.csv`` (created on first use; one per name)."""
        if name not in self._series:
            self._series[name] = SeriesWriter(self.path / f"series_{name}.csv" if self.is_root else None)
        return self._series[name]

    def fields_dir(self) -> Path:
        """``fields/`` (created on rank 0)."""
        path = self.path / "fields"
        if self.is_root:
            path.mkdir(exist_ok=True)
        if self.comm is not None:
            self.comm.barrier()
        return path

    def figures_dir(self) -> Path:
        path = self.path / "figures"
        if self.is_root:
            path.mkdir(exist_ok=True)
        return path

    def want_fields(self, step: int, last: bool) -> bool:
        """Whether to write 3D fields at ``step`` (``output.fields``, every ``output.every`` steps)."""
        out = self.config.output
        if not out.fields:
            return False
        if out.every == 0:
            return last
        return last or step % out.every == 0

    @contextlib.contextmanager
    def progress(self, total: float, desc: str) -> Iterator[Progress]:
        """Context manager yielding a :class:`Progress`; the bar is closed whatever happens."""
        bar = self.is_root and self.show_progress and sys.stderr.isatty()
        prog = Progress(total, desc, self.log, bar=bar, enabled=self.is_root and self.show_progress)
        try:
            yield prog
        finally:
            prog.close()

    def write_json(self, name: str, data: Any) -> Path:
        path = self.path / name
        if self.is_root:
            path.write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
        return path


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return str(value)
