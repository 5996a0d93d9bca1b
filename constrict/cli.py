"""The ``constrict`` command: run a study config, list the shipped ones, re-plot a run.

::

    constrict run CONFIG [--set SECTION.KEY=VALUE ...] [--outdir DIR]
    constrict list
    constrict show CONFIG [--set ...]      # the resolved config, as run would write it
    constrict plot RUN_DIR
    constrict movie RUN_DIR                # 3D pictures and a movie of the run's fields (pyvista)

CONFIG is a path or the name of a shipped config (``constrict list``).
Bad input (a config that does not validate, an unknown config, a used
``--outdir``) prints one line ``constrict: error: ...`` on stderr and exits
with status 2 before anything is created. A run that fails keeps its
directory, records ``"status": "failed"`` and the error in metadata.json and
exits with status 1.

Logging is configured here and only here (rank 0): to stderr (``-v`` debug,
``-q`` warnings only) and to ``run.log`` in the run directory.
"""
from __future__ import annotations

import argparse
import importlib
import logging
import sys
from pathlib import Path
from typing import Sequence

from constrict.config import STUDY_KINDS, ConfigError, dump_toml, list_configs, load_config, one_line

logger = logging.getLogger("constrict.cli")

#: loggers of the project's packages; the CLI sets their level (third-party ones stay at WARNING)
PROJECT_LOGGERS = ("constrict", "studies", "solvers", "geometry", "weakforms")
LOG_FORMAT_FILE = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"
LOG_FORMAT_STDERR = "%(levelname)s %(name)s: %(message)s"


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (``constrict: error: ...``) and exit status 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UsageError(f"{message} (see `{self.prog} --help`)")


class _ShortFormatter(logging.Formatter):
    """Drops tracebacks: they go to run.log only (and to stderr with -v)."""

    def __init__(self, fmt: str, keep_traceback: bool):
        super().__init__(fmt)
        self.keep_traceback = keep_traceback

    def format(self, record: logging.LogRecord) -> str:
        if self.keep_traceback:
            return super().format(record)
        saved = record.exc_info, record.exc_text
        record.exc_info, record.exc_text = None, None
        try:
            return super().format(record)
        finally:
            record.exc_info, record.exc_text = saved


class _StderrHandler(logging.StreamHandler):
    """Writes through ``tqdm.write`` on a terminal so log lines do not break a progress bar.

    Records logged with ``extra={"file_only": True}`` are left to run.log.
    """

    def __init__(self):
        super().__init__(sys.stderr)
        self.addFilter(lambda record: not getattr(record, "file_only", False))
        self._tqdm_write = None
        if sys.stderr.isatty():
            try:
                from tqdm import tqdm

                self._tqdm_write = tqdm.write
            except ImportError:
                pass

    def emit(self, record: logging.LogRecord) -> None:
        if self._tqdm_write is None:
            return super().emit(record)
        try:
            self._tqdm_write(self.format(record), file=sys.stderr)
        except Exception:  # noqa: BLE001
            self.handleError(record)


class _LoggingSetup:
    """Handlers and levels set by the CLI, undone by :meth:`close` (so in-process calls leave no trace)."""

    def __init__(self, verbosity: int, is_root: bool):
        self.verbosity = verbosity
        self.handlers: list[logging.Handler] = []
        self.saved_levels = {name: logging.getLogger(name).level for name in PROJECT_LOGGERS}
        level = {-1: logging.WARNING, 0: logging.INFO}.get(verbosity, logging.DEBUG)
        root = logging.getLogger()
        if is_root:
            handler = _StderrHandler()
            handler.setLevel(level)
            handler.setFormatter(_ShortFormatter(LOG_FORMAT_STDERR, keep_traceback=verbosity > 0))
            self._add(handler)
        else:
            self._add(logging.NullHandler())
        self.is_root = is_root
        for name in PROJECT_LOGGERS:
            logging.getLogger(name).setLevel(logging.DEBUG if verbosity > 0 else logging.INFO)
        self.root = root

    def _add(self, handler: logging.Handler) -> None:
        logging.getLogger().addHandler(handler)
        self.handlers.append(handler)

    def add_file(self, path: Path) -> None:
        """Log to ``path`` too (rank 0), debug with -v else info, tracebacks included."""
        if not self.is_root:
            return
        handler = logging.FileHandler(path, encoding="utf-8")
        handler.setLevel(logging.DEBUG if self.verbosity > 0 else logging.INFO)
        handler.setFormatter(logging.Formatter(LOG_FORMAT_FILE))
        self._add(handler)

    def close(self) -> None:
        root = logging.getLogger()
        for handler in self.handlers:
            root.removeHandler(handler)
            handler.close()
        for name, level in self.saved_levels.items():
            logging.getLogger(name).setLevel(level)


