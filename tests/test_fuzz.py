"""Fuzzing the config contract (issue #6): any config or ``--set`` either loads or gives one clean line.

Hypothesis generates raw tables, TOML texts, random bytes as files and
``--set`` overrides, valid and invalid (wrong types, out-of-range and
non-finite numbers, huge integers, unknown keys and sections, random
strings). The contract:

* a valid config loads, and the resolved config it writes reads back equal;
* an invalid one raises :class:`ConfigError` with a one-line message;
* through the CLI (in-process ``constrict show`` / ``constrict run``) an
  invalid one prints exactly one line ``constrict: error: ...`` on stderr,
  returns 2, prints no traceback and creates nothing in the current directory.

Deterministic (``derandomize=True``) so CI is reproducible; a few seconds.
"""
from __future__ import annotations

import dataclasses
import os
import tempfile
import tomllib
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from constrict import cli  # noqa: E402
from constrict import config as C  # noqa: E402
from constrict.config import ConfigError  # noqa: E402

SETTINGS = dict(derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

SCHEMAS = [C.TubePullingConfig, C.NeckConstrictionConfig]


def _fields(schema) -> dict[str, dict[str, dataclasses.Field]]:
    return {sec: {f.name: f for f in dataclasses.fields(cls)} for sec, cls in C._sections(schema).items()}


FIELDS = {schema: _fields(schema) for schema in SCHEMAS}

# -- values -----------------------------------------------------------------
finite = st.floats(allow_nan=False, allow_infinity=False)
numbers = st.one_of(
    finite, st.floats(),                                          # any float, nan and ±inf included
    st.floats(min_value=-1e3, max_value=1e3),                     # mostly in range
    st.integers(min_value=-10, max_value=10 ** 6),
    st.integers(min_value=10 ** 18, max_value=10 ** 400),         # huge integers
    st.sampled_from([0, 1, 2, 1e-300, 1e308, -0.0, 10 ** 23, 2 ** 63]),
)
words = st.text(max_size=20)
scalars = st.one_of(numbers, st.booleans(), words)
values = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                       st.dictionaries(words, inner, max_size=3)),
                      max_leaves=6)


def value_for(f: dataclasses.Field):
    """Mostly plausible values for the field's declared type, sometimes anything."""
    m = f.metadata
    if m["type"] is list:
        plausible = st.lists(st.sampled_from(m["choices"]), max_size=len(m["choices"]) + 1)
    elif m["choices"]:
        plausible = st.sampled_from(m["choices"])
    elif m["type"] is bool:
        plausible = st.booleans()
    elif m["type"] is int:
        lo = m["ge"] if m["ge"] is not None else (m["gt"] or 0)
        plausible = st.integers(min_value=int(lo) - 2, max_value=int(lo) + 300)
    elif m["type"] is float:
        plausible = st.one_of(st.floats(min_value=1e-3, max_value=50.0), numbers)
    else:
        plausible = words
    return st.one_of(plausible, plausible, values)


@st.composite
def raw_tables(draw):
    """A raw (TOML-parsed) table: a schema's sections with some keys, sometimes broken."""
    schema = draw(st.sampled_from(SCHEMAS))
    kind = dataclasses.fields(C._sections(schema)["study"])[0].default
    raw: dict = {}
    for sec, fields in FIELDS[schema].items():
        if not draw(st.booleans()):
            continue
        names = draw(st.lists(st.sampled_from(sorted(fields)), unique=True, max_size=4))
        raw[sec] = {name: draw(value_for(fields[name])) for name in names}
    if draw(st.booleans()):
        raw.setdefault("study", {})["kind"] = draw(st.one_of(st.just(kind), values))
    mischief = draw(st.sampled_from(["none", "none", "unknown_key", "unknown_section", "section_not_table"]))
    if mischief == "unknown_key":
        raw.setdefault(draw(st.sampled_from(sorted(FIELDS[schema]))), {})[draw(words)] = draw(values)
    elif mischief == "unknown_section":
        raw[draw(words)] = draw(values)
    elif mischief == "section_not_table":
        raw[draw(st.sampled_from(sorted(FIELDS[schema])))] = draw(scalars)
    return raw


def _toml_key(key: str) -> str:
    return C._toml_value(key)  # always a quoted key: any string is allowed


def _toml_inline(value) -> str:
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_inline(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_inline(v) for v in value) + "]"
    return C._toml_value(value)


def to_toml(raw: dict) -> str:
    lines = []
    for sec, table in raw.items():
        if isinstance(table, dict):
            lines.append(f"[{_toml_key(sec)}]")
            lines += [f"{_toml_key(k)} = {_toml_inline(v)}" for k, v in table.items()]
        else:
            lines.insert(0, f"{_toml_key(sec)} = {_toml_inline(table)}")
    return "\n".join(lines) + "\n"


