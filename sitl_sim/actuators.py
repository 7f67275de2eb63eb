"""Actuator dynamics: propeller, rudder, stern planes, lateral and vertical tunnel thrusters.

Each actuator clips its command to its limits and follows it with a first-order lag, updated
exactly over one step (``x += (cmd - x) (1 - exp(-dt / tau))``); the fins also have a slew
rate. The values are then held over the dynamics step (zero-order hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sitl_sim.vehicle_params import VehicleParams


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """What the inner loops ask for: thrust (N), fin angles (rad), thruster forces (N)."""

    thrust_n: float = 0.0
    rudder_rad: float = 0.0
    stern_plane_rad: float = 0.0
    lateral_n: float = 0.0
    vertical_n: float = 0.0


ZERO_COMMAND = ActuatorCommand()


def _alpha(lag_s: float, dt_s: float) -> float:
    return 1.0 if lag_s <= 0.0 else 1.0 - math.exp(-dt_s / lag_s)


class Actuators:
    """The actuators' present values; :meth:`update` advances them by one step of ``dt_s``."""

    __slots__ = ("_a_fin", "_a_lat", "_a_prop", "_a_ver", "_fin_max", "_fin_step", "_lat_max",
                 "_t_max", "_t_min", "_ver_max", "lateral_n", "rudder_rad", "stern_plane_rad",
                 "thrust_n", "vertical_n")

    def __init__(self, params: VehicleParams, dt_s: float) -> None:
        pr, fins = params.propeller, params.fins
        lat, ver = params.lateral_thruster, params.vertical_thruster
        self._a_prop = _alpha(pr.lag_s, dt_s)
        self._a_fin = _alpha(fins.lag_s, dt_s)
        self._a_lat = _alpha(lat.lag_s, dt_s)
        self._a_ver = _alpha(ver.lag_s, dt_s)
        self._t_min, self._t_max = pr.thrust_min_n, pr.thrust_max_n
        self._fin_max, self._fin_step = fins.max_rad, fins.rate_rad_s * dt_s
        self._lat_max, self._ver_max = lat.force_max_n, ver.force_max_n
        self.thrust_n = 0.0
        self.rudder_rad = 0.0
        self.stern_plane_rad = 0.0
        self.lateral_n = 0.0
        self.vertical_n = 0.0

    def set_thrust(self, thrust_n: float) -> None:
        """Start with this thrust (the initial condition of a vehicle already moving)."""
        self.thrust_n = min(max(thrust_n, self._t_min), self._t_max)

    def update(self, cmd: ActuatorCommand) -> None:
        """Advance one step towards ``cmd`` (clipped to the limits)."""
        t = min(max(cmd.thrust_n, self._t_min), self._t_max)
        self.thrust_n += (t - self.thrust_n) * self._a_prop
        fmax, fstep, af = self._fin_max, self._fin_step, self._a_fin
        d = (min(max(cmd.rudder_rad, -fmax), fmax) - self.rudder_rad) * af
        self.rudder_rad += min(max(d, -fstep), fstep)
        d = (min(max(cmd.stern_plane_rad, -fmax), fmax) - self.stern_plane_rad) * af
        self.stern_plane_rad += min(max(d, -fstep), fstep)
        lm, vm = self._lat_max, self._ver_max
        self.lateral_n += (min(max(cmd.lateral_n, -lm), lm) - self.lateral_n) * self._a_lat
        self.vertical_n += (min(max(cmd.vertical_n, -vm), vm) - self.vertical_n) * self._a_ver
