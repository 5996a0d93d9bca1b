"""Studies as data: TOML configs loaded into frozen dataclasses, validated on load.

A config file has one table per section (``[study]``, ``[membrane]``, ...).
Every field of every section is declared once below with its type, units,
allowed range or choices and a one-line doc (:func:`param`); loading checks
each value against that declaration and raises :class:`ConfigError` with a
one-line message naming the dotted key and what is allowed, e.g.::

    membrane.kappa = -1.0: must be > 0 (pN·nm)
    geometry.radius: unknown key; allowed: patch_radius, hole_radius, edge

Missing sections and keys take their defaults. ``--set a.b=v`` overrides
(:func:`parse_override`) are applied to the raw TOML table before
validation, so they give the same errors. ``study.kind`` selects the schema
and the driver module through :data:`STUDY_KINDS`.

This module imports neither dolfinx nor numpy: ``constrict list`` and the
validation of a bad config must be fast.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

__all__ = [
    "ConfigError",
    "param",
    "STUDY_KINDS",
    "StudyKind",
    "TubePullingConfig",
    "NeckConstrictionConfig",
    "load_config",
    "resolve_config_path",
    "shipped_configs",
    "list_configs",
    "parse_override",
    "config_to_dict",
    "dump_toml",
]


class ConfigError(ValueError):
    """A config (file or ``--set`` override) that does not validate. The message is one line."""


# ---------------------------------------------------------------------------
# Field declarations
# ---------------------------------------------------------------------------
def param(
    default: Any,
    *,
    type: type,  # noqa: A002 - the declared value type: float, int, bool, str or list
    units: str = "",
    doc: str = "",
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: Sequence[str] | None = None,
):
    """A dataclass field carrying its validation metadata.

    ``type`` is one of ``float`` (ints are accepted and converted; bools are
    not), ``int``, ``bool``, ``str`` or ``list`` (a non-empty list of distinct
    strings out of ``choices``). ``gt/ge/lt/le`` bound numbers; ``choices``
    restricts strings and list items.
    """
    meta = dict(type=type, units=units, doc=doc, gt=gt, ge=ge, lt=lt, le=le,
                choices=tuple(choices) if choices is not None else None)
    if isinstance(default, list):
        return field(default_factory=lambda: tuple(default), metadata=meta)
    return field(default=default, metadata=meta)


def _fmt(value: Any) -> str:
    """A value written as it would be in TOML (for error messages)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{table}"
    return repr(value)


def _range_text(meta: Mapping[str, Any]) -> str:
    """Human text of the allowed values of a field, e.g. ``> 0 (pN·nm)``."""
    parts = []
    lo = ("> ", meta["gt"]) if meta["gt"] is not None else (">= ", meta["ge"]) if meta["ge"] is not None else None
    hi = ("< ", meta["lt"]) if meta["lt"] is not None else ("<= ", meta["le"]) if meta["le"] is not None else None
    if lo and hi:
        left = "(" if lo[0] == "> " else "["
        right = ")" if hi[0] == "< " else "]"
        parts.append(f"in {left}{lo[1]:g}, {hi[1]:g}{right}")
    elif lo:
        parts.append(f"{lo[0].strip()} {lo[1]:g}")
    elif hi:
        parts.append(f"{hi[0].strip()} {hi[1]:g}")
    text = " ".join(parts)
    if meta["units"]:
        text = f"{text} ({meta['units']})" if text else f"({meta['units']})"
    return text


_TYPE_NAMES = {float: "a number", int: "an integer", bool: "true or false", str: "a string",
               list: "a list of strings"}


