"""The scenario's ``[sim]`` table: how the emulator behaves, validated once at load.

Top-level keys of ``[sim]`` set the autopilot's identity and behaviour; the sub-tables
``[sim.beacon]``, ``[sim.dock_truth]``, ``[sim.faults]`` and ``[sim.current]`` set the dock
beacon, where the dock really is, the link faults and the ocean's variability. Every key is
optional; a missing ``[sim]`` table gives an ideal ArduSub 4.7 emulator. Angles in ``_deg``
keys are degrees in the file and radians here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.config import Scenario, load_scenario
from companion.errors import ConfigError
from companion.table_reader import ANGLE, POSITION, SPEED, TableReader
from sitl_sim.ocean import STEP_S as OCEAN_STEP_S

ARDUSUB_VERSIONS = ("4.7", "4.8")
FAILSAFE_ACTIONS = ("disabled", "warn", "disarm", "depth_hold", "surface")
Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class BeaconConfig:
    """The dock's position sensor, reported as LANDING_TARGET."""

    enabled: bool = True
    rate_hz: float = 1.0
    noise_m: float = 0.0  # standard deviation per axis, each report
    bias_m: Vec3 = (0.0, 0.0, 0.0)  # constant error added to every report, NED
    dropout: float = 0.0  # probability that a due report is not sent
    max_range_m: float = 0.0  # 0: unlimited
    component_id: int = 1


@dataclass(frozen=True, slots=True)
class DockTruthConfig:
    """Where the dock really is, against the scenario's ``[dock]`` (the companion's belief)."""

    offset_m: Vec3 = (0.0, 0.0, 0.0)
    yaw_offset_rad: float = 0.0
    drift_mps: Vec3 = (0.0, 0.0, 0.0)  # the true dock moves at this NED velocity


@dataclass(frozen=True, slots=True)
class FaultConfig:
    """Link and sensor faults; times in simulated seconds."""

    loss_in: float = 0.0  # probability a received frame is dropped
    loss_out: float = 0.0  # probability a sent frame is dropped
    latency_s: float = 0.0  # added one-way delay, both directions
    blackout_start_s: float = 0.0
    blackout_duration_s: float = 0.0  # 0: no blackout; nothing is sent inside the window
    position_noise_m: float = 0.0  # white noise on reported positions, per axis
    # a window without a position estimate (an EKF that lost it): no LOCAL_POSITION_NED nor
    # GLOBAL_POSITION_INT, the attitude still sent; 0: none
    position_loss_start_s: float = 0.0
    position_loss_duration_s: float = 0.0

    @property
    def position_lost_s(self) -> tuple[float, float]:
        """The window without a position, [from, to) in simulated seconds."""
        return (self.position_loss_start_s,
                self.position_loss_start_s + self.position_loss_duration_s)


@dataclass(frozen=True, slots=True)
class CurrentVariation:
    """Ocean variability on top of the scenario's ``[current]`` (first-order Gauss-Markov
    on speed and direction, and one scheduled step change)."""

    speed_mu: float = 0.0  # 1/s, 0: constant speed
    speed_noise: float = 0.0  # white-noise amplitude of the speed process
    speed_min_mps: float = 0.0
    speed_max_mps: float = 0.0  # 0: the bound on speeds (SPEED, 5 m/s)
    direction_mu: float = 0.0
    direction_noise: float = 0.0  # rad amplitude
    direction_dev_max_rad: float = math.pi
    change_time_s: float = -1.0  # < 0: no scheduled change
    change_speed_mps: float = 0.0
    change_direction_rad: float = 0.0
    change_ramp_s: float = 0.0

    @property
    def speed_top_mps(self) -> float:
        """The current's greatest speed: ``speed_max_mps``, or the bound on speeds."""
        return self.speed_max_mps if self.speed_max_mps > 0.0 else SPEED.limit