@st.composite
def overrides(draw):
    """``--set`` texts: real keys with plausible or wrong TOML values, bare words and broken syntax."""
    schema = draw(st.sampled_from([C.TubePullingConfig] * 4 + [C.NeckConstrictionConfig]))
    sec = draw(st.sampled_from(sorted(FIELDS[schema])))
    name = draw(st.sampled_from(sorted(FIELDS[schema][sec])))
    plausible = value_for(FIELDS[schema][sec][name]).map(_toml_inline)
    junk = st.one_of(st.builds(_toml_inline, values), words,
                     st.sampled_from(["inf", "nan", "-inf", "1e999", "9" * 5000, "[", "{", '"', "a b",
                                      "1\nx = 2", "\x00", "[1, 'a']"]))
    key = draw(st.one_of(st.just(name), st.just(name), st.just(name), words))
    value = draw(st.one_of(plausible, plausible, junk))
    return draw(st.one_of(st.just(f"{sec}.{key}={value}"), st.just(f"{sec}.{key}={value}"),
                          st.just(f"{sec}.{key}{value}"), words))


# -- the contract ------------------------------------------------------------
def check_loads_or_clean_error(load):
    """Run ``load()``: a config (that round-trips through dump_toml) or a one-line ConfigError."""
    try:
        cfg = load()
    except ConfigError as exc:
        message = str(exc)
        assert message and "\n" not in message and "\r" not in message, repr(message)
        return None
    again = C.config_from_dict(tomllib.loads(C.dump_toml(cfg, header="fuzz")), name=cfg.name)
    assert again == cfg
    return cfg


@settings(max_examples=300, **SETTINGS)
@given(raw_tables())
def test_raw_tables(raw):
    check_loads_or_clean_error(lambda: C.config_from_dict(raw))


@settings(max_examples=150, **SETTINGS)
@given(raw_tables())
def test_toml_files(raw):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(to_toml(raw), encoding="utf-8")
        cfg = check_loads_or_clean_error(lambda: C.load_config(path))
        if cfg is not None:  # what validated as a table validates as its TOML text
            assert cfg == C.config_from_dict(raw, name="fuzz")


@settings(max_examples=100, **SETTINGS)
@given(st.one_of(st.binary(max_size=200), st.text(max_size=200).map(lambda t: t.encode("utf-8", "surrogatepass"))))
def test_random_bytes_as_a_file(data):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bytes.toml"
        path.write_bytes(data)
        check_loads_or_clean_error(lambda: C.load_config(path))


@settings(max_examples=200, **SETTINGS)
@given(st.lists(overrides(), min_size=1, max_size=3))
def test_overrides(sets):
    check_loads_or_clean_error(lambda: C.load_config("quick", sets))


def _cli(argv, capsys):
    """``cli.main(argv)`` in an empty temporary cwd: (rc, out, err, what the cwd holds after)."""
    capsys.readouterr()
    old = os.getcwd()
    with tempfile.TemporaryDirectory() as tmp:
        os.chdir(tmp)
        try:
            rc = cli.main(argv)
        finally:
            os.chdir(old)
        created = sorted(os.listdir(tmp))
    captured = capsys.readouterr()
    return rc, captured.out, captured.err, created


def _assert_clean_error(rc, out, err, created):
    assert rc == 2, (rc, err)
    assert err.endswith("\n") and err.count("\n") == 1, repr(err)
    assert err.startswith("constrict: error: ") and "Traceback" not in err, repr(err)
    assert out == "" and created == []


@settings(max_examples=120, **SETTINGS)
@given(raw=raw_tables(), sets=st.lists(overrides(), max_size=2))
def test_cli_show(raw, sets, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(to_toml(raw), encoding="utf-8")
        argv = ["show", str(path)] + [a for s in sets for a in ("--set", s)]
        rc, out, err, created = _cli(argv, capsys)
    if rc == 0:
        assert err == "" and created == []
        tomllib.loads(out)
    else:
        _assert_clean_error(rc, out, err, created)


@settings(max_examples=60, **SETTINGS)
@given(raw=raw_tables(), sets=st.lists(overrides(), max_size=2))
def test_cli_run_refuses_invalid_configs(raw, sets, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fuzz.toml"
        path.write_text(to_toml(raw), encoding="utf-8")
        try:
            C.load_config(path, sets)
        except ConfigError:
            pass
        else:  # a valid config would start a real run: not here
            return
        argv = ["run", str(path), "-q"] + [a for s in sets for a in ("--set", s)]
        _assert_clean_error(*_cli(argv, capsys))


@settings(max_examples=60, **SETTINGS)
@given(data=st.binary(max_size=120))
def test_cli_show_random_bytes(data, capsys):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bytes.toml"
        path.write_bytes(data)
        rc, out, err, created = _cli(["show", str(path)], capsys)
    if rc != 0:
        _assert_clean_error(rc, out, err, created)