def _check_value(key: str, value: Any, meta: Mapping[str, Any]) -> Any:
    """Validate one value against its declaration; return it normalised (float, tuple...)."""
    kind = meta["type"]
    choices = meta["choices"]
    rng = _range_text(meta)

    def fail(what: str) -> ConfigError:
        return ConfigError(f"{key} = {_fmt(value)}: {what}")

    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise fail(f"must be a number{' ' + rng if rng else ''}")
        value = float(value)
        if not math.isfinite(value):
            raise fail(f"must be finite{' ' + rng if rng else ''}")
    elif kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise fail(f"must be an integer{' ' + rng if rng else ''}")
    elif kind is bool:
        if not isinstance(value, bool):
            raise fail("must be true or false")
    elif kind is str:
        if not isinstance(value, str):
            raise fail("must be a string" + (f", one of {_fmt(list(choices))}" if choices else ""))
        if choices and value not in choices:
            raise fail("must be one of " + ", ".join(_fmt(c) for c in choices))
    elif kind is list:
        allowed = f"a non-empty list of distinct items out of {_fmt(list(choices))}"
        if not isinstance(value, (list, tuple)) or not value:
            raise fail(f"must be {allowed}")
        if any(not isinstance(v, str) or v not in choices for v in value) or len(set(value)) != len(value):
            raise fail(f"must be {allowed}")
        value = tuple(value)
    else:  # pragma: no cover - a declaration error, not a user error
        raise TypeError(f"{key}: unsupported declared type {kind!r}")

    if kind in (float, int):
        for bound, ok in (("gt", lambda b: value > b), ("ge", lambda b: value >= b),
                          ("lt", lambda b: value < b), ("le", lambda b: value <= b)):
            b = meta[bound]
            if b is not None and not ok(b):
                raise fail(f"must be {rng}")
    return value


# ---------------------------------------------------------------------------
# The tube-pulling schema
# ---------------------------------------------------------------------------
MODELS = ("axisym", "3d")


@dataclass(frozen=True)
class StudySection:
    """What is run: the kind selects the driver, ``models`` which models it runs."""

    kind: str = param("tube_pulling", type=str, choices=("tube_pulling",),
                      doc="study kind; selects the schema and the driver module")
    title: str = param("Tether pulled from a flat patch", type=str, doc="free text, shown by `constrict list`")
    models: tuple = param(["axisym", "3d"], type=list, choices=MODELS,
                          doc='models to run: a non-empty subset of "axisym", "3d"')


@dataclass(frozen=True)
class MembraneSection:
    """Helfrich parameters, standard convention W = (κ/2)(2H − C0)² + κ_G K (model.md §1)."""

    kappa: float = param(20.0, type=float, units="pN·nm", gt=0.0,
                         doc="bending modulus κ, standard convention (κ/2)(2H−C0)²")
    kappa_gauss: float = param(0.0, type=float, units="pN·nm", doc="Gaussian modulus κ_G, any real")
    spontaneous_curvature: float = param(0.0, type=float, units="1/nm", doc="spontaneous curvature C0")
    sigma: float = param(0.1, type=float, units="pN/nm", gt=0.0, doc="edge (boundary) tension σ")


@dataclass(frozen=True)
class GeometrySection:
    """The reference flat annulus: patch (outer) radius and the small pulling hole."""

    patch_radius: float = param(20.0, type=float, units="nm", gt=0.0, doc="outer radius of the flat patch")
    hole_radius: float = param(0.2, type=float, units="nm", gt=0.0,
                               doc="radius of the hole where the tether is pulled; < patch_radius")
    edge: str = param("traction", type=str, choices=("traction", "reservoir"),
                      doc='"traction": edge free under tension σ, fixed material area (the 3D model); '
                          '"reservoir": edge radius fixed, area free (axisym only)')


@dataclass(frozen=True)
class LoadingSection:
    """How the tether is pulled: by the tip height or by the axial force."""

    control: str = param("height", type=str, choices=("height", "force"),
                         doc='"height": tip height prescribed; "force": axial force prescribed')
    height_max: float = param(10.0, type=float, units="nm", gt=0.0, doc="final tip height (height control)")
    force_max: float = param(12.0, type=float, units="pN", gt=0.0, doc="final axial force (force control)")


@dataclass(frozen=True)
class AxisymSection:
    """The axisymmetric shape equations (scipy solve_bvp) and their continuation."""

    points: int = param(200, type=int, ge=2, doc="number of continuation points")
    tol: float = param(1e-8, type=float, gt=0.0, le=1e-2, doc="solve_bvp tolerance")