def build_parser() -> argparse.ArgumentParser:
    common = _Parser(add_help=False)
    verbosity = common.add_mutually_exclusive_group()
    verbosity.add_argument("-v", "--verbose", action="store_const", const=1, dest="verbosity", default=0,
                           help="debug messages on stderr and in run.log; tracebacks on stderr")
    verbosity.add_argument("-q", "--quiet", action="store_const", const=-1, dest="verbosity",
                           help="warnings and errors only; no progress bar")

    parser = _Parser(prog="constrict", parents=[common],
                     description="Helfrich membrane neck constriction: run studies described by TOML configs.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p_run = sub.add_parser("run", parents=[common], help="run a study config into a new run directory",
                           description="Run a study config into runs/<config>-<YYYYmmdd-HHMMSS>/ (or --outdir).")
    p_run.add_argument("config", metavar="CONFIG", help="a config file, or the name of a shipped config (see `constrict list`)")
    p_run.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override one config key; VALUE is read as TOML (20, 1e-3, true, [\"axisym\"], "
                            "reservoir); repeatable")
    p_run.add_argument("--outdir", metavar="DIR", help="run directory (must not exist, or be empty)")

    sub.add_parser("list", parents=[common], help="list the shipped configs (name, kind, title)")

    p_show = sub.add_parser("show", parents=[common], help="print the resolved config (defaults filled, overrides applied)")
    p_show.add_argument("config", metavar="CONFIG")
    p_show.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")

    p_plot = sub.add_parser("plot", parents=[common], help="redraw the figures and summary of a finished run")
    p_plot.add_argument("run_dir", metavar="RUN_DIR")

    p_movie = sub.add_parser("movie", parents=[common], help="3D pictures and a movie of a run's field files (pyvista)")
    p_movie.add_argument("run_dir", metavar="RUN_DIR")
    return parser


def _driver(cfg):
    module = STUDY_KINDS[cfg.study.kind].driver
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise UsageError(f"study.kind = \"{cfg.study.kind}\": cannot import its driver {module}: {exc}") from exc


def _comm():
    try:
        from mpi4py import MPI
    except ImportError:  # pragma: no cover
        return None
    return MPI.COMM_WORLD


def cmd_list(args, out) -> int:
    rows = list_configs()
    width = max([len(r[0]) for r in rows] + [4])
    kind_width = max([len(r[1]) for r in rows] + [4])
    print(f"{'NAME':<{width}}  {'KIND':<{kind_width}}  TITLE", file=out)
    for name, kind, title in rows:
        print(f"{name:<{width}}  {kind:<{kind_width}}  {title}", file=out)
    return 0


def cmd_show(args, out) -> int:
    cfg = load_config(args.config, args.overrides)
    out.write(dump_toml(cfg, header=f"config '{cfg.name}', resolved"))
    return 0


def cmd_movie(args, out) -> int:
    """Frames, last 3D picture and movie of every field series of a run (constrict.render)."""
    run_dir = Path(args.run_dir)
    if not (run_dir / "config.toml").is_file():
        raise UsageError(f"{run_dir}: not a run directory (no config.toml)")
    cfg = load_config(run_dir / "config.toml")
    from constrict.render import RenderUnavailable

    try:
        written = _driver(cfg).movie(run_dir, cfg)
    except (RenderUnavailable, FileNotFoundError) as exc:
        raise UsageError(f"{run_dir}: {exc}") from None
    for path in written:
        print(f"written: {path}", file=out)
    return 0


def cmd_plot(args, out) -> int:
    """Redraw figures/ and summary.json from the CSVs; a broken or read-only run directory is a one-line error.

    The figures are drawn into a staging folder and moved in only when all of
    them succeeded (:func:`constrict.plotting.redraw`): nothing is written half-way.
    """
    run_dir = Path(args.run_dir)
    if not (run_dir / "config.toml").is_file():
        raise UsageError(f"{run_dir}: not a run directory (no config.toml)")
    config_path = run_dir / "config.toml"
    try:
        cfg = load_config(config_path)
    except ConfigError as exc:
        message = str(exc)
        raise UsageError(message if message.startswith(str(config_path)) else f"{config_path}: {message}") from None
    driver = _driver(cfg)
    from constrict.plotting import redraw

    try:
        redraw(run_dir, lambda stage: driver.plot(stage, cfg))
    except OSError as exc:
        where = exc.filename or run_dir
        raise UsageError(f"{where}: cannot write the figures: {exc.strerror or exc}") from None
    except Exception as exc:  # noqa: BLE001 - a broken run directory: damaged CSV, missing column...
        logger.debug("plot failed", exc_info=True)
        raise UsageError(f"{run_dir}: cannot redraw, nothing written: {str(exc) or type(exc).__name__}") from None
    print(f"figures: {run_dir / 'figures'}", file=out)
    return 0


def cmd_run(args, out, logs: _LoggingSetup) -> int:
    from constrict.rundir import Run, RunDirError, RunInterrupted, choose_run_path, interrupts_raise

    cfg = load_config(args.config, args.overrides)  # every check before anything is created
    driver = _driver(cfg)
    comm = _comm()
    # SIGINT/SIGTERM raise RunInterrupted from here on (also while choosing the path): the
    # run is recorded as interrupted, the drivers write what they can, exit status 128 + signal
    with interrupts_raise():
        path = error = None
        if comm is None or comm.rank == 0:
            try:
                path = choose_run_path(cfg.name, args.outdir)
            except RunDirError as exc:
                error = str(exc)
        if comm is not None and comm.size > 1:
            path, error = comm.bcast((path, error), root=0)
        if error:
            raise UsageError(error)

        run = Run(path, cfg, show_progress=args.verbosity >= 0, comm=comm)
        try:
            try:
                run.create()
            except OSError as exc:
                raise UsageError(f"{run.path}: cannot create the run directory: {exc.strerror or exc}") from None
            logs.add_file(run.path / "run.log")
            logger.info("run directory %s (config %s, %d MPI process%s)", run.path, cfg.name, run.size,
                        "es" if run.size > 1 else "")
            try:
                summary = driver.run(cfg, run)
            except (RunInterrupted, KeyboardInterrupt):
                raise
            except Exception as exc:  # noqa: BLE001 - recorded in metadata.json, traceback in run.log
                if _pending_signal() is not None:  # a library turned the interrupt into an error
                    raise RunInterrupted(_pending_signal()) from exc
                message = f"{type(exc).__name__}: {exc}" if not str(exc) else str(exc)
                # stderr gets the one-line error below; run.log the traceback
                logger.error("run failed: %s", message, exc_info=True, extra={"file_only": True})
                run.finish("failed", error=message)
                if run.is_root:
                    _print_locations(run, cfg, out)
                    print(f"constrict: error: run failed: {message.splitlines()[0] if message else ''} "
                          f"(see {run.path / 'run.log'})", file=sys.stderr)
                return 1
            run.finish("ok")
        except (RunInterrupted, KeyboardInterrupt) as exc:
            return _interrupted(run, cfg, exc, out)
    if run.is_root:
        _print_locations(run, cfg, out)
        if isinstance(summary, dict) and summary.get("models"):
            for model, s in summary["models"].items():
                print(f"{model:>6s}: final height {s['final_height_nm']:.4g} nm, force {s['final_force_pN']:.4g} pN "
                      f"= {s['final_force_over_plateau']:.3f} f0 (f0 = {summary['plateau_force_pN']:.4g} pN)",
                      file=out)
    return 0


def _pending_signal():
    from constrict.rundir import pending_interrupt

    return pending_interrupt()


def _interrupted(run, cfg, exc: BaseException, out) -> int:
    """Record an interrupted run (metadata, log, stderr); return 128 + the signal number."""
    import signal

    signum = getattr(exc, "signum", None) or _pending_signal() or int(signal.SIGINT)
    name = signal.Signals(signum).name
    # a second signal while the metadata is written must not leave it half-done
    saved = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)} if _main_thread() else {}
    try:
        logger.error("interrupted by %s", name, extra={"file_only": True})
        if run.metadata:  # created: record it (else nothing was written yet)
            run.finish("interrupted", error=f"interrupted by {name}", signal=name)
        if run.is_root:
            _print_locations(run, cfg, out)
            print(f"constrict: interrupted by {name} (run directory {run.path}, status \"interrupted\")",
                  file=sys.stderr)
    finally:
        for s, previous in saved.items():
            signal.signal(s, previous)
    return 128 + signum


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()


