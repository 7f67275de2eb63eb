"""The emulator's physics facade: one vehicle in one ocean, advanced in fixed steps.

:class:`VehicleSim` joins the dynamics (:mod:`sitl_sim.dynamics`), the actuators, the ocean
and the inner loops (:mod:`sitl_sim.control`); the autopilot emulation calls only this.
Time starts at 0 and advances by ``dt_s`` per :meth:`VehicleSim.step`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

from sitl_sim.actuators import ZERO_COMMAND, Actuators
from sitl_sim.control import GuidedTarget, Hold, InnerLoops
from sitl_sim.dynamics import STATE_SIZE, make_stepper
from sitl_sim.ocean import Ocean
from sitl_sim.vehicle_params import VehicleParams

__all__ = ["GuidedTarget", "TruthState", "VehicleSim"]

Vec3 = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class TruthState:
    """The vehicle's true state at ``time_s`` (NED, body axes x forward y starboard z down)."""

    time_s: float
    position_ned_m: Vec3
    velocity_ned_mps: Vec3       # over ground
    velocity_body_mps: Vec3      # u, v, w through the water
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rates_body_rad_s: Vec3       # p, q, r
    current_ned_mps: Vec3
    propeller_thrust_n: float
    rudder_rad: float
    stern_plane_rad: float
    lateral_thrust_n: float = 0.0
    vertical_thrust_n: float = 0.0
    accel_ned_mps2: Vec3 = (0.0, 0.0, 0.0)  # over ground, from the last step

    @property
    def depth_m(self) -> float:
        return self.position_ned_m[2]

    @property
    def ground_speed_mps(self) -> float:
        return math.hypot(*self.velocity_ned_mps)


def _ground_velocity(x: list[float], c: Vec3) -> Vec3:
    phi, th, psi, u, v, w = x[3], x[4], x[5], x[6], x[7], x[8]
    sph, cph, sth, cth = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
    sps, cps = math.sin(psi), math.cos(psi)
    return (cps * cth * u + (cps * sth * sph - sps * cph) * v
            + (cps * sth * cph + sps * sph) * w + c[0],
            sps * cth * u + (sps * sth * sph + cps * cph) * v
            + (sps * sth * cph - cps * sph) * w + c[1],
            -sth * u + cth * sph * v + cth * cph * w + c[2])