@dataclass(frozen=True)
class FemSection:
    """The 3D FEniCSx fluid-shell model: mesh, stabilisation, Newton and step control."""

    mesh_size: float = param(1.0, type=float, units="nm", gt=0.0,
                             doc="target element size on the 3D surface at the outer edge")
    hole_mesh_size: float = param(0.05, type=float, units="nm", gt=0.0,
                                  doc="element size at the hole edge; <= mesh_size")
    penalty_alpha: float = param(8.0, type=float, gt=0.0, doc="C0 interior-penalty α")
    shear_modulus: float = param(1.0, type=float, units="pN/nm", ge=0.0,
                                 doc="shear stabilisation modulus μ (updated reference: the last converged state)")
    relax_passes: int = param(2, type=int, ge=0, le=50,
                              doc="re-solves per step with the reference moved to the current state (removes the shear bias)")
    quadrature_degree: int = param(6, type=int, ge=2, le=12, doc="quadrature degree of every form")
    initial_step: float = param(0.5, type=float, units="nm or pN", gt=0.0,
                                doc="first continuation step (nm under height control, pN under force control)")
    min_step: float = param(1e-3, type=float, units="nm or pN", gt=0.0,
                            doc="smallest step before giving up; < initial_step")
    max_step: float = param(2.0, type=float, units="nm or pN", gt=0.0, doc="largest step; >= initial_step")
    max_failures: int = param(6, type=int, ge=1, doc="consecutive failed steps before giving up")
    newton_rtol: float = param(1e-10, type=float, gt=0.0, doc="Newton relative residual tolerance")
    newton_atol: float = param(1e-6, type=float, gt=0.0, doc="Newton absolute residual tolerance")
    newton_max_it: int = param(12, type=int, ge=1, doc="Newton iterations per step")


@dataclass(frozen=True)
class OutputSection:
    """What goes into the run directory."""

    every: int = param(1, type=int, ge=0, doc="write 3D fields every N steps; 0 = last step only")
    fields: bool = param(True, type=bool, doc="write 3D fields (fields/*.vtu + .pvd) at all")
    figures: bool = param(True, type=bool, doc="draw figures/*.png at the end of the run")


@dataclass(frozen=True)
class TubePullingConfig:
    """A tube-pulling study: a tether pulled from a flat patch (model.md §2, axisym 5 and 3D 1)."""

    study: StudySection = field(default_factory=StudySection)
    membrane: MembraneSection = field(default_factory=MembraneSection)
    geometry: GeometrySection = field(default_factory=GeometrySection)
    loading: LoadingSection = field(default_factory=LoadingSection)
    axisym: AxisymSection = field(default_factory=AxisymSection)
    fem: FemSection = field(default_factory=FemSection)
    output: OutputSection = field(default_factory=OutputSection)
    name: str = field(default="config", compare=False)  # the config's name (file stem), not a TOML key

    def check(self) -> None:
        """Cross-field rules, each a one-line :class:`ConfigError`."""
        g, f = self.geometry, self.fem
        if g.hole_radius >= g.patch_radius:
            raise ConfigError(f"geometry.hole_radius = {g.hole_radius:g} must be < "
                              f"geometry.patch_radius = {g.patch_radius:g} (nm)")
        if g.edge == "reservoir" and "3d" in self.study.models:
            raise ConfigError(f'geometry.edge = "reservoir" is axisym only: remove "3d" from '
                              f"study.models = {_fmt(list(self.study.models))} or use edge = \"traction\"")
        if f.hole_mesh_size > f.mesh_size:
            raise ConfigError(f"fem.hole_mesh_size = {f.hole_mesh_size:g} must be <= "
                              f"fem.mesh_size = {f.mesh_size:g} (nm)")
        if f.min_step >= f.initial_step:
            raise ConfigError(f"fem.min_step = {f.min_step:g} must be < fem.initial_step = {f.initial_step:g}")
        if f.max_step < f.initial_step:
            raise ConfigError(f"fem.max_step = {f.max_step:g} must be >= fem.initial_step = {f.initial_step:g}")


# ---------------------------------------------------------------------------
# The neck-constriction schema (axisymmetric collar constriction, issue #3)
# ---------------------------------------------------------------------------
NECK_CASES = ("cap", "tube", "base", "tubule_cap", "tubule_tube", "tubule_base")


@dataclass(frozen=True)
class NeckStudySection:
    """What is run: which constriction cases (one curve each)."""

    kind: str = param("neck_constriction", type=str, choices=("neck_constriction",),
                      doc="study kind; selects the schema and the driver module")
    title: str = param("Axisymmetric neck constriction", type=str, doc="free text, shown by `constrict list`")
    cases: tuple = param(["cap", "tube", "base"], type=list, choices=NECK_CASES,
                         doc="cases: cap, tube, base (local shapes) and tubule_cap/tube/base (whole tubule)")


