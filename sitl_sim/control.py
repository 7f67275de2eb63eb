"""Inner loops of the emulated autopilot for a torpedo AUV: guided target -> actuator commands.

Like ArduSub's GUIDED cascade, adapted to a vehicle steered by fins:

1. position loop: ``v_cmd = v_ff + sqrt_controller(p_target - p)`` (horizontal, capped) and
   ``kp_z (z_target - z)`` (vertical, capped); a velocity-only target is ``v_cmd = v_ff``;
2. the demanded ground velocity minus the estimated current is the demanded velocity through
   the water ``v_w`` (the current estimate is the low-passed difference of bottom-track and
   water-track velocity, as a DVL gives it);
3. heading: along ``v_w`` when the demanded water speed is above ``course_speed_high`` (a
   torpedo cannot crab at speed: its sway authority is a few cm/s), the target yaw (or the
   heading held) below ``course_speed_low``, blended in between; also along ``v_w`` when its
   component across the target yaw exceeds what the lateral thruster can hold against the
   cross-flow drag (``sqrt(F_max / -Y_vv)``, about 6 cm/s): station keeping in a current
   points the nose into it; a slow demand behind the nose backs up instead of turning;
   yaw rate from the heading error plus a course-rate feed-forward (from the acceleration
   feed-forward, the target yaw rate, or the filtered rate of the feed-forward course);
   rudder from the yaw-rate error,
   scheduled on ``u^2`` with the Munk and damping moments compensated;
4. pitch: the flight-path angle of ``v_w`` at speed (0 at rest), rate loop on the stern planes,
   scheduled the same way, the Munk moment and hydrostatic restoring moment compensated;
5. surge: propeller thrust from the body-x component of ``v_w`` (axial drag compensated);
   sway and heave: the tunnel thrusters from the body-y/z components (buoyancy compensated).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from sitl_sim.actuators import ActuatorCommand
from sitl_sim.vehicle_params import VehicleParams

Vec3 = tuple[float, float, float]


class Hold(Enum):
    """What an armed vehicle with no target does: keep its position, depth and heading
    (POSHOLD; GUIDED before a setpoint), keep its depth and heading drifting with the
    current (ALT_HOLD), or nothing (MANUAL, STABILIZE: no pilot, so no thrust)."""

    POSITION = "position"
    DEPTH = "depth"
    NONE = "none"


@dataclass(frozen=True, slots=True)
class GuidedTarget:
    """A GUIDED setpoint in local NED (m, m/s, m/s^2, rad, rad/s); ``None`` = not given."""

    position_ned_m: Vec3 | None = None
    velocity_ned_mps: Vec3 | None = None
    accel_ned_mps2: Vec3 | None = None
    yaw_rad: float | None = None
    yaw_rate_rad_s: float | None = None


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def sqrt_controller(error: float, kp: float, accel_max: float) -> float:
    """ArduPilot-style shaping: ``kp e`` near zero, ``sqrt(2 a (|e| - a / 2kp^2))`` beyond."""
    linear = accel_max / (kp * kp)
    mag = abs(error)
    if mag <= linear:
        return kp * error
    return math.copysign(math.sqrt(2.0 * accel_max * (mag - 0.5 * linear)), error)


class InnerLoops:
    """Position, velocity and attitude loops; keeps only filter states between steps."""

    __slots__ = ("_c_e", "_c_n", "_course_prev", "_course_rate", "_dt", "_g", "_k", "_p",
                 "_sway_ok", "_yaw_hold")

    def __init__(self, params: VehicleParams, dt_s: float) -> None:
        self._p = params
        self._g = params.control
        self._dt = dt_s
        h, c = params.hull, params.coefficients
        self._k = (
            h.mass_kg - c.X_udot,             # 0 surge inertia
            h.mass_kg - c.Y_vdot,             # 1 sway inertia
            h.mass_kg - c.Z_wdot,             # 2 heave inertia
            h.I_yy - c.M_qdot,                # 3 pitch inertia
            h.I_zz - c.N_rdot,                # 4 yaw inertia
            h.weight_n - h.buoyancy_n,        # 5 W - B
            h.z_g_m * h.weight_n,             # 6 z_g W
        )
        # sway speed through the water the lateral thruster can hold against cross-flow drag
        self._sway_ok = max(math.sqrt(params.lateral_thruster.force_max_n / max(-c.Y_vv, 1e-9)),
                            1e-3)
        self._c_n = self._c_e = 0.0
        self._course_prev: float | None = None
        self._course_rate = 0.0
        self._yaw_hold: float | None = None

    def reset(self, current_n: float = 0.0, current_e: float = 0.0) -> None:
        """Forget the filters (on arming, or when a new kind of target starts)."""
        self._c_n, self._c_e = current_n, current_e
        self._course_prev = None
        self._course_rate = 0.0
        self._yaw_hold = None

    def update(self, target: GuidedTarget, x: list[float], current_n: float,
               current_e: float) -> ActuatorCommand:
        """One control step. ``x``: the 12-float state of :mod:`sitl_sim.dynamics`."""
        g, co, k, dt = self._g, self._p.coefficients, self._k, self._dt
        pn, pe, pd, phi, th, psi, u, v, w, _p, q, r = x
        # current estimate (DVL bottom-track minus water-track, low-passed)
        a_c = dt / (g.current_tau_s + dt)
        self._c_n += (current_n - self._c_n) * a_c
        self._c_e += (current_e - self._c_e) * a_c
        cn, ce = self._c_n, self._c_e

        # ---- 1. demanded ground velocity
        ff = target.velocity_ned_mps
        vn, ve, vd = ff if ff is not None else (0.0, 0.0, 0.0)
        pos = target.position_ned_m
        if pos is not None:
            en, ee, ed = pos[0] - pn, pos[1] - pe, pos[2] - pd
            dist = math.hypot(en, ee)
            if dist > 1e-9:
                if ff is not None:
                    cap = g.correction_speed_max_mps
                else:  # slow near a position-only target: the turning circle is metres wide
                    f = min(max(dist / g.hold_radius_m - 1.0, 0.0), 1.0)
                    cap = g.hold_speed_max_mps + f * (g.cruise_speed_mps - g.hold_speed_max_mps)
                s = min(sqrt_controller(dist, g.pos_kp, g.pos_accel_max_mps2), cap) / dist
                vn += s * en
                ve += s * ee
            vz_max = g.heave_speed_max_mps
            vd += min(max(g.pos_kp_z * ed, -vz_max), vz_max)
        # ---- 2. through the water
        wn, we = vn - cn, ve - ce
        speed_w = math.hypot(wn, we)
        if speed_w > g.surge_max_mps:
            f = g.surge_max_mps / speed_w
            wn, we, speed_w = wn * f, we * f, g.surge_max_mps
        # ---- 3. heading
        low, high = g.course_speed_low_mps, g.course_speed_high_mps
        blend = min(max((speed_w - low) / (high - low), 0.0), 1.0)
        blend = blend * blend * (3.0 - 2.0 * blend)
        if target.yaw_rad is not None:
            yaw_ref = target.yaw_rad
            self._yaw_hold = None
        else:
            if self._yaw_hold is None or blend >= 1.0:
                self._yaw_hold = psi
            yaw_ref = self._yaw_hold
        course_w = math.atan2(we, wn) if speed_w > 1e-6 else yaw_ref
        turn = _wrap(course_w - yaw_ref)
        # the lateral thruster sustains only a few cm/s of sway through the water
        cross = abs(speed_w * math.sin(turn)) / self._sway_ok - 1.0
        if cross > 0.0:
            cross = min(cross, 1.0)
            blend = max(blend, cross * cross * (3.0 - 2.0 * cross))
        if abs(turn) > 0.5 * math.pi:
            # a demand behind the nose: back up when slow, turn round only when fast
            back = min(max((speed_w - high) / (high - low), 0.0), 1.0)
            blend = min(blend, back * back * (3.0 - 2.0 * back))
        yaw_d = yaw_ref + blend * turn
        r_ff = self._course_rate_ff(target, cn, ce) * blend
        if target.yaw_rate_rad_s is not None:
            r_ff += (1.0 - blend) * target.yaw_rate_rad_s
        r_max = g.yaw_rate_max_rad_s
        r_cmd = min(max(r_ff + g.yaw_kp * _wrap(yaw_d - psi), -r_max), r_max)
        uf = max(abs(u), g.fin_speed_min_mps)
        fin_gain = (1.0 if u >= 0.0 else -1.0) / (uf * uf)  # the fins' lift goes as u |u|
        n_cmd = (k[4] * g.yaw_rate_kp * (r_cmd - r) - co.N_uv * u * v - co.N_ur * u * r_cmd
                 - co.N_vv * v * abs(v) - co.N_rr * r * abs(r))
        rudder = n_cmd * fin_gain / co.N_uudr
        # ---- 4. pitch
        theta_d = blend * math.atan2(-vd, max(speed_w, 1e-6))
        theta_d = min(max(theta_d, -g.pitch_max_rad), g.pitch_max_rad)
        q_cmd = min(max(g.pitch_kp * (theta_d - th), -r_max), r_max)
        m_cmd = (k[3] * g.pitch_rate_kp * (q_cmd - q) - co.M_uw * u * w - co.M_uq * u * q
                 + k[6] * math.sin(th) - co.M_ww * w * abs(w) - co.M_qq * q * abs(q))
        stern = m_cmd * fin_gain / co.M_uuds
        # ---- 5. surge, sway, heave in body axes
        sph, cph, sth, cth = math.sin(phi), math.cos(phi), math.sin(th), math.cos(th)
        sps, cps = math.sin(psi), math.cos(psi)
        # columns of R (body axes in NED)
        bx = (cps * cth, sps * cth, -sth)
        by = (cps * sth * sph - sps * cph, sps * sth * sph + cps * cph, cth * sph)
        bz = (cps * sth * cph + sps * sph, sps * sth * cph - cps * sph, cth * cph)
        u_d = bx[0] * wn + bx[1] * we + bx[2] * vd
        # steering by the fins needs flow: at speed, keep the demanded water speed even while
        # the nose is still turning towards it
        u_d += blend * (max(math.hypot(speed_w, vd), u_d) - u_d)
        v_d = by[0] * wn + by[1] * we + by[2] * vd
        w_d = bz[0] * wn + bz[1] * we + bz[2] * vd
        acc = target.accel_ned_mps2
        a_x = 0.0 if acc is None else bx[0] * acc[0] + bx[1] * acc[1] + bx[2] * acc[2]
        thrust = (k[0] * (a_x + g.surge_kv * (u_d - u)) - co.X_uu * u * abs(u)
                  + k[5] * sth)
        # the lateral thruster works at low speed only: in a turn at speed it would fight
        # the sideslip whose Munk moment and body lift the turn needs
        lateral = (1.0 - blend) * (k[1] * g.sway_kv * (v_d - v) - co.Y_vv * v * abs(v)
                                   - k[5] * cth * sph)
        vertical = (k[2] * g.heave_kv * (w_d - w) - co.Z_ww * w * abs(w)
                    - k[5] * cth * cph)
        return ActuatorCommand(thrust_n=thrust, rudder_rad=rudder, stern_plane_rad=stern,
                               lateral_n=lateral, vertical_n=vertical)

    def _course_rate_ff(self, target: GuidedTarget, cn: float, ce: float) -> float:
        """Turn rate of the feed-forward velocity through the water (rad/s), 0 without one."""
        ff = target.velocity_ned_mps
        if ff is None:
            self._course_prev = None
            self._course_rate = 0.0
            return 0.0
        fn, fe = ff[0] - cn, ff[1] - ce
        s2 = fn * fn + fe * fe
        if s2 < self._g.course_speed_low_mps ** 2:
            self._course_prev = None
            self._course_rate = 0.0
            return 0.0
        acc = target.accel_ned_mps2
        if acc is not None:
            self._course_prev = None
            return (fn * acc[1] - fe * acc[0]) / s2
        course = math.atan2(fe, fn)
        if self._course_prev is not None:
            raw = _wrap(course - self._course_prev) / self._dt
            a = self._dt / (self._g.course_rate_tau_s + self._dt)
            self._course_rate += (raw - self._course_rate) * a
        self._course_prev = course
        return self._course_rate
