"""The emulated vehicle's parameters: hull, Prestero coefficients, actuators, control gains.

Everything lives in a TOML file (the packaged default is ``sitl_sim/data/remus100.toml``);
:func:`load_vehicle_params` validates it once, naming ``file: [table].key`` in every error.
Coefficients keep Prestero's names (``X_uu``, ``M_uuds``...), SI units, body axes x forward,
y starboard, z down, origin at the centre of buoyancy. Angles are degrees in the file and
radians here.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields
from importlib import resources
from pathlib import Path
from typing import Any

from companion.errors import ConfigError
from companion.input_files import UnusableInputError, read_input_text
from companion.table_reader import TableReader

_PACKAGED = "remus100.toml"


@dataclass(frozen=True, slots=True)
class Hull:
    """Rigid body: geometry, mass, weight and buoyancy, centre of gravity, inertia."""

    length_m: float
    nose_m: float  # the nose ahead of the origin (the centre of buoyancy), along body x
    diameter_m: float
    mass_kg: float
    weight_n: float
    buoyancy_n: float
    z_g_m: float
    I_xx: float
    I_yy: float
    I_zz: float


@dataclass(frozen=True, slots=True)
class Coefficients:
    """Prestero's hydrodynamic coefficients (kg, kg m, kg m^2, kg/m, ... as published)."""

    # added mass
    X_udot: float
    Y_vdot: float
    Z_wdot: float
    Y_rdot: float
    Z_qdot: float
    M_wdot: float
    N_vdot: float
    M_qdot: float
    N_rdot: float
    K_pdot: float
    # drag
    X_uu: float
    Y_vv: float
    Z_ww: float
    Y_rr: float
    Z_qq: float
    M_ww: float
    N_vv: float
    M_qq: float
    N_rr: float
    K_pp: float
    # body lift and Munk moment
    Y_uv: float
    Z_uw: float
    M_uw: float
    N_uv: float
    # added-mass cross terms
    X_wq: float
    X_qq: float
    X_vr: float
    X_rr: float
    Y_wp: float
    Y_ur: float
    Y_pq: float
    Z_uq: float
    Z_vp: float
    Z_rp: float
    M_uq: float
    M_vp: float
    M_rp: float
    N_ur: float
    N_wp: float
    N_pq: float
    # fin lift per radian (times u^2)
    Y_uudr: float
    Z_uuds: float
    M_uuds: float
    N_uudr: float


_COEFF_TABLES = {
    "added_mass": ("X_udot", "Y_vdot", "Z_wdot", "Y_rdot", "Z_qdot", "M_wdot", "N_vdot",
                   "M_qdot", "N_rdot", "K_pdot"),
    "drag": ("X_uu", "Y_vv", "Z_ww", "Y_rr", "Z_qq", "M_ww", "N_vv", "M_qq", "N_rr", "K_pp"),
    "lift": ("Y_uv", "Z_uw", "M_uw", "N_uv"),
    "cross_terms": ("X_wq", "X_qq", "X_vr", "X_rr", "Y_wp", "Y_ur", "Y_pq", "Z_uq", "Z_vp",
                    "Z_rp", "M_uq", "M_vp", "M_rp", "N_ur", "N_wp", "N_pq"),
    "fin_lift": ("Y_uudr", "Z_uuds", "M_uuds", "N_uudr"),
}


@dataclass(frozen=True, slots=True)
class Fins:
    """Rudders and stern planes: deflection limit, slew rate, first-order lag."""

    max_rad: float
    rate_rad_s: float
    lag_s: float


@dataclass(frozen=True, slots=True)
class Propeller:
    """Thrust limits (N), first-order lag, roll torque per newton of thrust (m)."""

    thrust_max_n: float
    thrust_min_n: float
    lag_s: float
    torque_per_thrust_m: float


@dataclass(frozen=True, slots=True)
class Thruster:
    """A tunnel thruster: force limit (N, symmetric), lag, position aft (-) / fore (+)."""

    force_max_n: float
    lag_s: float
    x_m: float