@dataclass(frozen=True)
class NeckMembraneSection:
    """Helfrich parameters, standard convention (κ/2)(2H)²: the study's κ = 320 is 160 here (model.md §1)."""

    kappa: float = param(160.0, type=float, units="pN·nm", gt=0.0, doc="bending modulus κ, standard convention")
    sigma: float = param(0.2, type=float, units="pN/nm", gt=0.0, doc="boundary tension σ")


@dataclass(frozen=True)
class NeckGeometrySection:
    """Reference shapes of the cases (model.md §2, axisym 1-4)."""

    radius: float = param(20.0, type=float, units="nm", gt=0.0, doc="cap (hemisphere) and tube radius R")
    tube_length: float = param(100.0, type=float, units="nm", gt=0.0, doc="tube length between clamped ends")
    tube_tension: str = param("reservoir", type=str, choices=("reservoir", "area"),
                              doc='tube: "reservoir" (λ = σ at the ends, area free) or "area" (area fixed, λ free)')
    base_height: float = param(80.0, type=float, units="nm", gt=0.0, doc="base: height of the tube end")
    outer_radius: float = param(60.0, type=float, units="nm", gt=0.0,
                                doc="base and tubule: radius of the flat edge")
    tubule_height: float = param(100.0, type=float, units="nm", gt=0.0, doc="whole tubule: height of the tip")
    tubule_height_mode: str = param("fixed", type=str, choices=("fixed", "free"),
                                    doc='whole tubule: tip height "fixed" (force unknown) or "free" (force kept)')
    hole_radius: float = param(0.2, type=float, units="nm", gt=0.0,
                               doc="tubule tip hole and cap pole hole radius; < radius")


@dataclass(frozen=True)
class CollarSection:
    """The collar: a tanh strip of pressure (study SI, f_pinch) and where each case puts it."""

    height: float = param(1.0, type=float, units="nm", gt=0.0, doc="strip height h (line load = pressure × h)")
    edge_width: float = param(0.25, type=float, units="nm", gt=0.0, doc="tanh edge width w")
    direction: str = param("radial", type=str, choices=("radial", "normal"),
                           doc='"radial" (the study\'s code) or "normal" (follower pressure)')
    cap_position: float = param(0.0, type=float, units="nm", ge=0.0,
                                doc="cap: arc length of the collar centre from the rim (0 = on the rim)")
    tube_position: float = param(50.0, type=float, units="nm", gt=0.0, doc="tube: height of the collar centre")
    base_position: float = param(12.5, type=float, units="nm", gt=0.0, doc="base: height of the collar centre")
    tubule_cap_position: float = param(90.0, type=float, units="nm", gt=0.0,
                                       doc="tubule_cap: height of the collar centre")
    tubule_tube_position: float = param(50.0, type=float, units="nm", gt=0.0,
                                        doc="tubule_tube: height of the collar centre")
    tubule_base_position: float = param(12.5, type=float, units="nm", gt=0.0,
                                        doc="tubule_base: height of the collar centre")


@dataclass(frozen=True)
class NeckContinuationSection:
    """Pseudo-arclength continuation in (collar radius, line load)."""

    radius_min: float = param(5.0, type=float, units="nm", gt=0.0, doc="stop when the collar radius reaches this")
    load_max: float = param(100.0, type=float, units="pN/nm", gt=0.0, doc="stop when |line load| reaches this")
    points: int = param(100, type=int, ge=10, doc="about this many points per curve")
    tol: float = param(1e-6, type=float, gt=0.0, le=1e-3, doc="solve_bvp tolerance")
    height_max: float = param(1e6, type=float, units="nm", gt=0.0,
                              doc="free-height tubule: stop when the tip height reaches this")


@dataclass(frozen=True)
class NeckOutputSection:
    """What goes into the run directory besides series_<case>.csv."""

    profile_every: int = param(10, type=int, ge=0,
                               doc="profiles (CSV + VTK surface) every N points; limit points and the last always; 0 = those only")
    fields: bool = param(True, type=bool, doc="write the revolved surfaces (fields/*.vtu + .pvd)")
    figures: bool = param(True, type=bool, doc="draw figures/*.png at the end of the run")


