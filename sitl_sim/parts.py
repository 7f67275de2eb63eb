"""The emulator's parts built from a scenario and its ``[sim]`` table: the ocean, the
vehicle's parameters and physics, the signing key; and the check that the files ``[sim]``
names can be read, for what starts an emulator (``companion demo``, a closed-loop
campaign) before anything starts. Each raises ``ConfigError`` naming the scenario file
and the key."""

from __future__ import annotations

from companion.config import Scenario
from companion.errors import ConfigError
from companion.scenario_files import beside_config
from sitl_sim.links import load_signing_key
from sitl_sim.ocean import Ocean, OceanParams
from sitl_sim.physics import VehicleSim
from sitl_sim.sim_config import SimConfig
from sitl_sim.vehicle_params import VehicleParams, load_vehicle_params


def ocean_params(scenario: Scenario, sim: SimConfig) -> OceanParams:
    """The scenario's ``[current]`` with the variability of ``[sim.current]``; without a
    ``speed_max`` the current is clipped at the bound on speeds (5 m/s), which its noise
    could otherwise take anywhere."""
    v = sim.current
    try:
        return OceanParams(
            speed_mps=scenario.current.speed_mps, direction_rad=scenario.current.direction_rad,
            mu_speed=v.speed_mu, noise_speed=v.speed_noise, speed_min_mps=v.speed_min_mps,
            speed_max_mps=v.speed_top_mps,
            mu_direction=v.direction_mu, noise_direction=v.direction_noise,
            direction_dev_max_rad=v.direction_dev_max_rad,
            change_time_s=v.change_time_s if v.change_time_s >= 0.0 else None,
            change_speed_mps=v.change_speed_mps, change_direction_rad=v.change_direction_rad,
            change_ramp_s=v.change_ramp_s)
    except ValueError as exc:
        raise ConfigError(scenario.source_path, "[sim.current]", str(exc)) from exc


def vehicle_params_of(scenario: Scenario, sim: SimConfig) -> VehicleParams:
    """The vehicle of ``[sim].vehicle_file`` (the packaged REMUS 100 without one); raises
    ``ConfigError`` naming the scenario file, the key and the vehicle file, and for a bad
    value in it (or a file that is no vehicle file) its key there too."""
    if not sim.vehicle_file:
        return load_vehicle_params(None)
    path = beside_config(scenario, sim.vehicle_file)
    try:
        return load_vehicle_params(path)
    except ConfigError as exc:
        inside = "" if exc.key == "file" else f"{exc.key}: "
        raise ConfigError(scenario.source_path, "[sim].vehicle_file",
                          f"{path}: {inside}{exc.problem}") from exc


def signing_key_of(scenario: Scenario, sim: SimConfig) -> bytes | None:
    """The key of ``[sim].signing_key_file``, or None to sign nothing; raises
    ``ConfigError`` naming the scenario file and the key."""
    if not sim.signing_key_file:
        return None
    path = beside_config(scenario, sim.signing_key_file)
    try:
        return load_signing_key(str(path))
    except ConfigError as exc:
        raise ConfigError(scenario.source_path, "[sim].signing_key_file",
                          f"{path}: {exc.problem}") from exc


def check_emulator_files(scenario: Scenario, sim: SimConfig) -> None:
    """Read the files ``[sim]`` names, as the emulator will: what starts an emulator
    (``companion demo``, a closed-loop campaign) refuses a bad one before anything starts.
    Raises ``ConfigError``."""
    vehicle_params_of(scenario, sim)
    signing_key_of(scenario, sim)


def make_vehicle(scenario: Scenario, sim: SimConfig) -> VehicleSim:
    """The physics facade for this scenario (start pose, ocean, vehicle parameters)."""
    params = vehicle_params_of(scenario, sim)
    ocean = Ocean(ocean_params(scenario, sim), seed=sim.seed)
    s = scenario.start
    return VehicleSim(params, ocean, s.position_ned_m, s.yaw_rad, pitch_rad=s.pitch_rad,
                      speed_mps=s.speed_mps)
