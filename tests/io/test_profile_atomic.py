"""Calibration profile round trips and atomic writes."""

from __future__ import annotations

import math
import os

import pytest
from hypothesis import given
from hypothesis import strategies as st

from dentical.errors import InputError
from dentical.io.atomic import atomic_open, write_text_atomic
from dentical.io.profile import dumps_toml, get_section, load_profile, update_profile

try:
    import tomllib
except ImportError:  # pragma: no cover
    import tomli as tomllib


def test_update_keeps_other_sections(tmp_path):
    p = tmp_path / "dentibot.toml"
    update_profile(p, "tcp.long", {"tcp_mm": [79.9, 0.1, 77.9], "n_poses": 12})
    update_profile(p, "tcp.short", {"tcp_mm": [75.0, 0.1, 73.0], "n_poses": 4})
    update_profile(p, "axis", {"settrf": [79.9, 0.1, 77.9, -1.5, 2.0, 0.0], "tip": "long"})
    prof = load_profile(p)
    assert prof["tcp"]["long"]["tcp_mm"] == [79.9, 0.1, 77.9]
    assert prof["tcp"]["short"]["n_poses"] == 4
    assert get_section(prof, "axis")["tip"] == "long"
    assert prof["meta"]["dentical_version"]
    update_profile(p, "tcp.long", {"tcp_mm": [1.0, 2.0, 3.0]})
    prof = load_profile(p)
    assert prof["tcp"]["long"] == {"tcp_mm": [1.0, 2.0, 3.0]}
    assert prof["tcp"]["short"]["n_poses"] == 4


def test_missing_section_and_bad_file(tmp_path):
    with pytest.raises(InputError, match=r"no \[gravity\] section"):
        get_section({}, "gravity", source="p.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[tcp\nx = 1")
    with pytest.raises(InputError, match="not a valid TOML profile"):
        load_profile(bad)
    with pytest.raises(InputError, match="no such profile"):
        load_profile(tmp_path / "none.toml", must_exist=True)
    assert load_profile(tmp_path / "none.toml") == {}


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
values = st.one_of(
    finite, st.integers(-(2**62), 2**62), st.booleans(), st.text(max_size=20),
    st.lists(finite, max_size=4), st.lists(st.lists(finite, min_size=3, max_size=3), max_size=3),
)
keys = st.text(alphabet="abcxyz_-0 .\"", min_size=1, max_size=8)


@given(st.dictionaries(keys, st.dictionaries(keys, values, max_size=4), max_size=3))
def test_toml_writer_round_trips(data):
    assert tomllib.loads(dumps_toml(data)) == data


def test_toml_special_floats():
    back = tomllib.loads(dumps_toml({"a": {"n": math.inf, "m": -math.inf}}))
    assert back["a"]["n"] == math.inf and back["a"]["m"] == -math.inf


def test_atomic_write_leaves_old_file_on_failure(tmp_path):
    p = tmp_path / "out.json"
    write_text_atomic(p, "old")
    with pytest.raises(RuntimeError):
        with atomic_open(p) as fh:
            fh.write("half-")
            raise RuntimeError("crash mid-write")
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["out.json"]  # no temporary left behind


def test_numpy_values_are_written_as_plain_toml(tmp_path):
    import numpy as np

    p = tmp_path / "p.toml"
    update_profile(p, "gravity", {"mass_kg": np.float64(0.139), "com_mm": np.array([1.0, 2.0, 3.0]),
                                  "n": np.int64(12), "ok": np.bool_(True)})
    g = load_profile(p)["gravity"]
    assert g == {"mass_kg": 0.139, "com_mm": [1.0, 2.0, 3.0], "n": 12, "ok": True}


def test_profile_show_keeps_brackets(tmp_path):
    from click.testing import CliRunner

    from dentical.cli import cli

    p = tmp_path / "p.toml"
    update_profile(p, "tcp.long", {"tcp_mm": [79.9, 0.1, 77.9], "note": "[not markup]"})
    r = CliRunner().invoke(cli, ["profile", "show", str(p)])
    assert r.exit_code == 0
    assert "[tcp]" in r.stdout and "[tcp.long]" in r.stdout and "[not markup]" in r.stdout
    r = CliRunner().invoke(cli, ["profile", "show", str(p), "--json"])
    assert __import__("json").loads(r.stdout)["tcp"]["long"]["tcp_mm"] == [79.9, 0.1, 77.9]


def test_atomic_write_uses_ordinary_file_mode(tmp_path):
    umask = os.umask(0o022)
    try:
        p = tmp_path / "new.csv"
        write_text_atomic(p, "a\n")
        assert (p.stat().st_mode & 0o777) == 0o644
        os.chmod(p, 0o600)
        write_text_atomic(p, "b\n")
        assert (p.stat().st_mode & 0o777) == 0o600  # an existing file keeps its mode
    finally:
        os.umask(umask)