@dataclass(frozen=True)
class NeckConstrictionConfig:
    """Axisymmetric collar constriction of cap, tube, base and whole tubule (model.md §2, axisym 1-4)."""

    study: NeckStudySection = field(default_factory=NeckStudySection)
    membrane: NeckMembraneSection = field(default_factory=NeckMembraneSection)
    geometry: NeckGeometrySection = field(default_factory=NeckGeometrySection)
    collar: CollarSection = field(default_factory=CollarSection)
    continuation: NeckContinuationSection = field(default_factory=NeckContinuationSection)
    output: NeckOutputSection = field(default_factory=NeckOutputSection)
    name: str = field(default="config", compare=False)

    def check(self) -> None:
        """Cross-field rules, each a one-line :class:`ConfigError`."""
        g, c, k = self.geometry, self.collar, self.continuation
        if g.hole_radius >= g.radius:
            raise ConfigError(f"geometry.hole_radius = {g.hole_radius:g} must be < geometry.radius = {g.radius:g} (nm)")
        if g.outer_radius <= g.radius:
            raise ConfigError(f"geometry.outer_radius = {g.outer_radius:g} must be > geometry.radius = {g.radius:g} (nm)")
        if k.radius_min >= g.radius:
            raise ConfigError(f"continuation.radius_min = {k.radius_min:g} must be < geometry.radius = {g.radius:g} (nm)")
        for key, top, name in (("tube_position", g.tube_length, "geometry.tube_length"),
                               ("base_position", g.base_height, "geometry.base_height"),
                               ("tubule_cap_position", g.tubule_height, "geometry.tubule_height"),
                               ("tubule_tube_position", g.tubule_height, "geometry.tubule_height"),
                               ("tubule_base_position", g.tubule_height, "geometry.tubule_height")):
            value = getattr(c, key)
            if value >= top:
                raise ConfigError(f"collar.{key} = {value:g} must be < {name} = {top:g} (nm)")


@dataclass(frozen=True)
class StudyKind:
    """A registered study kind: its config schema and the module holding ``run(cfg, run)``."""

    schema: type
    driver: str  # importable module name with run(cfg, run) and plot(run_dir, cfg)


#: ``study.kind`` → schema and driver module.
STUDY_KINDS: dict[str, StudyKind] = {
    "tube_pulling": StudyKind(schema=TubePullingConfig, driver="studies.tube_pulling"),
    "neck_constriction": StudyKind(schema=NeckConstrictionConfig, driver="studies.neck_constriction"),
}


# ---------------------------------------------------------------------------
# Building a config from a raw table
# ---------------------------------------------------------------------------
def _sections(schema: type) -> dict[str, type]:
    return {f.name: f.default_factory().__class__ for f in dataclasses.fields(schema) if f.name != "name"}


def _build_section(name: str, cls: type, raw: Any):
    if not isinstance(raw, dict):
        raise ConfigError(f"{name} = {_fmt(raw)}: must be a table ([{name}])")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if key not in fields:
            raise ConfigError(f"{name}.{key}: unknown key; allowed: {', '.join(fields)}")
    values = {key: _check_value(f"{name}.{key}", raw[key], fields[key].metadata) for key in raw}
    return cls(**values)


def config_from_dict(raw: Mapping[str, Any], name: str = "config"):
    """Validate a raw (TOML-parsed) table and return the frozen config of its ``study.kind``."""
    study = raw.get("study", {})
    kind = study.get("kind", StudySection.kind) if isinstance(study, dict) else StudySection.kind
    if kind not in STUDY_KINDS:
        raise ConfigError(f"study.kind = {_fmt(kind)}: must be one of " + ", ".join(_fmt(k) for k in STUDY_KINDS))
    schema = STUDY_KINDS[kind].schema
    sections = _sections(schema)
    for sec in raw:
        if sec not in sections:
            raise ConfigError(f"{sec}: unknown section; allowed: {', '.join(sections)}")
    built = {sec: _build_section(sec, cls, raw.get(sec, {})) for sec, cls in sections.items()}
    cfg = schema(**built, name=name)
    cfg.check()
    return cfg


# ---------------------------------------------------------------------------
# Overrides
# ---------------------------------------------------------------------------
def parse_override(text: str) -> tuple[list[str], Any]:
    """Parse ``a.b=v`` into (["a", "b"], value); the value is read as TOML.

    ``membrane.kappa=20`` gives the int 20 (converted to float by validation),
    ``study.models=["axisym"]`` a list, ``geometry.edge=reservoir`` (not valid
    TOML) the bare string ``"reservoir"``.
    """
    key, sep, value_text = text.partition("=")
    key = key.strip()
    parts = key.split(".")
    if not sep or len(parts) != 2 or not all(p.strip() for p in parts):
        raise ConfigError(f"--set {text}: expected SECTION.KEY=VALUE, e.g. --set membrane.kappa=20")
    value_text = value_text.strip()
    try:
        value = tomllib.loads(f"v = {value_text}")["v"]
    except tomllib.TOMLDecodeError:
        if not value_text:
            raise ConfigError(f"--set {text}: missing value after '='") from None
        value = value_text  # a bare word: take it as a string
    return [p.strip() for p in parts], value


