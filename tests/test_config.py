"""Config loading and validation: shipped configs load, each class of bad input names its key and range."""
from __future__ import annotations

import dataclasses
import math
import tomllib

import pytest

from constrict import config as C
from constrict.config import ConfigError, load_config

SHIPPED = sorted(C.shipped_configs())


def test_configs_are_shipped():
    assert {"quick", "tube_pulling_study", "tube_pulling_long", "tube_pulling_kappa40"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_config_loads_and_validates(name):
    cfg = load_config(name)
    assert cfg.name == name
    assert cfg.study.kind in C.STUDY_KINDS
    assert cfg.study.title
    # the resolved config written to a run directory reads back to the same config
    again = C.config_from_dict(tomllib.loads(C.dump_toml(cfg, header="x")), name=name)
    assert again == cfg


def test_quick_is_the_study_case_on_a_coarse_mesh():
    cfg = load_config("quick")
    assert (cfg.membrane.kappa, cfg.membrane.sigma) == (20.0, 0.1)
    assert (cfg.geometry.patch_radius, cfg.geometry.hole_radius) == (20.0, 0.2)
    assert cfg.loading.height_max == 10.0
    assert cfg.study.models == ("axisym", "3d")
    # coarser outer mesh than the default (1 nm); the hole mesh as the default
    # (0.1 nm stalls Newton near the hole: solvers/pulling3d.py)
    assert (cfg.fem.mesh_size, cfg.fem.hole_mesh_size) == (2.0, 0.05)


def test_defaults_fill_missing_sections(tmp_path):
    path = tmp_path / "minimal.toml"
    path.write_text('[study]\nkind = "tube_pulling"\n')
    cfg = load_config(path)
    assert cfg == dataclasses.replace(C.TubePullingConfig(), name="minimal")
    assert isinstance(cfg.membrane.kappa, float) and cfg.membrane.kappa == 20.0
    assert cfg.axisym.points == 200 and cfg.fem.quadrature_degree == 6
    assert cfg.output.every == 1 and cfg.output.fields is True


def test_config_is_frozen():
    cfg = load_config("quick")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.membrane.kappa = 1.0


def _error(overrides, name="quick") -> str:
    with pytest.raises(ConfigError) as info:
        load_config(name, overrides)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("override, expected", [
    # unknown key / section
    ("geometry.radius=3", "geometry.radius: unknown key; allowed: patch_radius, hole_radius, edge"),
    ("meshing.size=3", "meshing: unknown section; allowed: study, membrane, geometry"),
    # wrong type
    ("membrane.kappa=\"abc\"", 'membrane.kappa = "abc": must be a number in (0, 10000] (pN·nm)'),
    ("membrane.kappa=abc", 'membrane.kappa = "abc": must be a number in (0, 10000] (pN·nm)'),
    ("membrane.kappa=true", "membrane.kappa = true: must be a number"),
    ("axisym.points=2.5", "axisym.points = 2.5: must be an integer in [2, 100000]"),
    ("output.fields=1", "output.fields = 1: must be true or false"),
    # non-positive moduli, out of range
    ("membrane.kappa=-1.0", "membrane.kappa = -1.0: must be in (0, 10000] (pN·nm)"),
    ("membrane.kappa=0", "membrane.kappa = 0.0: must be in (0, 10000] (pN·nm)"),
    ("membrane.sigma=-0.1", "membrane.sigma = -0.1: must be in (0, 100] (pN/nm)"),
    ("geometry.hole_radius=0", "geometry.hole_radius = 0.0: must be in (0, 1000] (nm)"),
    ("fem.shear_modulus=-1e-3", "fem.shear_modulus = -0.001: must be in [0, 100] (pN/nm)"),
    ("axisym.tol=0.1", "axisym.tol = 0.1: must be in (0, 0.01]"),
    ("fem.quadrature_degree=13", "fem.quadrature_degree = 13: must be in [2, 12]"),
    ("axisym.points=1", "axisym.points = 1: must be in [2, 100000]"),
    ("output.every=-1", "output.every = -1: must be in [0, 1e+06]"),
    ("membrane.kappa=nan", "membrane.kappa = nan: must be finite"),
    # cross-field rules
    ("geometry.hole_radius=30", "geometry.hole_radius = 30 must be < geometry.patch_radius = 20 (nm)"),
    ("fem.hole_mesh_size=3", "fem.hole_mesh_size = 3 must be <= fem.mesh_size = 2 (nm)"),
    ("fem.min_step=1", "fem.min_step = 1 must be < fem.initial_step = 0.5"),
    ("fem.max_step=0.1", "fem.max_step = 0.1 must be >= fem.initial_step = 0.5"),
    # a size near the smallest float: refused by the cell estimate (it divided by an underflowed 0 once)
    ("fem.hole_mesh_size=1e-300", "fem.hole_mesh_size = 1e-300, fem.mesh_size = 2 with geometry.hole_radius = 0.2"),
    # choices
    ('geometry.edge="free"', 'geometry.edge = "free": must be one of "traction", "reservoir"'),
    ("loading.control=pressure", 'loading.control = "pressure": must be one of "height", "force"'),
    ('study.kind="sphere"', 'study.kind = "sphere": must be one of "tube_pulling"'),
    ('study.models=["2d"]', 'study.models = ["2d"]: must be a non-empty list of distinct items out of ["axisym", "3d"]'),
    ("study.models=[]", "study.models = []: must be a non-empty list"),
    ('study.models=["axisym", "axisym"]', "must be a non-empty list of distinct items"),
    # reservoir edge is axisym only
    ("geometry.edge=reservoir", 'geometry.edge = "reservoir" is axisym only: remove "3d" from study.models'),
])
def test_bad_value_names_key_and_range(override, expected):
    assert expected in _error([override])


@pytest.mark.parametrize("override", ["kappa=3", "membrane.kappa", "a.b.c=1", ".kappa=1", "membrane.kappa="])
def test_bad_set_syntax(override):
    message = _error([override])
    assert message.startswith(f"--set {override}:")


def test_bad_file_syntax(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[membrane\nkappa = 1\n")
    with pytest.raises(ConfigError, match="broken.toml: invalid TOML"):
        load_config(path)


def test_section_not_a_table(tmp_path):
    path = tmp_path / "flat.toml"
    path.write_text("membrane = 20.0\n")
    with pytest.raises(ConfigError, match=r"^membrane = 20.0: must be a table \(\[membrane\]\)$"):
        load_config(path)


def test_unknown_config_name():
    with pytest.raises(ConfigError, match="not a file and not a shipped config .*quick"):
        load_config("no_such_config")


def test_unknown_key_in_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[membrane]\nkapa = 20.0\n")
    with pytest.raises(ConfigError, match=r"^membrane\.kapa: unknown key; allowed: kappa, kappa_gauss, "
                                          r"spontaneous_curvature, sigma$"):
        load_config(path)


def test_overrides_parse_as_toml():
    cfg = load_config("quick", ["membrane.kappa=40", 'study.models=["axisym"]', "geometry.edge=reservoir",
                                "output.fields=false", "axisym.points=20", "membrane.kappa_gauss=-1.5e1"])
    assert cfg.membrane.kappa == 40.0 and isinstance(cfg.membrane.kappa, float)
    assert cfg.study.models == ("axisym",)
    assert cfg.geometry.edge == "reservoir"
    assert cfg.output.fields is False
    assert cfg.axisym.points == 20
    assert cfg.membrane.kappa_gauss == -15.0


def test_later_override_wins_and_file_untouched():
    cfg = load_config("quick", ["membrane.kappa=40", "membrane.kappa=50"])
    assert cfg.membrane.kappa == 50.0
    assert load_config("quick").membrane.kappa == 20.0


def test_every_field_is_declared():
    rows = C.describe_schema()
    keys = [r[0] for r in rows]
    assert "membrane.kappa" in keys and "fem.newton_max_it" in keys and "output.figures" in keys
    for key, type_name, units, allowed, doc in rows:
        assert type_name and doc, key


def test_list_configs():
    rows = C.list_configs()
    assert [r[0] for r in rows] == SHIPPED
    assert all(kind in C.STUDY_KINDS for _, kind, _ in rows)


# ---------------------------------------------------------------------------
# issue #6: every number bounded, any input gives a one-line error
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("schema", [C.TubePullingConfig, C.NeckConstrictionConfig])
def test_every_number_has_both_bounds(schema):
    for sec, cls in C._sections(schema).items():
        for f in dataclasses.fields(cls):
            m = f.metadata
            if m["type"] in (int, float):
                assert m["gt"] is not None or m["ge"] is not None, f"{sec}.{f.name}: no lower bound"
                assert m["lt"] is not None or m["le"] is not None, f"{sec}.{f.name}: no upper bound"
                top = m["lt"] if m["lt"] is not None else m["le"]
                assert math.isfinite(top)


@pytest.mark.parametrize("override, expected", [
    ("loading.height_max=1e308", "loading.height_max = 1e+308: must be in (0, 10000] (nm)"),
    ("axisym.points=1e23", "axisym.points = 1e+23: must be an integer in [2, 100000]"),
    ("axisym.points=100000000000000000000000", "axisym.points = 100000000000000000000000: must be in [2, 100000]"),
    ("geometry.patch_radius=1e308", "geometry.patch_radius = 1e+308: must be in (0, 10000] (nm)"),
    ("loading.force_max=1e4", "loading.force_max = 10000.0: must be in (0, 1000] (pN)"),
    ("membrane.kappa_gauss=-1e9", "membrane.kappa_gauss = -1000000000.0: must be in [-10000, 10000] (pN·nm)"),
    ("membrane.kappa=" + "9" * 400, "membrane.kappa = <an integer of 400 digits>: must be finite in (0, 10000] (pN·nm)"),
    ("membrane.kappa=-inf", "membrane.kappa = -inf: must be finite"),
    ("study.kind=3", 'study.kind = 3: must be one of "tube_pulling", "neck_constriction"'),
    ("study.kind=[1, 2]", 'study.kind = [1, 2]: must be one of'),
    ("study.kind={a = 1}", 'study.kind = {table}: must be one of'),
    ("membrane.kappa=[1.0]", "membrane.kappa = [1.0]: must be a number"),
    ("membrane.kappa={x = 1}", "membrane.kappa = {table}: must be a number"),
    ("study.title=[1]", "study.title = [1]: must be a string"),
    ("study.models=[[1], 2]", "study.models = [[1], 2]: must be a non-empty list"),
    ("membrane.kappa=1\nx = 2", "--set membrane.kappa=1\\nx = 2: the value must be one TOML value"),
])
def test_out_of_range_and_wrong_kind(override, expected):
    assert expected in _error([override])


@pytest.mark.parametrize("text, expected", [
    ("study = 5\n", "study = 5: must be a table ([study])"),
    ("[membrane]\nkappa = { a = 1 }\n", "membrane.kappa = {table}: must be a number"),
    ("[membrane.kappa]\n", "membrane.kappa = {table}: must be a number"),
    ('[study]\nkind = 3\n', 'study.kind = 3: must be one of'),
    ('[study]\ntitle = "a\\nb"\n[membrane]\nkapa = 1\n', "membrane.kapa: unknown key"),
    ("[membrane]\n\"ka\\npa\" = 1\n", "membrane.ka\\npa: unknown key"),
    ("x = " + "9" * 5000 + "\n", "invalid TOML"),
    ("[membrane]\nkappa = 1979-05-27\n", "membrane.kappa = datetime.date(1979, 5, 27): must be a number"),
])
def test_wrong_kind_in_file(tmp_path, text, expected):
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert expected in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("data, expected", [
    (b"[membrane]\nkappa = 20 # \xff\xfe\n", "not a TOML text file: invalid UTF-8 at byte 24"),
    (bytes(range(256)), "not a TOML text file"),
    (b"\x00\x01\x02binary", "not a TOML text file: it contains NUL bytes"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "not a TOML text file"),
])
def test_not_text(tmp_path, data, expected):
    path = tmp_path / "binary.toml"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        load_config(path)
    assert str(info.value).startswith(f"{path}: {expected}") and "\n" not in str(info.value)


def test_string_values_round_trip_through_the_run_config():
    title = 'quote " backslash \\ newline \n tab \t nul \x00 del \x7f é'
    cfg = C.config_from_dict({"study": {"title": title}})
    assert C.config_from_dict(tomllib.loads(C.dump_toml(cfg))) == cfg


def test_undecodable_argument_is_refused():
    # undecodable bytes in argv arrive as lone surrogates; they cannot be written to config.toml
    assert "the value is neither TOML nor a bare word" in _error(["study.title=a\udcffb"])
    with pytest.raises(ConfigError, match="must be valid text"):
        C.config_from_dict({"study": {"title": "a\udcffb"}})


def test_mesh_estimate_refuses_absurd_3d_meshes():
    # the default mesh is ~3.5k cells estimated (3644 real, geometry.charts.annulus_chart)
    assert 3000 < C.estimate_annulus_cells(0.2, 20.0, 0.05, 1.0) < 4000
    message = _error(["geometry.hole_radius=5"])
    assert message.startswith("fem.hole_mesh_size = 0.05, fem.mesh_size = 2 with geometry.hole_radius = 5")
    assert "the 3D mesh would have about 201,157 cells (estimated; limit 50,000)" in message
    assert "fem.mesh_size = 0.01" in _error(["fem.mesh_size=0.01", "fem.hole_mesh_size=0.01"])
    # axisym only: no mesh, no refusal
    assert load_config("quick", ["geometry.hole_radius=5", 'study.models=["axisym"]']).geometry.hole_radius == 5.0
    # the benchmark's finest mesh (7.5k cells) still loads
    assert load_config("quick", ["fem.mesh_size=0.7"]).fem.mesh_size == 0.7


def test_neck3d_stability_needs_the_conservative_collar():
    """The inertia test needs a symmetric tangent: a normal (follower) collar with control.stability on is
    refused with the key and the way out; with it off the config loads."""
    message = _error(['collar.direction="normal"'], name="neck3d_tube_quick")
    assert message == ('control.stability = true needs collar.direction = "radial" (got "normal": a follower load, '
                       'whose tangent is not symmetric); set control.stability = false, or fem.formulation = "ale" '
                       '(its normal band is conservative)')
    cfg = load_config("neck3d_tube_quick", ['collar.direction="normal"', "control.stability=false"])
    assert cfg.collar.direction == "normal" and not cfg.control.stability


def test_neck3d_following_the_stable_path_needs_the_stability_check():
    """follow = "stable" or "both" leaves the states the check finds unstable: without the check it is
    refused with the key and the way out; an unknown path is refused with the allowed ones."""
    for follow in ("stable", "both"):
        message = _error([f'control.follow="{follow}"', "control.stability=false"], name="neck3d_buckling_quick")
        assert message == (f'control.follow = "{follow}" needs control.stability = true (it leaves the states that '
                           "the stability check finds unstable); set control.stability = true")
    assert load_config("neck3d_buckling_quick").control.follow == "both"
    assert _error(['control.follow="buckled"'], name="neck3d_buckling_quick") == \
        'control.follow = "buckled": must be one of "round", "stable", "both"'


def test_neck3d_ale_needs_the_normal_collar():
    """The ALE formulation carries no tangential load (uniform tension): a radial collar is refused with
    the key and the way out; the normal one loads, with the stability test on."""
    message = _error(['fem.formulation="ale"'], name="neck3d_tube_quick")
    assert message == ('fem.formulation = "ale" needs collar.direction = "normal" (got "radial": a radial band has '
                       'a tangential part, which a fluid with a uniform tension cannot carry in a buckled state); '
                       'set collar.direction = "normal"')
    cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"'])
    assert cfg.fem.formulation == "ale" and cfg.control.stability and cfg.geometry.tension == "area"


def test_neck3d_tension_reservoir_needs_the_ale_shell():
    """The Lagrangian shell's tension is the multiplier of J = 1 (its area is fixed): the reservoir is refused
    there with the key and the way out; the ALE shell takes both."""
    message = _error(['geometry.tension="reservoir"'], name="neck3d_tube_quick")
    assert message == ('geometry.tension = "reservoir" needs fem.formulation = "ale" (the Lagrangian shell\'s '
                       'tension is the multiplier of J = 1: its area is fixed); set geometry.tension = "area"')
    for tension in ("area", "reservoir"):
        cfg = load_config("neck3d_tube_quick", ['fem.formulation="ale"', 'collar.direction="normal"',
                                                f'geometry.tension="{tension}"'])
        assert cfg.geometry.tension == tension


def test_ale_mesh_equations_are_the_models():
    """The config's choices of fem.mesh_equation / fem.remesh_mesh_equation are the ALE model's mesh equations."""
    from constrict.config import ALE_MESH_EQUATIONS
    from solvers.ale3d import MESH_EQUATIONS

    assert ALE_MESH_EQUATIONS == MESH_EQUATIONS


def test_neck3d_cap_checks_name_the_key():
    """The 3D cap: the ALE shell, the area fixed (a sphere at zero pressure is an equilibrium at zero tension
    only), the collar below the pole hole and a target radius below the hemisphere's at the collar; each
    refusal names the key and the bound."""
    cap = ['study.case="cap"', 'fem.formulation="ale"', 'collar.direction="normal"', "collar.position=10",
           "control.radius_min=15"]
    cfg = load_config("neck3d_tube_quick", cap)
    assert cfg.study.case == "cap" and cfg.geometry.hole_radius == 1.0
    assert _error(cap + ['geometry.tension="reservoir"'], name="neck3d_tube_quick").startswith(
        'study.case = "cap" needs geometry.tension = "area" (got "reservoir"')
    assert _error(cap[:1] + ['collar.direction="normal"', "collar.position=10", "control.radius_min=15"],
                  name="neck3d_tube_quick").startswith('study.case = "cap" needs fem.formulation = "ale"')
    assert _error(cap + ["collar.position=19.99"], name="neck3d_tube_quick") == \
        "collar.position = 19.99 must be < the pole hole's height = 19.975 (nm)"
    assert _error(cap + ["control.radius_min=17.5"], name="neck3d_tube_quick") == \
        "control.radius_min = 17.5 must be < the hemisphere's radius at the collar, 17.32 nm (collar.position = 10 nm)"
    assert _error(cap + ["geometry.hole_radius=20"], name="neck3d_tube_quick") == \
        "geometry.hole_radius = 20 must be < geometry.radius = 20 (nm)"


def test_neck3d_tubule_and_base_checks_name_the_key():
    """The 3D whole tubule and base (one check of their flat edge): the tension reservoir, the flat edge wider
    than the tube, the collar below the tip hole / tube end, a target radius below the unpinched shape's at
    the collar (the axisymmetric shape, solved), and the tubule's tip hole narrower than the tube; each
    refusal names the key and the bound."""
    cfg = load_config("neck3d_tubule_quick")
    assert cfg.study.case == "tubule" and cfg.geometry.tubule_height == 100.0 and cfg.geometry.hole_radius == 1.0
    assert _error(['geometry.tension="area"'], name="neck3d_tubule_quick").startswith(
        'study.case = "tubule" needs geometry.tension = "reservoir" (got "area"')
    assert _error(['geometry.tension="area"'], name="neck3d_base_quick").startswith(
        'study.case = "base" needs geometry.tension = "reservoir" (got "area"')
    assert _error(["collar.position=100"], name="neck3d_tubule_quick") == \
        "collar.position = 100 must be < geometry.tubule_height = 100 (nm)"
    assert _error(["control.radius_min=19.5"], name="neck3d_tubule_quick") == \
        ("control.radius_min = 19.5 must be < the unpinched tubule's radius at the collar, 19.03 nm "
         "(collar.position = 50 nm)")
    assert _error(["geometry.outer_radius=15"], name="neck3d_tubule_quick") == \
        "geometry.outer_radius = 15 must be > geometry.radius = 20 (nm)"
    assert _error(["geometry.hole_radius=20"], name="neck3d_tubule_quick") == \
        "geometry.hole_radius = 20 must be < geometry.radius = 20 (nm)"
    assert _error(['fem.formulation="lagrangian"'], name="neck3d_tubule_quick").startswith(
        'study.case = "tubule" needs fem.formulation = "ale"')


def test_neck3d_easy_iterations_is_checked():
    """control.easy_iterations: the step's growth threshold (default 4, as before the key), range named."""
    assert load_config("neck3d_tube_quick").control.easy_iterations == 4
    assert load_config("neck3d_tube_quick", ["control.easy_iterations=8"]).control.easy_iterations == 8
    assert _error(["control.easy_iterations=0"], name="neck3d_tube_quick") == \
        "control.easy_iterations = 0: must be in [1, 100]"


def test_neck3d_remesh_settled_by_the_flow_needs_its_friction():
    """fem.remesh_settle = "flow" runs the flow of fem.remesh_flow first: without a friction it is refused with
    the key and the way out; with one, and in the shipped quick config, it loads."""
    message = _error(['fem.remesh_settle="flow"', "fem.remesh_flow=0"], name="neck3d_buckling_quick")
    assert message == ('fem.remesh_settle = "flow" needs fem.remesh_flow > 0 (the flow\'s initial friction, pN/nm³; '
                       'e.g. 0.01); set fem.remesh_flow, or fem.remesh_settle = "homotopy"')
    assert _error(['fem.remesh_settle="newton"'], name="neck3d_buckling_quick") == \
        'fem.remesh_settle = "newton": must be one of "homotopy", "flow"'
    cfg = load_config("neck3d_buckling_quick", ['fem.remesh_settle="flow"'])
    assert cfg.fem.remesh_settle == "flow" and cfg.fem.remesh_flow > 0


def test_mesh_mirror_needs_a_symmetric_mesh():
    """fem.mesh_mirror makes each sector of fem.mesh_symmetry two mirror images: without sectors it is an
    error that names both keys; neck3d_buckling_quick uses it."""
    message = _error(["fem.mesh_mirror=true", "fem.mesh_symmetry=0"], name="neck3d_tube_quick")
    assert message.startswith("fem.mesh_mirror = true needs fem.mesh_symmetry >= 3")
    cfg = load_config("neck3d_buckling_quick")
    assert cfg.fem.mesh_mirror and cfg.fem.mesh_symmetry == 8
