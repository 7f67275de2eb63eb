"""Bad scenario files are refused with one line naming the file, the key and the value."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import pytest

from companion.config import load_scenario, parse_scenario
from companion.errors import ConfigError

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.toml"


def paper_data() -> dict:
    return tomllib.loads(PAPER.read_text())


def test_paper_scenario_loads_with_radians_and_towards_current() -> None:
    sc = load_scenario(PAPER)
    assert sc.name == "paper"
    assert sc.start.yaw_rad == pytest.approx(math.radians(10.0))
    assert sc.current.velocity_ned[0] == pytest.approx(0.35 * math.cos(math.radians(45)))
    assert sc.current.velocity_ned[1] == pytest.approx(0.35 * math.sin(math.radians(45)))
    assert len(sc.no_fly) == 3
    assert sc.text.startswith("#")


def refused(data: dict, key_fragment: str, value_fragment: str = "") -> str:
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, "scn.toml")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith("scn.toml: ")
    assert key_fragment in msg, msg
    assert value_fragment in msg, msg
    return msg


def test_unknown_key_is_named() -> None:
    d = paper_data()
    d["vehicle"]["surge_maximum"] = 2.0
    refused(d, "[vehicle].surge_maximum", "unknown key")


def test_unknown_section_is_named() -> None:
    d = paper_data()
    d["vehicel"] = {}
    msg = refused(d, "[vehicel]", "unknown section")
    assert "([vehicle] is a section: misspelt?)" in msg, msg


def test_wrong_type_is_named() -> None:
    d = paper_data()
    d["vehicle"]["surge_max"] = "fast"
    refused(d, "[vehicle].surge_max", "'fast'")


def test_nan_is_refused() -> None:
    d = paper_data()
    d["current"]["speed"] = float("nan")
    refused(d, "[current].speed", "finite")


def test_nan_in_position_is_refused() -> None:
    d = paper_data()
    d["start"]["position"] = [1.0, float("nan"), 5.0]
    refused(d, "[start].position", "finite")


def test_non_positive_radius_is_refused() -> None:
    d = paper_data()
    d["no_fly"][1]["radius"] = -2.0
    refused(d, "[no_fly[1]].radius", "-2.0")


def test_more_zones_than_the_route_graph_takes_are_refused() -> None:
    # 560 zones asked the route graph for 7.7 GB and ended in a numpy traceback; 90 took
    # 23 GB and the kernel killed the process before its pairs were tested in blocks
    from companion.config import MAX_NO_FLY_ZONES  # noqa: PLC0415

    d = paper_data()
    far = [{"center": [500.0 + 20.0 * i, -300.0, 20.0], "radius": 1.0}
           for i in range(MAX_NO_FLY_ZONES + 1)]
    d["no_fly"] = far
    refused(d, "[[no_fly]]", f"{MAX_NO_FLY_ZONES + 1} zones")
    d["no_fly"] = far[:MAX_NO_FLY_ZONES]
    assert len(parse_scenario(d, "scn.toml").no_fly) == MAX_NO_FLY_ZONES


def test_non_positive_limit_is_refused() -> None:
    d = paper_data()
    d["vehicle"]["yaw_rate_max_deg"] = 0
    refused(d, "[vehicle].yaw_rate_max_deg", "> 0")


def test_surge_min_above_surge_max_is_refused() -> None:
    d = paper_data()
    d["vehicle"]["surge_min"] = 2.5
    refused(d, "[vehicle].surge_min", "2.5")


def test_a_start_faster_than_the_vehicle_is_refused_but_at_rest_is_not() -> None:
    d = paper_data()
    d["start"]["speed"] = 5.0
    refused(d, "[start].speed", "5.0 m/s is above the vehicle's surge_max (2.0 m/s)")
    d["start"]["speed"] = 0.0  # a vehicle at rest: where the emulator may start it
    assert parse_scenario(d).start.speed_mps == 0.0


@pytest.mark.parametrize(("section", "pitch"), [("start", 45.0), ("dock", -25.0)])
def test_a_pitch_beyond_the_vehicle_limit_is_refused(section: str, pitch: float) -> None:
    d = paper_data()
    d[section]["pitch_deg"] = pitch
    refused(d, f"[{section}].pitch_deg", f"{pitch:g} deg is beyond the vehicle's pitch_max_deg "
                                         "(20 deg)")


@pytest.mark.parametrize("speed", [0.3, 2.5])
def test_approach_speed_outside_the_surge_limits_is_refused(speed: float) -> None:
    # the planner would otherwise enter at the nearest surge in the limits, unasked
    d = paper_data()
    d["dock"]["approach_speed"] = speed
    refused(d, "[dock].approach_speed", f"{speed} m/s is outside the vehicle's surge limits")


@pytest.mark.parametrize("radius", [0.095, 0.05])
def test_a_mouth_no_wider_than_the_hull_is_refused(radius) -> None:
    # the guidance's clearance at the mouth (mouth radius less hull radius) would be zero
    # or less: no entry can clear the rim (and its line-up check divided by zero)
    d = paper_data()
    d["dock"]["mouth_radius"] = radius
    d["dock"]["throat_radius"] = 0.5 * radius
    refused(d, "[dock].mouth_radius", f"{radius} m is no wider than the hull (radius 0.095 m")


def test_start_inside_no_fly_zone_is_refused() -> None:
    d = paper_data()
    d["start"]["position"] = [80.0, 52.0, 6.0]
    refused(d, "[start].position", "no_fly[0]")


def test_dock_inside_no_fly_zone_is_refused() -> None:
    d = paper_data()
    d["no_fly"].append({"center": [151.0, 75.0, 10.0], "radius": 2.0})
    refused(d, "[dock].position", "no_fly[3]")


def test_start_outside_depth_limits_is_refused() -> None:
    d = paper_data()
    d["start"]["position"] = [50.0, 50.0, 0.2]
    refused(d, "[start].position", "depth 0.2")


def test_dock_outside_depth_limits_is_refused() -> None:
    d = paper_data()
    d["dock"]["position"] = [150.0, 75.0, 120.0]
    refused(d, "[dock].position", "depth 120.0")


def test_blocked_approach_cone_is_refused() -> None:
    d = paper_data()
    # dock yaw 0: the corridor runs from the mouth towards the south (x decreasing)
    d["no_fly"].append({"center": [142.0, 75.0, 10.0], "radius": 1.0})
    refused(d, "no_fly[3]", "approach corridor")


def test_missing_required_key_is_named() -> None:
    d = paper_data()
    del d["dock"]["mouth_radius"]
    refused(d, "[dock].mouth_radius", "required")


def problem(data: dict) -> str:
    with pytest.raises(ConfigError) as info:
        parse_scenario(data, "scn.toml")
    return str(info.value)


@pytest.mark.parametrize("key", ["heave_max", "depth_min", "surge_min"])
def test_a_missing_key_names_no_valid_key_read_after_it_as_misspelt(key: str) -> None:
    # raised at once, "heave_max is required" took accel_max, not yet read, for its typo
    d = paper_data()
    del d["vehicle"][key]
    assert problem(d) == f"scn.toml: [vehicle].{key}: is required"


OPTIONAL = {("start", "pitch_deg"), ("dock", "pitch_deg")}


@pytest.mark.parametrize(("section", "key"), [
    (section, key) for section in ("vehicle", "start", "dock")
    for key in tomllib.loads(PAPER.read_text())[section] if (section, key) not in OPTIONAL
])
def test_every_missing_key_is_named_alone(section: str, key: str) -> None:
    # raised by done(): no check between the reads and done() trips on the placeholders
    d = paper_data()
    del d[section][key]
    assert problem(d) == f"scn.toml: [{section}].{key}: is required"


@pytest.mark.parametrize("key", ["center", "radius"])
def test_a_no_fly_zone_missing_a_key_is_named(key: str) -> None:
    d = paper_data()
    del d["no_fly"][2][key]
    assert problem(d) == f"scn.toml: [no_fly[2]].{key}: is required"


def test_a_misspelt_key_is_named_beside_the_missing_one() -> None:
    d = paper_data()
    d["dock"]["mouth_radiu"] = d["dock"].pop("mouth_radius")
    assert problem(d) == ("scn.toml: [dock].mouth_radius: is required "
                          "([dock].mouth_radiu is given: misspelt?)")


def test_a_missing_key_wins_over_an_unknown_one_and_a_bad_value_read_after_it() -> None:
    # as when it was raised at once: the first error in read order, the unknown keys last
    d = paper_data()
    del d["vehicle"]["heave_max"]
    d["vehicle"]["colour"] = "red"
    assert problem(d) == "scn.toml: [vehicle].heave_max: is required"
    d["vehicle"]["depth_max"] = "deep"  # read after heave_max
    assert problem(d) == "scn.toml: [vehicle].heave_max: is required"
    d["vehicle"]["surge_max"] = "fast"  # read before it
    refused(d, "[vehicle].surge_max", "'fast'")


def test_a_table_is_not_named_as_a_missing_number_misspelt() -> None:
    d = paper_data()
    d["vehicle"]["heave_maxx"] = {"value": d["vehicle"].pop("heave_max")}
    assert problem(d) == "scn.toml: [vehicle].heave_max: is required"
    d["vehicle"]["heave_max"] = 0.5
    refused(d, "[vehicle.heave_maxx]", "unknown section")


def test_a_missing_section_names_no_section_read_after_it_as_misspelt() -> None:
    d = paper_data()
    del d["dock"]
    assert problem(d) == "scn.toml: dock: is required"
    d["dokc"] = {}
    assert problem(d) == "scn.toml: dock: is required (dokc is given: misspelt?)"


def test_bad_enum_is_named() -> None:
    d = paper_data()
    d["planner"] = {"solver": "magic"}
    refused(d, "[planner].solver", "'magic'")


@pytest.mark.parametrize(("key", "default", "other", "bad"), [
    ("route", "graph", "turns", "dubins"),  # the graph's route unless the turns are asked for
    ("cone_entry", "axis", "off-axis", "edge"),  # down the axis unless off it is asked for
])
def test_a_planner_choice_is_its_default_unless_another_is_asked_for(
        key: str, default: str, other: str, bad: str) -> None:
    d = paper_data()
    assert getattr(parse_scenario(d, "scn.toml").planner, key) == default
    d["planner"][key] = other
    assert getattr(parse_scenario(d, "scn.toml").planner, key) == other
    d["planner"][key] = bad
    refused(d, f"[planner].{key}", f"must be one of {default}, {other}, got '{bad}'")


def test_unreadable_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot be read"):
        load_scenario(tmp_path / "missing.toml")


def test_invalid_toml_is_a_config_error(tmp_path: Path) -> None:
    p = tmp_path / "bad.toml"
    p.write_text("[vehicle\nlength = 1")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_scenario(p)


def test_plan_timeout_not_above_the_plan_lead_is_refused() -> None:
    d = paper_data()
    d["companion"] = {"plan_lead_s": 20.0, "plan_timeout_s": 20.0}
    refused(d, "[companion].plan_timeout_s", "cap (20 s), got 20")
    # nor below the cap on the learnt latency (15 s), whatever the first guess
    d["companion"] = {"plan_lead_s": 3.0, "plan_timeout_s": 10.0}
    refused(d, "[companion].plan_timeout_s", "cap (15 s), got 10")


def test_a_nose_ahead_of_the_hull_or_behind_it_is_refused() -> None:
    d = paper_data()
    assert parse_scenario(d, "scn.toml").companion.nose_ahead_m == 0.611
    d["companion"] = {"nose_ahead_m": 1.7}  # the paper's vehicle is 1.6 m long
    refused(d, "[companion].nose_ahead_m", "must be at most the vehicle's length (1.6 m), "
                                           "got 1.7")
    d["companion"] = {"nose_ahead_m": -0.1}
    refused(d, "[companion].nose_ahead_m", "got -0.1")


# finite values far beyond anything physical crashed the emulator's msg.pack (MAVLink's
# float32 fields) or planned nonsense; each is refused naming the bound it breaks
@pytest.mark.parametrize(("section", "key", "value", "bound"), [
    ("start", "position", [1e39, 50.0, 5.0], "within +-100000 m on each axis"),
    ("dock", "position", [1e12, 75.0, 10.0], "within +-100000 m on each axis"),
    ("current", "speed", 1e300, "<= 5 m/s"),
    ("start", "speed", 6.0, "<= 5 m/s"),
    ("vehicle", "surge_max", 6.0, "<= 5 m/s"),
    ("start", "yaw_deg", 1e300, "<= 360 deg"),
    ("dock", "yaw_deg", -400.0, ">= -360 deg"),
    ("current", "direction_deg", 1e300, "<= 360 deg"),
    ("companion", "replan_period_s", 1e300, "<= 1e+06"),
    ("vehicle", "length", 1e300, "<= 1e+06"),
])
def test_a_number_beyond_its_bound_is_refused_naming_the_bound(
        section: str, key: str, value: object, bound: str) -> None:
    d = paper_data()
    d.setdefault(section, {})[key] = value
    msg = refused(d, f"[{section}].{key}", f"must be {bound}")
    assert "bound on" in msg and repr(value) in msg, msg


def test_angles_within_a_turn_either_way_are_kept() -> None:
    d = paper_data()
    d["start"]["yaw_deg"], d["dock"]["yaw_deg"] = 360.0, -360.0
    sc = parse_scenario(d, "scn.toml")
    assert sc.start.yaw_rad == pytest.approx(2.0 * math.pi)
    assert sc.dock.yaw_rad == pytest.approx(-2.0 * math.pi)


def test_a_config_error_crosses_processes_whole() -> None:
    # a campaign's worker raises it for a drawn scenario: the parent gets the same error
    import pickle  # noqa: PLC0415

    from companion.errors import ConfigError  # noqa: PLC0415

    err = ConfigError("c.toml", "[current].speed", "must be within [0, 0.2], got 0.35")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is ConfigError and str(back) == str(err)
    assert (back.path, back.key, back.problem) == (err.path, err.key, err.problem)


def test_a_positive_limit_below_a_millionth_of_its_unit_is_refused() -> None:
    # 1e-320 deg/s (positive, subnormal) made the planner's turning radius infinite: a NaN
    # traceback in the bounded turns
    d = paper_data()
    d["vehicle"]["yaw_rate_max_deg"] = 1e-320
    refused(d, "[vehicle].yaw_rate_max_deg", "must be >= 1e-06 (a millionth of its unit")
    d["vehicle"]["yaw_rate_max_deg"] = 1e-6
    assert parse_scenario(d, "scn.toml").vehicle.yaw_rate_max_rad_s > 0.0