def apply_overrides(raw: dict[str, Any], overrides: Sequence[str]) -> dict[str, Any]:
    """Return a copy of ``raw`` with each ``a.b=v`` override set (before validation)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in raw.items()}
    for text in overrides:
        (section, key), value = parse_override(text)
        table = out.setdefault(section, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{section} = {_fmt(table)}: must be a table ([{section}])")
        table[key] = value
    return out


# ---------------------------------------------------------------------------
# Files
# ---------------------------------------------------------------------------
def shipped_config_dir() -> Path:
    """The folder of the configs shipped with the package (``studies/configs``)."""
    import studies

    return Path(studies.__file__).resolve().parent / "configs"


def shipped_configs() -> dict[str, Path]:
    """Shipped config name (file stem) → path, sorted by name."""
    return {p.stem: p for p in sorted(shipped_config_dir().glob("*.toml"))}


def resolve_config_path(name_or_path: str | Path) -> Path:
    """A config given as an existing path or as the name of a shipped config (``quick``)."""
    path = Path(name_or_path)
    if path.is_file():
        return path
    shipped = shipped_configs()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    raise ConfigError(f"config {str(name_or_path)!r}: not a file and not a shipped config "
                      f"(shipped: {', '.join(shipped) or 'none'})")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; syntax errors become a one-line :class:`ConfigError`."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {str(exc).splitlines()[0]}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None


def load_config(name_or_path: str | Path, overrides: Sequence[str] = ()):
    """Load, override and validate a config; returns the frozen dataclass of its kind."""
    path = resolve_config_path(name_or_path)
    raw = apply_overrides(read_toml(path), overrides)
    return config_from_dict(raw, name=path.stem)


def list_configs() -> list[tuple[str, str, str]]:
    """(name, kind, title) of every shipped config; an invalid one shows its error as title."""
    rows = []
    for name, path in shipped_configs().items():
        try:
            cfg = load_config(path)
            rows.append((name, cfg.study.kind, cfg.study.title))
        except ConfigError as exc:
            rows.append((name, "INVALID", str(exc)))
    return rows


# ---------------------------------------------------------------------------
# Writing the resolved config
# ---------------------------------------------------------------------------
def config_to_dict(cfg) -> dict[str, dict[str, Any]]:
    """The config as plain tables (lists for tuples), every default filled in."""
    out = {}
    for f in dataclasses.fields(cfg):
        if f.name == "name":
            continue
        section = getattr(cfg, f.name)
        out[f.name] = {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(section).items()}
    return out


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
        return f'"{escaped}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def dump_toml(cfg, header: str = "") -> str:
    """The resolved config as TOML text, each key commented with its units and doc."""
    lines = [f"# {line}" for line in header.splitlines()]
    for f in dataclasses.fields(cfg):
        if f.name == "name":
            continue
        section = getattr(cfg, f.name)
        if lines:
            lines.append("")
        lines.append(f"[{f.name}]")
        for sf in dataclasses.fields(section):
            meta = sf.metadata
            note = ", ".join(x for x in (meta["units"], meta["doc"]) if x)
            text = f"{sf.name} = {_toml_value(getattr(section, sf.name))}"
            lines.append(f"{text:<40s} # {note}" if note else text)
    return "\n".join(lines) + "\n"


def describe_schema(schema: type = TubePullingConfig) -> list[tuple[str, str, str, str, str]]:
    """(dotted key, type, units, allowed, doc) of every field: for docs and `constrict` help."""
    rows = []
    for sec, cls in _sections(schema).items():
        for f in dataclasses.fields(cls):
            m = f.metadata
            allowed = _range_text({**m, "units": ""})
            if m["choices"]:
                allowed = " | ".join(_fmt(c) for c in m["choices"])
            default = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            rows.append((f"{sec}.{f.name}", _TYPE_NAMES[m["type"]], m["units"], allowed or "any",
                         f"{m['doc']} (default {_toml_value(default)})"))
    return rows