@dataclass(frozen=True, slots=True)
class ControlGains:
    """Inner-loop gains of the emulated autopilot (see :mod:`sitl_sim.control`)."""

    surge_max_mps: float
    cruise_speed_mps: float
    hold_speed_max_mps: float
    hold_radius_m: float
    pos_kp: float
    pos_kp_z: float
    pos_accel_max_mps2: float
    correction_speed_max_mps: float
    heave_speed_max_mps: float
    surge_kv: float
    sway_kv: float
    heave_kv: float
    yaw_kp: float
    yaw_rate_max_rad_s: float
    yaw_rate_kp: float
    pitch_kp: float
    pitch_rate_kp: float
    pitch_max_rad: float
    fin_speed_min_mps: float
    course_speed_low_mps: float
    course_speed_high_mps: float
    course_rate_tau_s: float
    current_tau_s: float


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """One vehicle file, validated."""

    name: str
    step_s: float
    hull: Hull
    coefficients: Coefficients
    fins: Fins
    propeller: Propeller
    lateral_thruster: Thruster
    vertical_thruster: Thruster
    control: ControlGains
    source_path: str = "<memory>"


# --------------------------------------------------------------------------- parsing
def _hull(r: TableReader) -> Hull:
    length = r.get_float("length", positive=True)
    h = Hull(
        length_m=length,
        nose_m=r.get_float("nose", positive=True, high=length),
        diameter_m=r.get_float("diameter", positive=True),
        mass_kg=r.get_float("mass", positive=True),
        weight_n=r.get_float("weight", positive=True),
        buoyancy_n=r.get_float("buoyancy", positive=True),
        z_g_m=r.get_float("z_g", non_negative=True, high=0.5),
        I_xx=r.get_float("I_xx", positive=True),
        I_yy=r.get_float("I_yy", positive=True),
        I_zz=r.get_float("I_zz", positive=True),
    )
    r.done()
    return h


def _coefficients(path: str, top: TableReader) -> Coefficients:
    values: dict[str, float] = {}
    for table, names in _COEFF_TABLES.items():
        r = TableReader(path, table, top.get_table(table))
        for name in names:
            values[name] = r.get_float(name)
        r.done()
    c = Coefficients(**values)
    for name in ("X_udot", "Y_vdot", "Z_wdot", "M_qdot", "N_rdot", "K_pdot"):
        if getattr(c, name) > 0.0:
            table = next(t for t, ns in _COEFF_TABLES.items() if name in ns)
            raise ConfigError(path, f"[{table}].{name}",
                              f"diagonal added mass must be <= 0, got {getattr(c, name)}")
    for name in ("X_uu", "Y_vv", "Z_ww", "M_qq", "N_rr", "K_pp"):
        if getattr(c, name) > 0.0:
            raise ConfigError(path, f"[drag].{name}",
                              f"must be <= 0 (a drag), got {getattr(c, name)}")
    return c


def _fins(r: TableReader) -> Fins:
    f = Fins(
        max_rad=math.radians(r.get_float("max_deg", positive=True, high=45.0)),
        rate_rad_s=math.radians(r.get_float("rate_deg_s", positive=True)),
        lag_s=r.get_float("lag_s", non_negative=True),
    )
    r.done()
    return f


def _propeller(r: TableReader) -> Propeller:
    p = Propeller(
        thrust_max_n=r.get_float("thrust_max", positive=True),
        thrust_min_n=r.get_float("thrust_min", high=0.0),
        lag_s=r.get_float("lag_s", non_negative=True),
        torque_per_thrust_m=r.get_float("torque_per_thrust", low=-1.0, high=1.0),
    )
    r.done()
    return p


def _thruster(r: TableReader) -> Thruster:
    t = Thruster(
        force_max_n=r.get_float("force_max", non_negative=True),
        lag_s=r.get_float("lag_s", non_negative=True),
        x_m=r.get_float("x", low=-5.0, high=5.0),
    )
    r.done()
    return t


