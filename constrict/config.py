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
    "Neck3dConfig",
    "load_config",
    "resolve_config_path",
    "shipped_configs",
    "list_configs",
    "parse_override",
    "config_to_dict",
    "dump_toml",
    "estimate_annulus_cells",
    "one_line",
]


class ConfigError(ValueError):
    """A config (file or ``--set`` override) that does not validate. The message is one line.

    Control characters (a newline in a key, a value or a path) are escaped, so
    the message stays one line whatever the input.
    """

    def __init__(self, message: str):
        super().__init__(one_line(str(message)))


def one_line(text: str) -> str:
    """``text`` with newlines and other control characters escaped (``\\n``, ``\\x00``)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() or c == " " else c.encode("unicode_escape", "backslashreplace")
                   .decode("ascii") for c in text)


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
    """A value written as it would be in TOML (for error messages), cut to a readable length."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int) and value.bit_length() > 100:
        digits = int(math.log10(abs(value))) + 1
        digits -= 10 ** (digits - 1) > abs(value)  # log10 rounds up just below a power of ten
        return f"<an integer of {digits} digits>"
    if isinstance(value, str):
        return f'"{value}"' if len(value) <= 60 else f'"{value[:57]}..."'
    if isinstance(value, (list, tuple)) and len(value) > 8:
        return "[" + ", ".join(_fmt(v) for v in value[:8]) + f", ... ({len(value)} items)]"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_fmt(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{table}"
    return repr(value)


def _cut(text: str, width: int = 80) -> str:
    """``text`` cut to ``width`` characters for an error message."""
    return text if len(text) <= width else text[:width - 3] + "..."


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
        try:
            value = float(value)
        except OverflowError:  # an int beyond the float range
            raise fail(f"must be finite{' ' + rng if rng else ''}") from None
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
        try:
            value.encode("utf-8")
        except UnicodeEncodeError:  # lone surrogates, e.g. undecodable bytes in a --set argument
            raise fail("must be valid text (not UTF-8 encodable)") from None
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
# Ranges: every number has a lower and an upper bound no sane study exceeds
# ---------------------------------------------------------------------------
# Bounds are generous on purpose (a study should never hit them); they exist so
# that a typo (1e308, 1e23) is an error on load instead of a run that never ends
# or dies deep in a library. Units nm, pN (kBT ≈ 4.1 pN·nm at 300 K).
#: bending moduli: lipid bilayers 10-50 kBT (40-200 pN·nm), stiff polymersomes a few
#: hundred kBT; 1e4 pN·nm ≈ 2500 kBT is beyond any membrane. |κ_G| the same scale.
KAPPA_MAX = 1e4
#: spontaneous curvature: 10 /nm is a radius of 0.1 nm, smaller than one lipid head (~0.8 nm)
CURVATURE_MAX = 10.0
#: tensions (and the shear stabilisation modulus): bilayers rupture at 5-25 mN/m = 5-25 pN/nm
TENSION_MAX = 100.0
#: lengths (patch radius, tip height, tube lengths, positions): 10 µm is the size of a whole
#: cell; the studies are 10-100 nm patches and tethers of at most a few µm
LENGTH_MAX = 1e4
#: small lengths (holes, collar strip height and edge width): 1 µm
HOLE_MAX = 1e3
#: collar band areas: 1e8 nm² = 100 µm², more than a whole cell's surface
AREA_MAX = 1e8
#: element sizes: 1 µm (an element larger than the patch is already meaningless)
MESH_SIZE_MAX = 1e3
#: axial forces: tethers pull with 1-100 pN, optical traps reach < 1 nN
FORCE_MAX = 1e3
#: collar line load (pressure × strip height); the study's curves stay below ~100 pN/nm
LINE_LOAD_MAX = 1e4
#: continuation steps (nm or pN): at most a whole loading range
STEP_MAX = 1e4
#: continuation points: 1e5 axisymmetric points are ~30 min at 10-20 ms each
POINTS_MAX = 100_000
#: field/profile output period (steps)
EVERY_MAX = 1_000_000
#: the 3D model's mesh: refused above this many estimated chart cells (see :func:`estimate_annulus_cells`).
#: Measured (benchmarks/pulling.md): 3.7k cells take ~90 s, the finest benchmark mesh (7.5k cells,
#: 49k dofs) 235 s; the time grows about as cells^1.4, so 50k cells (~330k dofs) is ~1 h per
#: run and GBs for the direct solver: beyond that a mesh is a mistake (a hole radius or hole
#: mesh size off by an order of magnitude), not a study.
MAX_3D_CELLS = 50_000


def estimate_annulus_cells(hole_radius: float, patch_radius: float, hole_mesh_size: float,
                           mesh_size: float) -> float:
    """Estimated triangle count of the graded annulus chart of the 3D pulling model (pure Python).

    The chart (``geometry.charts.annulus_chart``, as ``solvers/pulling3d.py`` calls it)
    has element size h(ρ) = min(max(g·ρ, h_in), h_out) with g = h_in / hole_radius
    for hole_radius < ρ < patch_radius. An equilateral triangle of side h has area
    √3 h²/4, so cells ≈ ∫ 2πρ · 4/(√3 h(ρ)²) dρ: graded part (h = gρ, up to
    ρ1 = h_out/g) 8π/(√3 g²) · ln(ρ_end / hole_radius), uniform part (h = h_out)
    4π/(√3 h_out²) · (patch_radius² − ρ1²).
    """
    a, b, h_in, h_out = float(hole_radius), float(patch_radius), float(hole_mesh_size), float(mesh_size)
    if not (a > 0 and b > a and h_in > 0 and h_out >= h_in):
        return 0.0
    # 1/g = a/h_in and 1/h_out, squared by multiplication: a size near the smallest float overflows to
    # inf (refused as too many cells) instead of dividing by an underflowed 0 (found by tests/test_fuzz.py:
    # fem.hole_mesh_size = 1e-300)
    inv_g, inv_h = a / h_in, 1.0 / h_out
    rho1 = min(max(h_out * inv_g, a), b)  # where g·ρ reaches h_out
    graded = 8.0 * math.pi / math.sqrt(3.0) * inv_g * inv_g * math.log(rho1 / a) if rho1 > a else 0.0
    uniform = 4.0 * math.pi / math.sqrt(3.0) * inv_h * inv_h * (b * b - rho1 * rho1) if b > rho1 else 0.0
    cells = graded + uniform
    return cells if math.isfinite(cells) else math.inf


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

    kappa: float = param(20.0, type=float, units="pN·nm", gt=0.0, le=KAPPA_MAX,
                         doc="bending modulus κ, standard convention (κ/2)(2H−C0)²")
    kappa_gauss: float = param(0.0, type=float, units="pN·nm", ge=-KAPPA_MAX, le=KAPPA_MAX, doc="Gaussian modulus κ_G, any real")
    spontaneous_curvature: float = param(0.0, type=float, units="1/nm", ge=-CURVATURE_MAX, le=CURVATURE_MAX,
                                         doc="spontaneous curvature C0")
    sigma: float = param(0.1, type=float, units="pN/nm", gt=0.0, le=TENSION_MAX, doc="edge (boundary) tension σ")


@dataclass(frozen=True)
class GeometrySection:
    """The reference flat annulus: patch (outer) radius and the small pulling hole."""

    patch_radius: float = param(20.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="outer radius of the flat patch")
    hole_radius: float = param(0.2, type=float, units="nm", gt=0.0, le=HOLE_MAX,
                               doc="radius of the hole where the tether is pulled; < patch_radius")
    edge: str = param("traction", type=str, choices=("traction", "reservoir"),
                      doc='"traction": edge free under tension σ, fixed material area (the 3D model); '
                          '"reservoir": edge radius fixed, area free (axisym only)')


@dataclass(frozen=True)
class LoadingSection:
    """How the tether is pulled: by the tip height or by the axial force."""

    control: str = param("height", type=str, choices=("height", "force"),
                         doc='"height": tip height prescribed; "force": axial force prescribed')
    height_max: float = param(10.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="final tip height (height control)")
    force_max: float = param(12.0, type=float, units="pN", gt=0.0, le=FORCE_MAX, doc="final axial force (force control)")


@dataclass(frozen=True)
class AxisymSection:
    """The axisymmetric shape equations (scipy solve_bvp) and their continuation."""

    points: int = param(200, type=int, ge=2, le=POINTS_MAX, doc="number of continuation points")
    tol: float = param(1e-8, type=float, gt=0.0, le=1e-2, doc="solve_bvp tolerance")


@dataclass(frozen=True)
class FemSection:
    """The 3D FEniCSx fluid-shell model: mesh, stabilisation, Newton and step control."""

    mesh_size: float = param(1.0, type=float, units="nm", gt=0.0, le=MESH_SIZE_MAX,
                             doc="target element size on the 3D surface at the outer edge")
    hole_mesh_size: float = param(0.05, type=float, units="nm", gt=0.0, le=MESH_SIZE_MAX,
                                  doc="element size at the hole edge; <= mesh_size")
    penalty_alpha: float = param(8.0, type=float, gt=0.0, le=1e3, doc="C0 interior-penalty α")
    shear_modulus: float = param(1.0, type=float, units="pN/nm", ge=0.0, le=TENSION_MAX,
                                 doc="shear stabilisation modulus μ (updated reference: the last converged state)")
    relax_passes: int = param(2, type=int, ge=0, le=50,
                              doc="re-solves per step with the reference moved to the current state (removes the shear bias)")
    quadrature_degree: int = param(6, type=int, ge=2, le=12, doc="quadrature degree of every form")
    initial_step: float = param(0.5, type=float, units="nm or pN", gt=0.0, le=STEP_MAX,
                                doc="first continuation step (nm under height control, pN under force control)")
    min_step: float = param(1e-3, type=float, units="nm or pN", gt=0.0, le=STEP_MAX,
                            doc="smallest step before giving up; < initial_step")
    max_step: float = param(2.0, type=float, units="nm or pN", gt=0.0, le=STEP_MAX, doc="largest step; >= initial_step")
    max_failures: int = param(6, type=int, ge=1, le=1000, doc="consecutive failed steps before giving up")
    newton_rtol: float = param(1e-10, type=float, gt=0.0, le=1e-2, doc="Newton relative residual tolerance")
    newton_atol: float = param(1e-6, type=float, units="pN", gt=0.0, le=1e-1, doc="Newton absolute residual tolerance")
    newton_max_it: int = param(12, type=int, ge=1, le=1000, doc="Newton iterations per step")


@dataclass(frozen=True)
class OutputSection:
    """What goes into the run directory."""

    every: int = param(1, type=int, ge=0, le=EVERY_MAX, doc="write 3D fields every N steps; 0 = last step only")
    fields: bool = param(True, type=bool, doc="write 3D fields (fields/surface.xdmf + .h5, or .vtu + .pvd) at all")
    format: str = param("xdmf", type=str, choices=("xdmf", "vtu"),
                        doc='field files: "xdmf" (one .xdmf + .h5 time series) or "vtu" (a .vtu per step + .pvd)')
    figures: bool = param(True, type=bool, doc="draw figures/*.png at the end of the run")
    movie: bool = param(False, type=bool,
                        doc="render the 3D surface of every field step (pyvista) and a movie (mp4, else gif)")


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
        if "3d" in self.study.models:
            cells = estimate_annulus_cells(g.hole_radius, g.patch_radius, f.hole_mesh_size, f.mesh_size)
            if cells > MAX_3D_CELLS:
                raise ConfigError(
                    f"fem.hole_mesh_size = {f.hole_mesh_size:g}, fem.mesh_size = {f.mesh_size:g} with "
                    f"geometry.hole_radius = {g.hole_radius:g}, geometry.patch_radius = {g.patch_radius:g} (nm): "
                    f"the 3D mesh would have about {cells:,.0f} cells (estimated; limit {MAX_3D_CELLS:,}): "
                    f"raise fem.hole_mesh_size (the cells grow as (hole_radius/hole_mesh_size)²) or fem.mesh_size")


# ---------------------------------------------------------------------------
# The neck-constriction schema (axisymmetric collar constriction, issue #3)
# ---------------------------------------------------------------------------
NECK_CASES = ("cap", "tube", "base", "tubule_cap", "tubule_tube", "tubule_base")
#: the ALE mesh equations (solvers/ale3d.py MESH_EQUATIONS, mesh_energy_density)
ALE_MESH_EQUATIONS = ("harmonic", "stretched", "winslow", "normal")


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

    kappa: float = param(160.0, type=float, units="pN·nm", gt=0.0, le=KAPPA_MAX, doc="bending modulus κ, standard convention")
    sigma: float = param(0.2, type=float, units="pN/nm", gt=0.0, le=TENSION_MAX, doc="boundary tension σ")
    spontaneous_curvature: float = param(0.0, type=float, units="1/nm", ge=-CURVATURE_MAX, le=CURVATURE_MAX,
                                         doc="spontaneous curvature C0, W = (κ/2)(2H − C0)², C0 > 0 favours the tube")
    kappa_gauss: float = param(0.0, type=float, units="pN·nm", ge=-KAPPA_MAX, le=KAPPA_MAX,
                               doc="Gaussian modulus κ_G: every boundary angle is fixed, so only a constant 2πκ_G[cos ψ] in the energy")


@dataclass(frozen=True)
class NeckGeometrySection:
    """Reference shapes of the cases (model.md §2, axisym 1-4)."""

    radius: float = param(20.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="cap (hemisphere) and tube radius R")
    tube_length: float = param(100.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="tube length between clamped ends")
    tube_tension: str = param("reservoir", type=str, choices=("reservoir", "area"),
                              doc='tube: "reservoir" (λ = σ at the ends, area free) or "area" (area fixed, λ free)')
    base_height: float = param(80.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="base: height of the tube end")
    outer_radius: float = param(60.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                doc="base and tubule: radius of the flat edge")
    base_tube_end: str = param("free", type=str, choices=("free", "fixed"),
                               doc='base: the tube end\'s radius "free" (no radial force: the study\'s axisymmetric '
                                   'base) or "fixed" at the unpinched shape\'s (the study\'s 3D base)')
    tubule_height: float = param(100.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="whole tubule: height of the tip")
    tubule_height_mode: str = param("fixed", type=str, choices=("fixed", "free"),
                                    doc='whole tubule: tip height "fixed" (force unknown) or "free" (force kept)')
    hole_radius: float = param(0.2, type=float, units="nm", gt=0.0, le=HOLE_MAX,
                               doc="tubule tip hole and cap pole hole radius; < radius")
    total_area: str = param("free", type=str, choices=("free", "fixed"),
                            doc='base and tubule: "free" (base: tube end at z = base_height; tubule: flat edge at '
                                'r = outer_radius) or "fixed" (the study\'s SI: total area fixed at the unpinched '
                                "shape's, the base's end height / the tubule's edge radius free)")


@dataclass(frozen=True)
class CollarSection:
    """The collar: a tanh strip of pressure (study SI, f_pinch) and where each case puts it."""

    height: float = param(1.0, type=float, units="nm", gt=0.0, le=HOLE_MAX, doc="strip height h (line load = pressure × h)")
    edge_width: float = param(0.25, type=float, units="nm", gt=0.0, le=HOLE_MAX, doc="tanh edge width w")
    measure: str = param("height", type=str, choices=("height", "area"),
                         doc='"height": strip of height h in arc length at the position height; "area": the study\'s '
                             "f_pinch, a band in the area from the first edge at the area of the position height")
    side: str = param("centred", type=str, choices=("centred", "below", "above"),
                      doc='band centred on the pinch point, or ending at it ("below": on the flat-edge side, f_pinch of the base)')
    area_fraction: float = param(0.005, type=float, gt=0.0, le=0.5,
                                 doc="area band: its area as a fraction of the total (study Fig. S5: 1/200)")
    area: float = param(0.0, type=float, units="nm²", ge=0.0, le=AREA_MAX, doc="area band: its area; 0 = use area_fraction")
    sharpness: float = param(20.0, type=float, gt=0.0, le=1e4,
                             doc="area band: tanh sharpness g in the study's α = a/2πR0² (R0 = radius; tubule: outer_radius)")
    sharpness_width: float = param(0.0, type=float, units="nm²", ge=0.0, le=AREA_MAX,
                                   doc="area band: tanh width in nm²; 0 = use sharpness (width 2πR0²/g)")
    direction: str = param("radial", type=str, choices=("radial", "normal"),
                           doc='"radial" (the study\'s code) or "normal" (follower pressure)')
    cap_position: float = param(0.0, type=float, units="nm", ge=0.0, le=LENGTH_MAX,
                                doc="cap: arc length of the collar centre from the rim (0 = on the rim)")
    tube_position: float = param(50.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="tube: height of the collar centre")
    base_position: float = param(12.5, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="base: height of the collar centre")
    tubule_cap_position: float = param(90.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                       doc="tubule_cap: height of the collar centre")
    tubule_tube_position: float = param(50.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                        doc="tubule_tube: height of the collar centre")
    tubule_base_position: float = param(12.5, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                        doc="tubule_base: height of the collar centre")


@dataclass(frozen=True)
class NeckContinuationSection:
    """Pseudo-arclength continuation in (collar radius, line load)."""

    radius_min: float = param(5.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="stop when the collar radius reaches this")
    load_max: float = param(100.0, type=float, units="pN/nm", gt=0.0, le=LINE_LOAD_MAX, doc="stop when |line load| reaches this")
    points: int = param(100, type=int, ge=10, le=POINTS_MAX, doc="about this many points per curve")
    tol: float = param(1e-6, type=float, gt=0.0, le=1e-3, doc="solve_bvp tolerance")
    height_max: float = param(1e6, type=float, units="nm", gt=0.0, le=1e6,
                              doc="free-height tubule: stop when the tip height reaches this")


@dataclass(frozen=True)
class NeckOutputSection:
    """What goes into the run directory besides series_<case>.csv."""

    profile_every: int = param(10, type=int, ge=0, le=EVERY_MAX,
                               doc="profiles (CSV + VTK surface) every N points; limit points and the last always; 0 = those only")
    fields: bool = param(True, type=bool, doc="write the revolved surfaces (fields/<case>.xdmf + .h5, or .vtu + .pvd)")
    format: str = param("xdmf", type=str, choices=("xdmf", "vtu"),
                        doc='field files: "xdmf" (one .xdmf + .h5 time series per case) or "vtu" (.vtu per point + .pvd)')
    figures: bool = param(True, type=bool, doc="draw figures/*.png at the end of the run")
    movie: bool = param(False, type=bool,
                        doc="render the revolved surface of every saved point (pyvista) and a movie (mp4, else gif)")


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

    #: one key may take a list of values (a sweep: one curve per value, into the same run)
    SWEEPS = True

    def sweep(self) -> tuple[str, tuple] | None:
        """("section.key", values) of the swept key, or None."""
        found = []
        for f in dataclasses.fields(self):
            if f.name == "name":
                continue
            section = getattr(self, f.name)
            for sf in dataclasses.fields(section):
                value = getattr(section, sf.name)
                if is_sweep(value, sf.metadata):
                    found.append((f"{f.name}.{sf.name}", value))
        if len(found) > 1:
            raise ConfigError("only one key may take a list of values (a sweep); got "
                              + ", ".join(f"{k} = {_fmt(list(v))}" for k, v in found))
        return found[0] if found else None

    def at(self, value: Any) -> "NeckConstrictionConfig":
        """This config with the swept key set to ``value``."""
        key, _ = self.sweep()
        sec, name = key.split(".")
        return dataclasses.replace(self, **{sec: dataclasses.replace(getattr(self, sec), **{name: value})})

    def expanded(self) -> list[tuple[Any, "NeckConstrictionConfig"]]:
        """[(value, config)] per sweep value; [(None, self)] without a sweep."""
        sweep = self.sweep()
        return [(None, self)] if sweep is None else [(v, self.at(v)) for v in sweep[1]]

    def check(self) -> None:
        """Cross-field rules, each a one-line :class:`ConfigError` (for every value of a sweep)."""
        sweep = self.sweep()
        if sweep is None:
            return self._check_one()
        for value in sweep[1]:
            try:
                self.at(value)._check_one()
            except ConfigError as exc:
                raise ConfigError(f"with {sweep[0]} = {_toml_value(value)}: {exc}") from None

    def _check_one(self) -> None:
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


# ---------------------------------------------------------------------------
# The 3D neck-constriction schema
# ---------------------------------------------------------------------------
NECK3D_CASES = ("tube", "base", "cap", "tubule")


@dataclass(frozen=True)
class Neck3dStudySection:
    """What is run: one collar case in 3D, and the axisymmetric curve of the same problem beside it."""

    kind: str = param("neck3d", type=str, choices=("neck3d",),
                      doc="study kind; selects the schema and the driver module")
    title: str = param("3D neck constriction by a collar", type=str, doc="free text, shown by `constrict list`")
    case: str = param("tube", type=str, choices=NECK3D_CASES,
                      doc='the 3D case: "tube" (clamped cylinder, area fixed), "base" (the tube–flat junction, '
                          'its unpinched shape the axisymmetric one; "ale" only) or "cap" (a hemisphere on a clamped '
                          'rim, area fixed; "ale" only; not yet verified: benchmarks/neck3d_cap.md) or "tubule" '
                          '(the whole tubule: flat edge, tube and tip, the tip hole at a fixed height; "ale" only; '
                          'benchmarks/neck3d_tubule.md)')
    compare_axisym: bool = param(True, type=bool,
                                 doc="also trace the axisymmetric curve of the same problem (series_axisym.csv)")


@dataclass(frozen=True)
class Neck3dGeometrySection:
    """The reference surface. Tube: a cylinder between two clamped ends (u = 0, normal held radial). Base:
    the axisymmetric model's unpinched base (flat edge at r = outer_radius, z = 0; tube end at z = base_height)
    revolved, both edges clamped (the study's 3D base: the tube end's radius held too). Cap: the hemisphere
    of radius ``radius`` on a clamped rim at z = 0, a pole hole of ``hole_radius``. Tubule: the axisymmetric
    model's unpinched whole tubule (flat edge at r = outer_radius, z = 0; a tip hole of ``hole_radius`` at
    z = tubule_height) revolved, both edges clamped (the tip at a fixed height, the twin's ``height =
    "fixed"``)."""

    radius: float = param(20.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="tube radius R (tube)")
    tube_length: float = param(100.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX, doc="tube length L (tube)")
    base_height: float = param(80.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                               doc="base: height of the tube end above the flat edge")
    outer_radius: float = param(60.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                doc="base and tubule: radius of the flat edge; > radius")
    tubule_height: float = param(100.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                                 doc="tubule: height of the tip hole above the flat edge (held there)")
    hole_radius: float = param(1.0, type=float, units="nm", gt=0.0, le=HOLE_MAX,
                               doc="cap: radius of the pole hole (the study's 3D cap: 1 nm); tubule: of the tip "
                                   "hole; < radius")
    tension: str = param("area", type=str, choices=("area", "reservoir"),
                         doc='"area": the total area fixed, the tension an unknown (the study\'s clamped tube; '
                             'the only choice of fem.formulation = "lagrangian"); "reservoir": λ = σ given, the '
                             'area free ("ale" only)')


@dataclass(frozen=True)
class Neck3dCollarSection:
    """The collar: a tanh band of pressure (weakforms.collar), material in the reference arc length
    (fem.formulation = "lagrangian") or in the current height z ("ale")."""

    height: float = param(1.0, type=float, units="nm", gt=0.0, le=HOLE_MAX, doc="band height h (line load = pressure × h)")
    edge_width: float = param(0.25, type=float, units="nm", gt=0.0, le=HOLE_MAX, doc="tanh edge width w")
    position: float = param(50.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                            doc="collar centre: reference arc length from the first (bottom) edge "
                                "(\"lagrangian\") or height z (\"ale\"); the same on the tube")
    direction: str = param("radial", type=str, choices=("radial", "normal"),
                           doc='"radial" (the study\'s code; conservative) or "normal" (follower pressure)')


@dataclass(frozen=True)
class Neck3dControlSection:
    """Continuation: the collar radius prescribed (pressure unknown, bordered Newton) or the pressure."""

    mode: str = param("radius", type=str, choices=("radius", "pressure"),
                      doc='"radius": collar radius prescribed, pressure computed; "pressure": pressure prescribed')
    radius_min: float = param(5.0, type=float, units="nm", gt=0.0, le=LENGTH_MAX,
                              doc="radius control: final collar radius; < geometry.radius")
    pressure_max: float = param(1.0, type=float, units="pN/nm²", gt=0.0, le=LINE_LOAD_MAX,
                                doc="pressure control: final collar pressure")
    initial_step: float = param(0.5, type=float, units="nm or pN/nm²", gt=0.0, le=STEP_MAX, doc="first step")
    min_step: float = param(0.01, type=float, units="nm or pN/nm²", gt=0.0, le=STEP_MAX,
                            doc="smallest step before giving up; < initial_step")
    max_step: float = param(1.0, type=float, units="nm or pN/nm²", gt=0.0, le=STEP_MAX, doc="largest step; >= initial_step")
    max_failures: int = param(6, type=int, ge=1, le=1000, doc="consecutive failed steps before giving up")
    easy_iterations: int = param(4, type=int, ge=1, le=100,
                                 doc="a step grows (x 1.5, up to max_step) after a solve of at most this many Newton "
                                     "iterations (in ALE the first solve's, before the normal passes); the cap's "
                                     "take 6, so at 4 its steps never grow back after a failure "
                                     "(benchmarks/neck3d_cap.md)")
    axisym_tol: float = param(1e-6, type=float, gt=0.0, le=1e-3, doc="solve_bvp tolerance of the axisymmetric curve")
    stability: bool = param(True, type=bool,
                            doc="inertia test and lowest constrained mode of every converged step "
                                "(solvers/stability.py; needs collar.direction = \"radial\", a conservative load)")
    critical_halvings: int = param(4, type=int, ge=0, le=30,
                                   doc="stability = true: where a step is the path's first unstable state after a "
                                       "stable one (same mesh), the critical point is bracketed by this many "
                                       "bisections of the verdict and put at the zero of the lowest eigenvalue's "
                                       "secant (solvers/critical.py); 0: not located")
    follow: str = param("round", type=str, choices=("round", "stable", "both"),
                        doc='"round": every converged state of the path, stable or not (past a bifurcation, the '
                            'saddle of the symmetric path); "stable": a state that the stability check finds '
                            "unstable is left along its most negative mode by viscous relaxation to a stable one of "
                            "the same collar radius, and the path goes on from there (the branch a slowly squeezed "
                            "neck takes; solvers/relaxation.py, leave_saddle; needs stability = true); \"both\": "
                            "the round path, then the stable one from the round path's last stable state before its "
                            "critical point (up to there the two are one continuation), compared in summary.json "
                            "stable_vs_round (needs stability = true)")
    saddle_seed: float = param(0.2, type=float, units="nm", gt=0.0, le=5.0,
                               doc='follow = "stable": largest normal displacement of the unstable mode added to '
                                   "the saddle before the flow")
    saddle_friction: float = param(4.0, type=float, gt=0.0, le=1e3,
                                   doc='follow = "stable": the flow\'s first friction, in units of the unstable '
                                       "mode's |θ| (> 1: each step leaves the saddle instead of flipping across it)")


@dataclass(frozen=True)
class Neck3dFemSection:
    """The 3D shell: mesh sizes on the surface, stabilisation and Newton."""

    mesh_size: float = param(2.0, type=float, units="nm", gt=0.0, le=MESH_SIZE_MAX, doc="element size away from the collar")
    collar_mesh_size: float = param(0.5, type=float, units="nm", gt=0.0, le=MESH_SIZE_MAX,
                                    doc="element size at the collar; <= mesh_size")
    collar_refine_width: float = param(3.0, type=float, units="nm", ge=0.0, le=LENGTH_MAX,
                                       doc="half-width of the band around the collar meshed at collar_mesh_size")
    size_growth: float = param(0.3, type=float, gt=0.0, le=10.0,
                               doc="growth of the element size per nm of arc length beyond that band")
    mesh_rotation: float = param(0.0, type=float, units="degrees", ge=0.0, le=360.0,
                                 doc="turn the chart geometry about the axis before meshing (another mesh "
                                     "of the same surface; a check of mesh orientation)")
    mesh_symmetry: int = param(0, type=int, ge=0, le=64,
                               doc="0: gmsh meshes the whole chart; N >= 3: the chart mesh is N turned copies of one "
                                   "sector, so the discrete problem keeps the tube's N-fold symmetry and a round "
                                   "state stays round (no imperfection from the mesh: a bifurcation is a clean one); "
                                   "every remesh builds its mesh the same way")
    mesh_mirror: bool = param(False, type=bool,
                              doc="with mesh_symmetry N: each sector is a half sector and its mirror image, so the "
                                  "mesh also has N mirror planes through the axis (every remesh keeps them) and a "
                                  "saddle is left along a mode aligned with one of them: a buckled state symmetric "
                                  "about a mirror stays so, and no update turns it about the axis")
    penalty_alpha: float = param(8.0, type=float, gt=0.0, le=1e3, doc="C0 interior-penalty α")
    formulation: str = param("lagrangian", type=str, choices=("lagrangian", "ale"),
                             doc='"lagrangian": the mesh is the material (area multiplier λ, shear '
                                 'stabilisation; solvers/shell3d.py); "ale": the mesh moves tangentially by its own '
                                 'equation, tension σ uniform, a normal collar band in the current height '
                                 '(solvers/ale3d.py; needs collar.direction = "normal")')
    mesh_stiffness: float = param(1.0, type=float, units="pN/nm", gt=0.0, le=1e3,
                                  doc='"ale": scale k of the mesh equation (does not enter the physics)')
    tangential_stiffness: float = param(100.0, type=float, units="pN/nm³", gt=0.0, le=1e5,
                                        doc='"ale": penalty k_t on tangential motion in the stability tangent '
                                            '(ale_stability = "penalty")')
    midedge_stiffness: float = param(100.0, type=float, units="pN/nm", ge=0.0, le=1e5,
                                     doc='"ale": k_e holding each P2 mid-edge node at its edge chord\'s midpoint '
                                         '(tangentially; 0: off, the harmonic mesh equation alone)')
    mesh_equation: str = param("harmonic", type=str, choices=ALE_MESH_EQUATIONS,
                               doc='"ale": the mesh energy: "harmonic" (Dirichlet energy of the chart map), '
                                   '"stretched" (the chart stretched along the wide tube, so a narrowing neck '
                                   'keeps isotropic elements), "winslow" (of the inverse map) or "normal" (the '
                                   'nodes move along the normal only); solvers/ale3d.py mesh_energy_density')
    slaved_midedges: bool = param(False, type=bool,
                                  doc='"ale": the vertices solve the mesh energy\'s stationarity with the mid-edge '
                                      'nodes following their chords (chain rule: solvers/ale3d.py SlavedMeshEquation)')
    ring_stiffness: float = param(1e4, type=float, units="pN/nm", ge=0.0, le=1e6,
                                  doc='"ale": k_r holding the collar ring\'s nodes at the collar height (meridionally; '
                                      '0: off). A penalty: the ring sits (mesh force)/k_r off z_c, and where the '
                                      'surface slopes there the collar radius is measured that far off (100 pN/nm: '
                                      '3e-3 nm on the cap, its line load +1.4 %; solvers/ale3d.py RingRule)')
    pole_blend: float = param(3.0, type=float, units="nm", ge=0.0, le=100.0,
                              doc='"ale", the cap: over this distance from the pole hole the nodes\' direction N̂ turns '
                                  'from the surface normal to the hole\'s free direction e_z (weight exp(-(d/ℓ)²)), '
                                  'so the rising pole moves as a translation; 0: the normal up to the hole, whose '
                                  'first ring of elements is then strained by the rise (the first 0.125 nm step '
                                  'of the quick cap diverged). solvers/ale3d.py AleShellModel')
    ring_blend: float = param(0.0, type=float, units="nm", ge=0.0, le=100.0,
                              doc='"ale": over this distance from the collar ring the nodes\' direction N̂ turns '
                                  'from the surface normal to its horizontal part, the way the ring (held at the '
                                  'collar height) moves (weight exp(-(d/ℓ)²)); where the surface slopes at the '
                                  'collar (the cap) the row of elements beside the ring is otherwise squeezed '
                                  'as the neck narrows; 0: off. solvers/ale3d.py AleShellModel')
    remesh_quality: float = param(0.6, type=float, ge=0.0, lt=1.0,
                                  doc='"ale": remesh the surface (a new conformal chart of the current shape, the state '
                                      'moved onto it: solvers/remesh.py) once the deformed elements\' least quality '
                                      'falls below this, or when a step fails; 0: never')
    neck_elements_around: int = param(48, type=int, ge=8, le=1000,
                                      doc='"ale", remeshed meshes: at least this many elements around the neck (the '
                                          'element size is at most 2π r / n where the radius r is small)')
    remesh_slaved_midedges: bool = param(True, type=bool,
                                         doc='"ale": remeshed meshes slave their mid-edge nodes (as slaved_midedges; '
                                             'for a remesh_mesh_equation other than "normal", whose mid-edge rows are '
                                             'empty: with "harmonic" and unslaved, a fresh mesh of a neck narrower '
                                             'than 8 nm slid along the surface as it was solved, benchmarks/ale3d.md, '
                                             '"Collar quadrature, and the fresh meshes of a narrow neck")')
    remesh_mesh_equation: str = param("normal", type=str, choices=ALE_MESH_EQUATIONS,
                                      doc='"ale": the mesh equation of remeshed meshes (as mesh_equation; "normal": '
                                          'their nodes move along the normal only, so a fresh conformal mesh keeps '
                                          'its shape as it is solved: benchmarks/ale3d.md, "Remeshed meshes that '
                                          'move along the normal")')
    remesh_flow: float = param(0.0, type=float, units="pN/nm³", ge=0.0, le=1e3,
                               doc='"ale": where a remeshed state\'s homotopy fails, relax it instead by the viscous '
                                   'flow of solvers/relaxation.py with this initial friction (solvers/remesh.py '
                                   'settle: the homotopy can fold on a soft buckled branch); 0: no flow, the remesh '
                                   'fails')
    remesh_settle: str = param("homotopy", type=str, choices=("homotopy", "flow"),
                               doc='"ale": how a remeshed state is solved first: "homotopy" (the residual of the '
                                   'transfer removed in steps, then the flow of remesh_flow where that fails) or '
                                   '"flow" (the flow of remesh_flow first, then the homotopy where the flow fails: '
                                   'on a soft buckled branch the homotopy folds, and its failed steps cost several times '
                                   'the flow; benchmarks/ale3d.md, "Remeshes by the flow first")')
    step_flow: float = param(0.0, type=float, units="pN/nm³", ge=0.0, le=1e3,
                             doc='"ale": where a step\'s Newton solve fails, reach the step\'s load by the viscous flow '
                                 'of solvers/relaxation.py from the step\'s start instead, with this initial friction '
                                 '(solvers/ale3d.py, "Steps by a flow": on a soft buckled branch every step size '
                                 'failed from one state); 0: no flow, the step fails')
    phase_condition: bool = param(False, type=bool,
                                  doc='"ale": each solve of a state that is not round holds its turn about the axis '
                                      '(solvers/phase.py: a buckled neck turns at almost no cost, and Newton\'s '
                                      'update along that turn diverges), then solves again without the condition '
                                      'from there (only that solve\'s convergence counts); remeshes\' homotopies hold '
                                      'it throughout; and the stability check takes it as a constraint row (the turn '
                                      'is free on the exact tube, its θ on the mesh the mesh\'s)')
    remesh_transfer: str = param("field", type=str, choices=("field", "profile"),
                                 doc='"ale": how a remesh moves the surface: "field" (the discrete surface itself, '
                                     'any shape) or "profile" (its mean meridian revolved: exactly round)')
    ale_stability: str = param("reduced", type=str, choices=("reduced", "penalty"),
                               doc='"ale": the stability tangent: "reduced" (the Hessian on the motions the mesh '
                                   'rules allow: a saddle point, no parameter) or "penalty" (Hessian + '
                                   'tangential_stiffness on all tangential motion)')
    ale_stability_basis: str = param("nodal", type=str, choices=("nodal", "saddle"),
                                     doc='"ale", ale_stability "reduced": how the Hessian is restricted to the '
                                         'mesh rules\' kernel: "nodal" (one normal column per node, '
                                         'solvers/ale3d.py mesh_rule_kernel; used with mesh_equation "normal", '
                                         'else the saddle point) or "saddle" (the saddle point with the mesh rows). '
                                         'The same count and eigenvalues; "nodal" is the smaller system')
    shear_modulus: float = param(1.0, type=float, units="pN/nm", ge=0.0, le=TENSION_MAX,
                                 doc="μ0 of the shear stabilisation (updated reference: the last converged state)")
    shear_projection: str = param("tangential", type=str, choices=("tangential", "none"),
                                  doc='"tangential": the stabilisation acts on tangential motions only (no normal '
                                      'bias; non-symmetric tangent); "none": the full shear energy')
    shear_curvature_factor: float = param(1.0, type=float, ge=0.0, le=1e3,
                                          doc="c in μ = μ0 + c α κ |b|² (|b|² = κ1² + κ2² of the shear reference)")
    stability_shear_scale: float = param(1.0, type=float, ge=1e-6, le=1.0,
                                         doc="weight of the shear stabilisation in the stability tangent "
                                             "(1: as in the solve; the verdict depends on it: benchmarks/stability.md)")
    relax_passes: int = param(3, type=int, ge=0, le=100,
                              doc="re-solves per step with the shear reference moved to the state (removes the bias)")
    relax_rtol: float = param(1e-7, type=float, gt=0.0, le=1e-2,
                              doc="fewer passes when the response (pressure or collar radius) changed less than this "
                                  "(relative) in the last one")
    normal_passes: int = param(0, type=int, ge=0, le=50,
                               doc='"ale": re-solves per step with the splitting field N̂ moved to the state\'s normal, '
                                   'until the response changes by less than normal_rtol: the state then does not '
                                   'depend on the step that led to it (solvers/ale3d.py, "Normal passes"; measured on '
                                   'the quick base at 20 nm: +2.40 % and +1.14 % from the axisymmetric line load with '
                                   '2 and 0.5 nm steps without passes, +1.18 % with them); 0: none (the tube configs)')
    normal_displacement: str = param("total", type=str, choices=("total", "step"),
                                     doc='"ale", mesh equation "normal": the nodes\' displacement held along N̂ '
                                         '(no tangential part): "total" (from the reference) or "step" (from an '
                                         'anchor moved at each converged state so that the rows keep their '
                                         'tangential force and drop the step\'s motion along N̂; solvers/ale3d.py, '
                                         '"The normal mesh equation on the step")')
    normal_rtol: float = param(1e-5, type=float, gt=0.0, le=1e-2,
                               doc='"ale": normal_passes stop once the response (pressure or collar radius) changed '
                                   "less than this (relative) in the last one")
    exact_edges: bool = param(False, type=bool,
                              doc="the P2 nodes of the chart's two boundary circles evaluated on the circles, not "
                                  "at the straight chords' midpoints (solvers/shell3d.py, "
                                  "ShellModel._edge_nodes_on_circles): the clamped edges become the exact circles "
                                  "of the reference; measured on the quick cap, its reference area 0.217 % short "
                                  "without it, 6.5e-6 with it. The shipped tube and base configs keep false (their "
                                  "figures were measured so)")
    jacobian_blocks: int = param(1, type=int, ge=1, le=9,
                                 doc='"ale": the Jacobian and the stability Hessian compiled whole (1) or in 3 (per '
                                     'trial component) or 9 (per test × trial component pair) blocks: the same matrix, '
                                     'with 9 a cold compile about 4× shorter and a warm run about 1.4× longer '
                                     '(solvers/split_forms.py, benchmarks/jit.md)')
    quadrature_degree: int = param(6, type=int, ge=2, le=12,
                                   doc="quadrature degree of every form but the collar band's terms")
    collar_quadrature_degree: int = param(12, type=int, ge=2, le=20,
                                          doc="quadrature degree of the collar band's terms (its tanh edges are "
                                              "narrower than the elements: benchmarks/ale3d.md, 'Collar quadrature')")
    newton_rtol: float = param(1e-10, type=float, gt=0.0, le=1e-2, doc="Newton relative residual tolerance")
    newton_atol: float = param(1e-6, type=float, units="pN", gt=0.0, le=1e-1, doc="Newton absolute residual tolerance")
    newton_max_it: int = param(15, type=int, ge=1, le=1000, doc="Newton iterations per solve")


@dataclass(frozen=True)
class Neck3dConfig:
    """3D collar constriction on the generic shell model (issue #7), with its axisymmetric twin."""

    study: Neck3dStudySection = field(default_factory=Neck3dStudySection)
    membrane: NeckMembraneSection = field(default_factory=NeckMembraneSection)
    geometry: Neck3dGeometrySection = field(default_factory=Neck3dGeometrySection)
    collar: Neck3dCollarSection = field(default_factory=Neck3dCollarSection)
    control: Neck3dControlSection = field(default_factory=Neck3dControlSection)
    fem: Neck3dFemSection = field(default_factory=Neck3dFemSection)
    output: OutputSection = field(default_factory=OutputSection)
    name: str = field(default="config", compare=False)

    def _check_flat_edge(self, case: str, top_key: str, top: float) -> None:
        """The base's and the tubule's keys: the tension reservoir of their flat edge, that edge wider than the
        tube, and under radius control a final radius below the unpinched shape's at the collar."""
        g, c, k = self.geometry, self.collar, self.control
        if g.tension != "reservoir":
            raise ConfigError(f'study.case = "{case}" needs geometry.tension = "reservoir" (got "{g.tension}": its '
                              "flat edge holds the tension λ = σ, as the axisymmetric one's); set "
                              'geometry.tension = "reservoir"')
        if not g.outer_radius > g.radius:
            raise ConfigError(f"geometry.outer_radius = {g.outer_radius:g} must be > geometry.radius = "
                              f"{g.radius:g} (nm)")
        if case == "tubule" and not g.hole_radius < g.radius:
            raise ConfigError(f"geometry.hole_radius = {g.hole_radius:g} must be < geometry.radius = "
                              f"{g.radius:g} (nm)")
        if k.mode != "radius":
            return
        from studies.neck3d import unpinched_collar_radius    # the axisymmetric shape, 0.3 s

        try:
            r0 = unpinched_collar_radius(self)
        except Exception as exc:    # noqa: BLE001 - the shape equation found no shape, or no single z_c
            raise ConfigError(f"{top_key} = {top:g}, geometry.outer_radius = {g.outer_radius:g}, collar.position = "
                              f"{c.position:g} (nm): the unpinched {case} has no collar ring there "
                              f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
        if not k.radius_min < r0:
            raise ConfigError(f"control.radius_min = {k.radius_min:g} must be < the unpinched {case}'s radius "
                              f"at the collar, {r0:.4g} nm (collar.position = {c.position:g} nm)")

    def check(self) -> None:
        g, c, k, f = self.geometry, self.collar, self.control, self.fem
        case = self.study.case
        base, cap, tubule = case == "base", case == "cap", case == "tubule"
        if cap:
            if not g.hole_radius < g.radius:
                raise ConfigError(f"geometry.hole_radius = {g.hole_radius:g} must be < geometry.radius = "
                                  f"{g.radius:g} (nm)")
            top, top_key = math.sqrt(g.radius ** 2 - g.hole_radius ** 2), "the pole hole's height"
        elif base:
            top, top_key = g.base_height, "geometry.base_height"
        elif tubule:
            top, top_key = g.tubule_height, "geometry.tubule_height"
        else:
            top, top_key = g.tube_length, "geometry.tube_length"
        if not c.position < top:
            raise ConfigError(f"collar.position = {c.position:g} must be < {top_key} = {top:g} (nm)")
        if k.mode == "radius" and case == "tube" and not k.radius_min < g.radius:
            raise ConfigError(f"control.radius_min = {k.radius_min:g} must be < geometry.radius = {g.radius:g} (nm)")
        if case != "tube" and f.formulation != "ale":
            raise ConfigError(f'study.case = "{case}" needs fem.formulation = "ale" (the Lagrangian shell builds the '
                              'tube only); set fem.formulation = "ale"')
        if cap:
            if g.tension != "area":
                raise ConfigError(f'study.case = "cap" needs geometry.tension = "area" (got "{g.tension}": a sphere '
                                  "at zero pressure is an equilibrium only at zero tension, so the cap's area is "
                                  'fixed, as the axisymmetric cap\'s); set geometry.tension = "area"')
            if k.mode == "radius":
                r0 = math.sqrt(g.radius ** 2 - c.position ** 2)      # the hemisphere's radius at the collar height
                if not k.radius_min < r0:
                    raise ConfigError(f"control.radius_min = {k.radius_min:g} must be < the hemisphere's radius at "
                                      f"the collar, {r0:.4g} nm (collar.position = {c.position:g} nm)")
        if base or tubule:
            self._check_flat_edge(case, top_key, top)
        if k.min_step >= k.initial_step:
            raise ConfigError(f"control.min_step = {k.min_step:g} must be < control.initial_step = {k.initial_step:g}")
        if k.max_step < k.initial_step:
            raise ConfigError(f"control.max_step = {k.max_step:g} must be >= control.initial_step = {k.initial_step:g}")
        if f.collar_mesh_size > f.mesh_size:
            raise ConfigError(f"fem.collar_mesh_size = {f.collar_mesh_size:g} must be <= fem.mesh_size = {f.mesh_size:g} (nm)")
        if f.mesh_symmetry in (1, 2):
            raise ConfigError(f"fem.mesh_symmetry = {f.mesh_symmetry} must be 0 (none) or at least 3 sectors")
        if f.mesh_mirror and not f.mesh_symmetry:
            raise ConfigError("fem.mesh_mirror = true needs fem.mesh_symmetry >= 3 (the mirrors are the sectors')")
        if f.jacobian_blocks not in (1, 3, 9):
            raise ConfigError(f"fem.jacobian_blocks = {f.jacobian_blocks} must be 1 (whole), 3 or 9 (component blocks)")
        if f.jacobian_blocks != 1 and f.formulation != "ale":
            raise ConfigError(f'fem.jacobian_blocks = {f.jacobian_blocks} needs fem.formulation = "ale" (the '
                              'Lagrangian shell compiles its Jacobian whole); set fem.jacobian_blocks = 1')
        if f.formulation == "ale" and c.direction != "normal":
            raise ConfigError(f'fem.formulation = "ale" needs collar.direction = "normal" (got "{c.direction}": a '
                              "radial band has a tangential part, which a fluid with a uniform tension cannot carry "
                              'in a buckled state); set collar.direction = "normal"')
        if f.formulation == "lagrangian" and g.tension != "area":
            raise ConfigError(f'geometry.tension = "{g.tension}" needs fem.formulation = "ale" (the Lagrangian shell\'s '
                              'tension is the multiplier of J = 1: its area is fixed); set geometry.tension = "area"')
        if f.remesh_settle == "flow" and f.remesh_flow <= 0.0:
            raise ConfigError('fem.remesh_settle = "flow" needs fem.remesh_flow > 0 (the flow\'s initial friction, '
                              'pN/nm³; e.g. 0.01); set fem.remesh_flow, or fem.remesh_settle = "homotopy"')
        if k.follow in ("stable", "both") and not k.stability:
            raise ConfigError(f'control.follow = "{k.follow}" needs control.stability = true (it leaves the states that '
                              "the stability check finds unstable); set control.stability = true")
        if k.stability and c.direction != "radial" and f.formulation == "lagrangian":
            raise ConfigError(f'control.stability = true needs collar.direction = "radial" (got "{c.direction}": a '
                              "follower load, whose tangent is not symmetric); set control.stability = false, or "
                              'fem.formulation = "ale" (its normal band is conservative)')
        # cells ≈ area / (0.43 h²): refuse meshes that would not fit in memory
        area = (math.pi * (g.outer_radius ** 2 - g.radius ** 2) + 2 * math.pi * g.radius * g.base_height if base
                else 2 * math.pi * g.radius * g.tube_length)
        ring = g.outer_radius if base else g.radius
        cells = area / (0.43 * f.mesh_size ** 2) + \
            2 * math.pi * ring * 2 * (f.collar_refine_width + 5.0) / (0.43 * f.collar_mesh_size ** 2)
        if cells > 400_000:
            raise ConfigError(f"fem.mesh_size = {f.mesh_size:g}, fem.collar_mesh_size = {f.collar_mesh_size:g}: about "
                              f"{cells:.3g} cells (> 400000, beyond this machine's memory for the direct solver); "
                              "raise the sizes")


@dataclass(frozen=True)
class StudyKind:
    """A registered study kind: its config schema and the module holding ``run(cfg, run)``."""

    schema: type
    driver: str  # importable module name with run(cfg, run) and plot(run_dir, cfg)


#: ``study.kind`` → schema and driver module.
STUDY_KINDS: dict[str, StudyKind] = {
    "tube_pulling": StudyKind(schema=TubePullingConfig, driver="studies.tube_pulling"),
    "neck_constriction": StudyKind(schema=NeckConstrictionConfig, driver="studies.neck_constriction"),
    "neck3d": StudyKind(schema=Neck3dConfig, driver="studies.neck3d"),
}


# ---------------------------------------------------------------------------
# Building a config from a raw table
# ---------------------------------------------------------------------------
def _sections(schema: type) -> dict[str, type]:
    return {f.name: f.default_factory().__class__ for f in dataclasses.fields(schema) if f.name != "name"}


#: most values of one sweep (one curve each)
SWEEP_MAX = 100


def _check_sweep(key: str, value: Any, meta: Mapping[str, Any]) -> tuple:
    """A sweep: a list given for a key that is not itself a list; every item checked by the key's own rules."""
    if not value:
        raise ConfigError(f"{key} = []: a sweep needs at least one value")
    if len(value) > SWEEP_MAX:
        raise ConfigError(f"{key} = {_fmt(value)}: a sweep takes at most {SWEEP_MAX} values")
    items = tuple(_check_value(f"{key}[{i}]", v, meta) for i, v in enumerate(value))
    if len(set(items)) != len(items):
        raise ConfigError(f"{key} = {_fmt(value)}: the sweep values must be distinct")
    return items


def is_sweep(value: Any, meta: Mapping[str, Any]) -> bool:
    """A field value that is a sweep (a tuple for a field not declared as a list)."""
    return meta["type"] is not list and isinstance(value, tuple)


def _build_section(name: str, cls: type, raw: Any, sweeps: bool = False):
    if not isinstance(raw, dict):
        raise ConfigError(f"{name} = {_fmt(raw)}: must be a table ([{name}])")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in raw:
        if not isinstance(key, str) or key not in fields:
            raise ConfigError(f"{name}.{key}: unknown key; allowed: {', '.join(fields)}")
    values = {}
    for key in raw:
        meta = fields[key].metadata
        if sweeps and meta["type"] is not list and isinstance(raw[key], list):
            values[key] = _check_sweep(f"{name}.{key}", raw[key], meta)
        else:
            values[key] = _check_value(f"{name}.{key}", raw[key], meta)
    return cls(**values)


def config_from_dict(raw: Mapping[str, Any], name: str = "config"):
    """Validate a raw (TOML-parsed) table and return the frozen config of its ``study.kind``."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"config = {_fmt(raw)}: must be a table of sections")
    study = raw.get("study", {})
    kind = study.get("kind", StudySection.kind) if isinstance(study, dict) else StudySection.kind
    if not isinstance(kind, str) or kind not in STUDY_KINDS:
        raise ConfigError(f"study.kind = {_fmt(kind)}: must be one of " + ", ".join(_fmt(k) for k in STUDY_KINDS))
    schema = STUDY_KINDS[kind].schema
    sections = _sections(schema)
    for sec in raw:
        if not isinstance(sec, str) or sec not in sections:
            raise ConfigError(f"{sec}: unknown section; allowed: {', '.join(sections)}")
    sweeps = getattr(schema, "SWEEPS", False)
    built = {sec: _build_section(sec, cls, raw.get(sec, {}), sweeps) for sec, cls in sections.items()}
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
        raise ConfigError(f"--set {_cut(text)}: expected SECTION.KEY=VALUE, e.g. --set membrane.kappa=20")
    value_text = value_text.strip()
    try:
        table = tomllib.loads(f"v = {value_text}")
        if list(table) != ["v"]:  # e.g. "1\nx = 2": more than one value
            raise ConfigError(f"--set {_cut(text)}: the value must be one TOML value")
        value = table["v"]
    except ConfigError:
        raise
    except tomllib.TOMLDecodeError:
        if not value_text:
            raise ConfigError(f"--set {_cut(text)}: missing value after '='") from None
        if not value_text.isprintable():
            raise ConfigError(f"--set {_cut(text)}: the value is neither TOML nor a bare word") from None
        value = value_text  # a bare word: take it as a string
    except (ValueError, RecursionError) as exc:  # e.g. an integer of > 4300 digits
        raise ConfigError(f"--set {_cut(text)}: cannot read the value: {str(exc).splitlines()[0]}") from None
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
    try:
        if path.is_file():
            return path
    except (OSError, ValueError):  # e.g. an embedded NUL, a name too long
        pass
    shipped = shipped_configs()
    if str(name_or_path) in shipped:
        return shipped[str(name_or_path)]
    raise ConfigError(f"config {str(name_or_path)!r}: not a file and not a shipped config "
                      f"(shipped: {', '.join(shipped) or 'none'})")


def read_toml(path: Path) -> dict[str, Any]:
    """Parse a TOML file; syntax errors become a one-line :class:`ConfigError`."""
    try:
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a TOML text file: invalid UTF-8 at byte {exc.start}") from None
    if "\x00" in text:
        raise ConfigError(f"{path}: not a TOML text file: it contains NUL bytes (binary data?)") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {str(exc).splitlines()[0] if str(exc) else exc!r}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of > 4300 digits, deeply nested arrays
        raise ConfigError(f"{path}: invalid TOML: {type(exc).__name__}: {str(exc).splitlines()[0]}") from None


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
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        # TOML basic strings: every control character but tab must be escaped
        escaped = "".join(f"\\u{ord(c):04x}" if (ord(c) < 0x20 and c != "\t") or ord(c) == 0x7f else c
                          for c in escaped)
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