@dataclass(frozen=True, slots=True)
class SimConfig:
    """Everything ``[sim]`` sets."""

    ardusub_version: str = "4.7"
    system_id: int = 1
    component_id: int = 1
    vehicle_file: str = ""  # "" : the packaged REMUS 100 parameters
    seed: int = 0
    ekf_origin_delay_s: float = 0.0  # no position estimate before this simulated time
    origin_lat_deg: float = 47.0
    origin_lon_deg: float = 8.0
    origin_alt_m: float = 0.0
    signing_key_file: str = ""
    failsafe_gcs: str = "disarm"
    failsafe_gcs_timeout_s: float = 5.0
    gcs_system_id: int = 255
    max_entry_speed_mps: float = 0.0  # 0: the [dock] entry speed limit
    beacon: BeaconConfig = field(default_factory=BeaconConfig)
    dock_truth: DockTruthConfig = field(default_factory=DockTruthConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    current: CurrentVariation = field(default_factory=CurrentVariation)

    @property
    def accel_with_posvel(self) -> bool:
        """ArduSub 4.8 accepts acceleration together with position and velocity."""
        return self.ardusub_version != "4.7"


def _probability(r: TableReader, name: str, default: float) -> float:
    return r.get_float(name, default, low=0.0, high=1.0)


def _beacon(r: TableReader) -> BeaconConfig:
    d = BeaconConfig()
    b = BeaconConfig(
        enabled=r.get_bool("enabled", d.enabled),
        rate_hz=r.get_float("rate_hz", d.rate_hz, positive=True, high=100.0),
        noise_m=r.get_float("noise_m", d.noise_m, non_negative=True, bound=POSITION),
        bias_m=r.get_vec3("bias_m", list(d.bias_m)),
        dropout=_probability(r, "dropout", d.dropout),
        max_range_m=r.get_float("max_range_m", d.max_range_m, non_negative=True,
                                bound=POSITION),
        component_id=r.get_int("component_id", d.component_id, low=1, high=255),
    )
    r.done()
    return b


def _dock_truth(r: TableReader) -> DockTruthConfig:
    d = DockTruthConfig()
    t = DockTruthConfig(
        offset_m=r.get_vec3("offset_m", list(d.offset_m)),
        yaw_offset_rad=math.radians(r.get_float("yaw_offset_deg", 0.0, low=-180.0, high=180.0)),
        drift_mps=r.get_vec3("drift_mps", list(d.drift_mps), bound=SPEED),
    )
    r.done()
    return t


def _faults(r: TableReader) -> FaultConfig:
    d = FaultConfig()
    f = FaultConfig(
        loss_in=_probability(r, "loss_in", d.loss_in),
        loss_out=_probability(r, "loss_out", d.loss_out),
        latency_s=r.get_float("latency_s", d.latency_s, non_negative=True, high=60.0),
        blackout_start_s=r.get_float("blackout_start_s", d.blackout_start_s, non_negative=True),
        blackout_duration_s=r.get_float("blackout_duration_s", d.blackout_duration_s,
                                        non_negative=True),
        position_noise_m=r.get_float("position_noise_m", d.position_noise_m, non_negative=True,
                                     bound=POSITION),
        position_loss_start_s=r.get_float("position_loss_start_s", d.position_loss_start_s,
                                          non_negative=True),
        position_loss_duration_s=r.get_float("position_loss_duration_s",
                                             d.position_loss_duration_s, non_negative=True),
    )
    r.done()
    return f


def _current(r: TableReader) -> CurrentVariation:
    d = CurrentVariation()
    c = CurrentVariation(
        speed_mu=r.get_float("speed_mu", d.speed_mu, non_negative=True),
        speed_noise=r.get_float("speed_noise", d.speed_noise, non_negative=True),
        speed_min_mps=r.get_float("speed_min", d.speed_min_mps, non_negative=True, bound=SPEED),
        speed_max_mps=r.get_float("speed_max", d.speed_max_mps, non_negative=True, bound=SPEED),
        direction_mu=r.get_float("direction_mu", d.direction_mu, non_negative=True),
        direction_noise=r.get_float("direction_noise", d.direction_noise, non_negative=True),
        direction_dev_max_rad=math.radians(r.get_float("direction_dev_max_deg", 180.0,
                                                       non_negative=True, high=180.0)),
        change_time_s=(r.get_float("change_time_s", non_negative=True)
                       if r.has("change_time_s") else d.change_time_s),
        change_speed_mps=r.get_float("change_speed", d.change_speed_mps, non_negative=True,
                                     bound=SPEED),
        change_direction_rad=math.radians(r.get_float("change_direction_deg", 0.0,
                                                      bound=ANGLE)),
        change_ramp_s=r.get_float("change_ramp_s", d.change_ramp_s, non_negative=True),
    )
    r.done()
    if c.speed_max_mps > 0.0 and c.speed_min_mps > c.speed_max_mps:
        raise r.error("speed_min", f"must not exceed speed_max ({c.speed_max_mps}), "
                                   f"got {c.speed_min_mps}")
    top = c.speed_top_mps
    if c.change_time_s >= 0.0 and not c.speed_min_mps <= c.change_speed_mps <= top:
        raise r.error("change_speed", f"must be within speed_min..speed_max "
                                      f"[{c.speed_min_mps:g}, {top:g}], got {c.change_speed_mps}")
    for key, mu in (("speed_mu", c.speed_mu), ("direction_mu", c.direction_mu)):
        if mu * OCEAN_STEP_S >= 1.0:  # the Gauss-Markov step would overshoot its mean
            raise r.error(key, f"must be below {1.0 / OCEAN_STEP_S:g} (1/s), got {mu}")
    return c


def parse_sim_config(path: str, table: Mapping[str, Any]) -> SimConfig:
    """Validate a ``[sim]`` table; raises ``ConfigError`` naming ``file: [sim].key``."""
    r = TableReader(path, "sim", table)
    d = SimConfig()
    cfg = SimConfig(
        ardusub_version=r.get_str("ardusub_version", d.ardusub_version,
                                  choices=ARDUSUB_VERSIONS),
        system_id=r.get_int("system_id", d.system_id, low=1, high=254),
        component_id=r.get_int("component_id", d.component_id, low=1, high=255),
        vehicle_file=r.get_str("vehicle_file", d.vehicle_file),
        seed=r.get_int("seed", d.seed, low=0),
        ekf_origin_delay_s=r.get_float("ekf_origin_delay_s", d.ekf_origin_delay_s,
                                       non_negative=True),
        # assumed: not at a pole, where the flat-earth longitude (east / cos(lat)) is
        # infinite (GLOBAL_POSITION_INT's int32 overflowed there)
        origin_lat_deg=r.get_float("origin_lat_deg", d.origin_lat_deg, low=-89.0, high=89.0),
        origin_lon_deg=r.get_float("origin_lon_deg", d.origin_lon_deg, low=-180.0, high=180.0),
        origin_alt_m=r.get_float("origin_alt_m", d.origin_alt_m, bound=POSITION),
        signing_key_file=r.get_str("signing_key_file", d.signing_key_file),
        failsafe_gcs=r.get_str("failsafe_gcs", d.failsafe_gcs, choices=FAILSAFE_ACTIONS),
        failsafe_gcs_timeout_s=r.get_float("failsafe_gcs_timeout_s", d.failsafe_gcs_timeout_s,
                                           positive=True),
        gcs_system_id=r.get_int("gcs_system_id", d.gcs_system_id, low=1, high=255),
        max_entry_speed_mps=(r.get_float("max_entry_speed", positive=True, bound=SPEED)
                             if r.has("max_entry_speed") else d.max_entry_speed_mps),
        beacon=_beacon(TableReader(path, "sim.beacon", r.get_table("beacon"))),
        dock_truth=_dock_truth(TableReader(path, "sim.dock_truth", r.get_table("dock_truth"))),
        faults=_faults(TableReader(path, "sim.faults", r.get_table("faults"))),
        current=_current(TableReader(path, "sim.current", r.get_table("current"))),
    )
    r.done()
    return cfg


def sim_config_of(scenario: Scenario) -> SimConfig:
    """The validated ``[sim]`` table of a loaded scenario, and the scenario's current
    within its ``[sim.current]`` speed limits."""
    cfg = parse_sim_config(scenario.source_path, scenario.sim)
    v = cfg.current
    top = v.speed_top_mps
    if not v.speed_min_mps <= scenario.current.speed_mps <= top:
        raise ConfigError(scenario.source_path, "[current].speed",
                          f"must be within [sim.current] speed_min..speed_max "
                          f"[{v.speed_min_mps:g}, {top:g}], got {scenario.current.speed_mps}")
    return cfg


def load_whole_scenario(path: str | Path) -> Scenario:
    """A scenario file loaded and checked whole, its ``[sim]`` section included (the
    contract: an unknown key or a wrong type anywhere is a clear error), for every command
    that reads a config, whether it starts an emulator or not. Raises ``ConfigError``."""
    scenario = load_scenario(path)
    sim_config_of(scenario)
    return scenario
