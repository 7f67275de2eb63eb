"""The vehicle file: the packaged REMUS 100 loads; bad values name the file and the key."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path

import pytest

from companion.errors import ConfigError
from sitl_sim.vehicle_params import coefficient_names, load_vehicle_params, parse_vehicle_params


def _packaged_text() -> str:
    return resources.files("sitl_sim").joinpath("data", "remus100.toml").read_text("utf-8")


def test_packaged_file_has_the_published_values() -> None:
    p = load_vehicle_params()
    assert p.name == "remus100" and p.step_s == 0.01
    assert p.hull.mass_kg == 30.48 and p.hull.weight_n == 299.0 and p.hull.buoyancy_n == 306.0
    c = p.coefficients
    assert (c.X_uu, c.Y_uv, c.M_uw, c.N_uudr) == (-1.62, -28.6, 24.0, -6.15)
    assert c.Y_vv == c.Z_ww == -1310.0
    assert p.fins.max_rad == pytest.approx(math.radians(13.6))
    assert len(coefficient_names()) == 44


def test_an_explicit_path_loads_the_same(tmp_path: Path) -> None:
    f = tmp_path / "v.toml"
    f.write_text(_packaged_text(), encoding="utf-8")
    assert load_vehicle_params(f).coefficients == load_vehicle_params().coefficients


@pytest.mark.parametrize(("old", "new", "key"), [
    ("mass = 30.48", "mass = -1.0", "[hull].mass"),
    ("nose = 0.611", "nose = 1.5", "[hull].nose"),  # ahead of the hull's length
    ("nose = 0.611 ", "# ", "[hull].nose"),
    ("X_uu = -1.62", "X_uu = 1.62", "[drag].X_uu"),
    ("Y_vdot = -35.5", 'Y_vdot = "big"', "[added_mass].Y_vdot"),
    ("max_deg = 13.6", "max_deg = nan", "[fins].max_deg"),
    ("pos_kp = 0.5", "pos_kp = 0.5\nbogus = 1", "[control].bogus"),
    ("lag_s = 1.0  ", "#", "[propeller].lag_s"),
    ("step_s = 0.01", "step_s = 1.0", "step_s"),
])
def test_bad_values_name_file_and_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    text = _packaged_text()
    assert old in text
    f = tmp_path / "bad.toml"
    f.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_vehicle_params(f)
    assert info.value.key == key
    assert str(f) in str(info.value)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("new", "problem"), [
    # the sections read after step_s are no misspelt number (a scenario given as the
    # vehicle file has none of them, and the same error)
    ("", "step_s: is required"),
    ("step = 0.01", "step_s: is required (step is given: misspelt?)"),
])
def test_a_missing_step_names_only_an_unknown_key_as_misspelt(
        tmp_path: Path, new: str, problem: str) -> None:
    text = _packaged_text()
    assert "step_s = 0.01" in text and "mass = 30.48" in text
    f = tmp_path / "bad.toml"
    # [hull].mass, read after step_s, is refused only once step_s is given
    f.write_text(text.replace("step_s = 0.01", new, 1).replace("mass = 30.48", "mass = -1.0"),
                 encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_vehicle_params(f)
    assert str(info.value) == f"{f}: {problem}"


@pytest.mark.parametrize(("table", "key"), [
    (table, key) for table, keys in tomllib.loads(_packaged_text()).items()
    if isinstance(keys, dict) for key in keys
])
def test_every_missing_key_is_named_alone(table: str, key: str) -> None:
    # raised by done(): no check between the reads and done() trips on the placeholders
    data = tomllib.loads(_packaged_text())
    del data[table][key]
    with pytest.raises(ConfigError) as info:
        parse_vehicle_params(data, "v.toml")
    assert str(info.value) == f"v.toml: [{table}].{key}: is required"


def test_unreadable_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot be read"):
        load_vehicle_params(tmp_path / "missing.toml")
    f = tmp_path / "broken.toml"
    f.write_text("name = [", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_vehicle_params(f)


def test_every_coefficient_is_in_the_packaged_file() -> None:
    data = tomllib.loads(_packaged_text())
    listed = {k for t in ("added_mass", "drag", "lift", "cross_terms", "fin_lift")
              for k in data[t]}
    assert listed == set(coefficient_names())