def _print_locations(run, cfg, out) -> None:
    """Where the results are (stdout, so `make run` shows them even with -q)."""
    print(f"run directory: {run.path}", file=out)
    if (run.path / "figures").is_dir():
        print(f"figures:       {run.path / 'figures'}", file=out)
    for series in sorted((run.path / "fields").glob("*.xdmf")) + sorted((run.path / "fields").glob("*.pvd")):
        print(f"fields:        {series} (open in ParaView)", file=out)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``constrict``; returns the exit status."""
    out = sys.stdout
    try:
        args = build_parser().parse_args(argv)
    except UsageError as exc:
        print(f"constrict: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    comm = _comm() if args.command == "run" else None
    is_root = comm is None or comm.rank == 0
    logs = _LoggingSetup(args.verbosity, is_root)
    try:
        if args.command == "run":
            return cmd_run(args, out, logs)
        if args.command == "list":
            return cmd_list(args, out)
        if args.command == "show":
            return cmd_show(args, out)
        if args.command == "movie":
            return cmd_movie(args, out)
        if args.command == "plot":
            return cmd_plot(args, out)
        raise UsageError(f"unknown command {args.command!r}")  # pragma: no cover
    except (ConfigError, UsageError) as exc:
        if is_root:
            print(f"constrict: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    finally:
        logs.close()


def _entry() -> None:  # pragma: no cover
    sys.exit(main())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