def _control(r: TableReader) -> ControlGains:
    pos: dict[str, Any] = {"positive": True}
    g = ControlGains(
        surge_max_mps=r.get_float("surge_max", **pos),
        cruise_speed_mps=r.get_float("cruise_speed", **pos),
        hold_speed_max_mps=r.get_float("hold_speed_max", **pos),
        hold_radius_m=r.get_float("hold_radius", **pos),
        pos_kp=r.get_float("pos_kp", **pos),
        pos_kp_z=r.get_float("pos_kp_z", **pos),
        pos_accel_max_mps2=r.get_float("pos_accel_max", **pos),
        correction_speed_max_mps=r.get_float("correction_speed_max", **pos),
        heave_speed_max_mps=r.get_float("heave_speed_max", **pos),
        surge_kv=r.get_float("surge_kv", **pos),
        sway_kv=r.get_float("sway_kv", **pos),
        heave_kv=r.get_float("heave_kv", **pos),
        yaw_kp=r.get_float("yaw_kp", **pos),
        yaw_rate_max_rad_s=math.radians(r.get_float("yaw_rate_max_deg", **pos)),
        yaw_rate_kp=r.get_float("yaw_rate_kp", **pos),
        pitch_kp=r.get_float("pitch_kp", **pos),
        pitch_rate_kp=r.get_float("pitch_rate_kp", **pos),
        pitch_max_rad=math.radians(r.get_float("pitch_max_deg", positive=True, high=60.0)),
        fin_speed_min_mps=r.get_float("fin_speed_min", **pos),
        course_speed_low_mps=r.get_float("course_speed_low", non_negative=True),
        course_speed_high_mps=r.get_float("course_speed_high", **pos),
        course_rate_tau_s=r.get_float("course_rate_tau_s", **pos),
        current_tau_s=r.get_float("current_tau_s", **pos),
    )
    r.done()
    if g.cruise_speed_mps > g.surge_max_mps:
        raise r.error("cruise_speed", f"must not exceed surge_max ({g.surge_max_mps}), "
                                      f"got {g.cruise_speed_mps}")
    if g.course_speed_low_mps >= g.course_speed_high_mps:
        raise r.error("course_speed_low", f"must be below course_speed_high "
                                          f"({g.course_speed_high_mps}), "
                                          f"got {g.course_speed_low_mps}")
    return g


def parse_vehicle_params(data: Any, path: str = "<memory>") -> VehicleParams:
    """Validate a decoded vehicle TOML document; raises :class:`ConfigError` naming the key."""
    top = TableReader(path, "", data)
    name = top.get_str("name", "vehicle")
    step_s = top.get_float("step_s", low=1.0e-4, high=0.05)
    hull = _hull(TableReader(path, "hull", top.get_table("hull")))
    coefficients = _coefficients(path, top)
    params = VehicleParams(
        name=name,
        step_s=step_s,
        hull=hull,
        coefficients=coefficients,
        fins=_fins(TableReader(path, "fins", top.get_table("fins"))),
        propeller=_propeller(TableReader(path, "propeller", top.get_table("propeller"))),
        lateral_thruster=_thruster(
            TableReader(path, "lateral_thruster", top.get_table("lateral_thruster"))),
        vertical_thruster=_thruster(
            TableReader(path, "vertical_thruster", top.get_table("vertical_thruster"))),
        control=_control(TableReader(path, "control", top.get_table("control"))),
        source_path=path,
    )
    top.done()
    return params


def load_vehicle_params(path: str | Path | None = None) -> VehicleParams:
    """Read and validate a vehicle file; ``None`` reads the packaged REMUS 100 file."""
    if path is None:
        source = resources.files("sitl_sim").joinpath("data", _PACKAGED)
        shown = f"sitl_sim/data/{_PACKAGED}"
        try:
            text = source.read_text(encoding="utf-8")
        except OSError as exc:  # a broken installation
            raise ConfigError(shown, "file", f"cannot be read ({exc})") from exc
    else:
        shown = str(path)
        try:
            text = read_input_text(path)
        except UnusableInputError as exc:
            raise ConfigError(shown, "file", str(exc)) from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(shown, "file", f"is not valid TOML ({exc})") from exc
    return parse_vehicle_params(data, shown)


def coefficient_names() -> tuple[str, ...]:
    """Every coefficient field, in declaration order (for tests and documentation)."""
    return tuple(f.name for f in fields(Coefficients))
