"""The calibration profile's one owner: typed sections in SI, validation, round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner
from hypothesis import given
from hypothesis import strategies as st

from dentical.errors import InputError
from dentical.io.profile import (
    SCHEMA_VERSION,
    AxisSection,
    GravitySection,
    TcpEntry,
    load_profile,
    update_profile,
)

try:
    import tomllib
except ImportError:  # pragma: no cover
    import tomli as tomllib

USER_FILE = """\
# DentiBot, chair 2 — keep this comment
[lab]  # not dentical's
operator = "ana"
chair = 2

[tcp.long]  # touched 2026-12-01
tcp_mm = [79.9, 0.1, 77.9]  # the working file
note = "user key kept"
n_poses = 12
"""


@pytest.fixture
def user_profile(tmp_path):
    p = tmp_path / "dentibot.toml"
    p.write_text(USER_FILE, encoding="utf-8")
    return p


def test_sections_are_si(user_profile):
    prof = load_profile(user_profile)
    np.testing.assert_allclose(prof.tcp["long"].tcp, [0.0799, 0.0001, 0.0779], rtol=1e-15)
    assert prof.tcp["long"].n_poses == 12
    assert prof.axis is None and prof.gravity is None
    assert prof.schema == SCHEMA_VERSION  # files from before [meta].schema read as schema 1


def test_saving_keeps_comments_order_and_unknown_tables(user_profile):
    entry = TcpEntry(tcp=np.array([0.08, 0.0002, 0.078]), rms=12e-6, n_poses=14)
    update_profile(user_profile, entry, name="long")
    update_profile(user_profile, AxisSection(settrf=np.array([0.08, 0, 0.078, 0.05, -0.07, 0.0])))
    text = user_profile.read_text()
    for kept in ("# DentiBot, chair 2 — keep this comment", "[lab]  # not dentical's",
                 'operator = "ana"', "# touched 2026-12-01", 'note = "user key kept"'):
        assert kept in text
    assert text.index("[lab]") < text.index("[tcp.long]") < text.index("[axis]")
    data = tomllib.loads(text)
    assert data["tcp"]["long"]["tcp_mm"] == [80.0, 0.2, 78.0]
    assert data["tcp"]["long"]["n_poses"] == 14 and data["tcp"]["long"]["rms_mm"] == 0.012
    assert data["meta"]["schema"] == SCHEMA_VERSION and data["meta"]["dentical_version"]


def test_known_keys_of_an_older_result_are_removed(tmp_path):
    p = tmp_path / "p.toml"
    update_profile(p, AxisSection(settrf=np.zeros(6), sigma=0.01, tip="long"))
    update_profile(p, AxisSection(settrf=np.zeros(6), tip="short"))
    ax = tomllib.loads(p.read_text())["axis"]
    assert "sigma_deg" not in ax and ax["tip"] == "short"


def test_degrees_survive_the_si_round_trip(tmp_path):
    p = tmp_path / "p.toml"
    # 30° → rad → deg is 29.999999999999996 in floating point; the file says 30.0
    update_profile(p, AxisSection(settrf=np.array([0.0799, 0.0001, 0.0779, *np.radians([3, -4, 30])])))
    assert tomllib.loads(p.read_text())["axis"]["settrf"] == [79.9, 0.1, 77.9, 3.0, -4.0, 30.0]
    assert load_profile(p).axis.settrf_mm_deg == [79.9, 0.1, 77.9, 3.0, -4.0, 30.0]


def test_gravity_section_round_trip(tmp_path):
    p = tmp_path / "p.toml"
    g = GravitySection.from_toml({
        "model": "standard", "mass_kg": 0.139, "com_mm": [1.0, -2.0, 45.0],
        "force_bias_N": [0.04, -0.03, 0.06], "torque_bias_Nm": [0.002, -0.001, 0.0006],
        "force_drift_mN_per_min": [3.0, -2.0, 4.0],
        "sigma": {"mass_kg": 0.0005, "com_mm": [0.1, 0.1, 0.2]},
    }, "test")
    assert g.com[2] == pytest.approx(0.045) and g.force_drift[0] == pytest.approx(3e-3 / 60)
    update_profile(p, g)
    back = load_profile(p).gravity
    assert back.mass == 0.139 and back.sigma.mass == 0.0005
    np.testing.assert_allclose(back.force_drift, g.force_drift, rtol=1e-14)


@pytest.mark.parametrize("text, message", [
    ('[axis]\nsettrf = [1, 2, 3]\n', "[axis].settrf must be 6 numbers (mm, deg), got 3"),
    ('[axis]\nsettrf = ["a", 2, 3, 4, 5, 6]\n', "settrf must be 6 numbers (mm, deg), got a list"),
    ('[axis]\nsettrf = [[1, 2], 2, 3, 4, 5, 6]\n', "settrf must be 6 numbers"),
    ('[axis]\nsettrf = [nan, 0, 0, 0, 0, 0]\n', "settrf must be 6 numbers (mm, deg), got nan"),
    ('[axis]\nsettrf = [true, 0, 0, 0, 0, 0]\n', "settrf must be 6 numbers"),
    ('[axis]\ntip = "long"\n', "[axis] has no settrf"),
    ('[[axis]]\nsettrf = [0, 0, 0, 0, 0, 0]\n', "[axis] must be a table"),
    ('tcp = "x"\n', "[tcp] must hold named tables"),
    ('[tcp.long]\ntcp_mm = 1979-05-27T07:32:00Z\n', "tcp_mm must be 3 numbers (mm), got a date/time"),
    ('[tcp.long]\ntcp_mm = [1, 2, 3]\nn_poses = 1.5\n', "n_poses must be a whole number"),
    ('[gravity]\nmass_kg = inf\ncom_mm = [0, 0, 0]\nforce_bias_N = [0, 0, 0]\n'
     'torque_bias_Nm = [0, 0, 0]\n', "mass_kg must be a number (kg), got inf"),
    ('[gravity]\nmass_kg = -0.1\ncom_mm = [0, 0, 0]\nforce_bias_N = [0, 0, 0]\n'
     'torque_bias_Nm = [0, 0, 0]\n', "mass_kg = -0.1 is not positive"),
    ('[meta]\nschema = 99\n', "written by a newer dentical"),
    ('[tcp\nx = 1', "not a valid TOML profile"),
])
def test_bad_profiles_are_refused_naming_the_key(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_profile(p)
    assert message in str(exc.value) and str(exc.value).startswith(str(p))
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("raw, message", [
    (b"# caf\xe9\n[axis]\n", "not UTF-8 text (byte 0xe9 at offset 5)"),
    (b"\x89PNG\r\n\x1a\n\x00\x00", "binary file"),
])
def test_non_text_profiles(tmp_path, raw, message):
    p = tmp_path / "bad.toml"
    p.write_bytes(raw)
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_profile(p)


def test_a_failed_save_leaves_the_profile_as_it_was(user_profile, tmp_path):
    before = user_profile.read_bytes()
    bad = GravitySection(mass=math.inf, com=np.zeros(3), force_bias=np.zeros(3),
                         torque_bias=np.zeros(3))
    with pytest.raises(InputError, match="non-finite"):
        update_profile(user_profile, bad)
    assert user_profile.read_bytes() == before
    broken = tmp_path / "broken.toml"
    broken.write_text("[axis]\nsettrf = [1, 2]\n")
    with pytest.raises(InputError, match="settrf"):
        update_profile(broken, TcpEntry(tcp=np.zeros(3)), name="long")
    assert broken.read_text() == "[axis]\nsettrf = [1, 2]\n"


def test_absent_and_required_files(tmp_path):
    assert not load_profile(tmp_path / "none.toml").exists
    with pytest.raises(InputError, match="no such profile"):
        load_profile(tmp_path / "none.toml", must_exist=True)
    with pytest.raises(InputError, match="is a directory"):
        load_profile(tmp_path)
    with pytest.raises(InputError, match=r"no \[axis\] section") as exc:
        load_profile(tmp_path / "none.toml").require_axis()
    assert exc.value.remedy == "axis"


finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e4, max_value=1e4)


@given(st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=6, max_size=6))
def test_tcp_and_axis_round_trip_to_15_digits(tmp_path_factory, tip_mm, settrf):
    p = tmp_path_factory.mktemp("p") / "p.toml"
    update_profile(p, TcpEntry(tcp=np.array(tip_mm) * 1e-3), name="x")
    scale = np.array([1e-3] * 3 + [np.pi / 180] * 3)
    update_profile(p, AxisSection(settrf=np.array(settrf) * scale))
    back = load_profile(p)
    np.testing.assert_allclose(back.tcp["x"].tcp * 1e3, tip_mm, rtol=1e-14, atol=1e-300)
    np.testing.assert_allclose(back.axis.settrf_mm_deg, settrf, rtol=1e-14, atol=1e-300)


def test_profile_show_prints_toml_and_json(user_profile):
    from dentical.cli import cli

    r = CliRunner().invoke(cli, ["profile", "show", str(user_profile)])
    assert r.exit_code == 0
    assert r.stdout == USER_FILE  # the file itself: TOML, comments and all
    r = CliRunner().invoke(cli, ["profile", "show", str(user_profile), "--json"])
    assert json.loads(r.stdout)["tcp"]["long"]["tcp_mm"] == [79.9, 0.1, 77.9]