class VehicleSim:
    """A REMUS-class AUV with its autopilot's inner loops, in a current.

    ``speed_mps`` is the initial surge through the water (the propeller starts at the thrust
    that holds it). Stepping never allocates more than the returned :class:`TruthState`.
    """

    def __init__(  # noqa: PLR0917 (the facade signature is a contract)
            self, params: VehicleParams, ocean: Ocean, position_ned_m: Iterable[float],
                 yaw_rad: float, pitch_rad: float = 0.0, speed_mps: float = 0.0,
                 dt_s: float | None = None) -> None:
        pos = tuple(float(p) for p in position_ned_m)
        values = (*pos, yaw_rad, pitch_rad, speed_mps)
        if len(pos) != 3 or not all(math.isfinite(v) for v in values):
            raise ValueError(f"VehicleSim: position must be 3 finite numbers and the angles and "
                             f"speed finite, got {position_ned_m!r}, {yaw_rad!r}, "
                             f"{pitch_rad!r}, {speed_mps!r}")
        dt = params.step_s if dt_s is None else float(dt_s)
        if not 1e-4 <= dt <= 0.05:
            raise ValueError(f"VehicleSim: dt_s must be within [1e-4, 0.05] s, got {dt_s!r}")
        self._params = params
        self._ocean = ocean
        self._dt = dt
        self._k = 0
        self._step = make_stepper(params)
        self._act = Actuators(params, dt)
        self._loops = InnerLoops(params, dt)
        x = [0.0] * STATE_SIZE
        x[0], x[1], x[2] = pos
        x[4], x[5] = float(pitch_rad), math.remainder(float(yaw_rad), 2.0 * math.pi)
        x[6] = float(speed_mps)
        self._x = x
        self._act.set_thrust(-params.coefficients.X_uu * speed_mps * abs(speed_mps))
        c = ocean.current_ned(0.0)
        self._c: Vec3 = (float(c[0]), float(c[1]), float(c[2]))
        self._loops.reset(self._c[0], self._c[1])
        self._hold: GuidedTarget | None = None
        self._was_armed = False
        self._vg = _ground_velocity(x, self._c)
        self._accel: Vec3 = (0.0, 0.0, 0.0)
        self._state = self._make_state()

    @property
    def params(self) -> VehicleParams:
        return self._params

    @property
    def dt_s(self) -> float:
        return self._dt

    @property
    def state(self) -> TruthState:
        return self._state

    @property
    def time_s(self) -> float:
        return self._k * self._dt

    def hold_target(self) -> GuidedTarget:
        """'Hold here': the active hold if the last step held, else the stopping point ahead
        of the present position with the present depth and yaw (no velocity feed-forward)."""
        if self._hold is not None:
            return self._hold
        return self._stopping_target()

    def _stopping_target(self) -> GuidedTarget:
        """Where the vehicle can stop (ArduPilot's stopping point): the present position plus
        ``v |v| / (2 a)`` over ground horizontally, ``a`` the position loop's acceleration
        limit; the present depth and yaw."""
        x, vg = self._x, self._vg
        reach = math.hypot(vg[0], vg[1]) / (2.0 * self._params.control.pos_accel_max_mps2)
        return GuidedTarget(position_ned_m=(x[0] + vg[0] * reach, x[1] + vg[1] * reach, x[2]),
                            yaw_rad=x[5])

    def step(self, target: GuidedTarget | None, armed: bool,
             hold: Hold = Hold.POSITION) -> TruthState:
        """Advance one fixed step.

        ``armed=False``, or armed with ``target None`` and ``hold`` NONE: all actuators
        commanded to zero (the vehicle drifts with the current and rises slowly: it is
        positively buoyant). Armed with ``target None``: hold the depth and heading of the
        moment the hold began and (POSITION) the stopping point ahead of the position then
        (:meth:`hold_target`): station keeping on the thrusters, surge only to correct the
        position, in a current the nose turns into it; or (DEPTH) no water speed, drifting
        with the current. Otherwise track ``target``.
        """
        x, c = self._x, self._c
        if not armed or (target is None and hold is Hold.NONE):
            cmd = ZERO_COMMAND
            self._hold = None
        else:
            if not self._was_armed:
                self._loops.reset(c[0], c[1])
            if target is None:
                if self._hold is None:
                    self._hold = self._stopping_target()
                target = self._hold
                if hold is Hold.DEPTH:  # the held depth and heading, here, in the current
                    held = target.position_ned_m  # a stopping point always has one
                    assert held is not None
                    target = GuidedTarget(position_ned_m=(x[0], x[1], held[2]),
                                          velocity_ned_mps=(c[0], c[1], 0.0),
                                          yaw_rad=target.yaw_rad)
            else:
                self._hold = None
            cmd = self._loops.update(target, x, c[0], c[1])
        self._was_armed = armed
        act = self._act
        act.update(cmd)
        self._step(x, act.thrust_n, act.rudder_rad, act.stern_plane_rad, act.lateral_n,
                   act.vertical_n, c[0], c[1], c[2], self._dt)
        if x[2] < 0.0:  # at the surface: no flying (buoyancy above the water is not modelled)
            x[2] = 0.0
            if x[8] < 0.0 and abs(x[4]) < 1.0:
                x[8] = 0.0
        self._k += 1
        cv = self._ocean.current_ned(self._k * self._dt)
        self._c = c = (float(cv[0]), float(cv[1]), float(cv[2]))
        vg_old = self._vg
        self._vg = vg = _ground_velocity(x, c)
        inv = 1.0 / self._dt
        self._accel = ((vg[0] - vg_old[0]) * inv, (vg[1] - vg_old[1]) * inv,
                       (vg[2] - vg_old[2]) * inv)
        self._state = self._make_state()
        return self._state

    def _make_state(self) -> TruthState:
        x, a = self._x, self._act
        return TruthState(
            time_s=self._k * self._dt,
            position_ned_m=(x[0], x[1], x[2]),
            velocity_ned_mps=self._vg,
            velocity_body_mps=(x[6], x[7], x[8]),
            roll_rad=x[3], pitch_rad=x[4], yaw_rad=x[5],
            rates_body_rad_s=(x[9], x[10], x[11]),
            current_ned_mps=self._c,
            propeller_thrust_n=a.thrust_n, rudder_rad=a.rudder_rad,
            stern_plane_rad=a.stern_plane_rad, lateral_thrust_n=a.lateral_n,
            vertical_thrust_n=a.vertical_n, accel_ned_mps2=self._accel,
        )
