"""6-DOF rigid-body dynamics of a REMUS 100-class AUV (Prestero 2001), fixed-step RK4.

State (12 floats, a list updated in place; indices in :data:`N`, :data:`E`, ... below):
NED position of the centre of buoyancy (m), Euler angles roll, pitch, yaw (rad, ZYX), and the
body velocities u, v, w (m/s) **through the water** and rates p, q, r (rad/s).

Why water-relative: the hydrodynamic forces see the velocity relative to the water (the
current enters there), and the kinematics add the current back:
``p_ned_dot = R(phi, theta, psi) [u v w] + current_ned`` (eq. 1 of the paper). For a body of
nearly the water's density in a uniform current that changes in time, the pressure gradient
that accelerates the water accelerates the displaced volume and the added mass alike, so the
velocity relative to the water is what persists; the weight/buoyancy difference (7 N of
30 kg) is the only inertia mismatch and is neglected. Ground velocity is derived.

Forces (Prestero's model, CB origin, x_g = y_g = 0, z_b = 0):
rigid body with the CG offset z_g; added mass (mass matrix) and its cross terms; axial and
cross-flow drag; body lift and Munk moment; fin lift ``u^2 delta``; hydrostatics from W, B
and z_g; propeller thrust and its roll torque; lateral and vertical tunnel thrusters.
The mass matrix is constant and splits into two 3x3 blocks (u, w, q) and (v, p, r), inverted
once. Actuator values are held over a step (zero-order hold); their lags are in
:mod:`sitl_sim.actuators`.

Plain float arithmetic on purpose: a single vehicle's step costs a few microseconds, far
less than numpy's per-call overhead on 6-vectors would.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from sitl_sim.vehicle_params import VehicleParams

N, E, D, ROLL, PITCH, YAW, U, V, W, P, Q, R = range(12)
STATE_SIZE = 12

# step(x, thrust_n, rudder_rad, stern_rad, lateral_n, vertical_n, c_n, c_e, c_d, dt_s)
Stepper = Callable[[list[float], float, float, float, float, float, float, float, float, float],
                   None]


def _block_inverse(a: list[list[float]]) -> tuple[float, ...]:
    inv = np.linalg.inv(np.asarray(a, dtype=float))
    return tuple(float(v) for v in inv.ravel())


def make_stepper(params: VehicleParams) -> Stepper:
    """Build the RK4 step function for one vehicle; it updates the 12-float state in place.

    Coefficients are bound as closure constants, so one step allocates only a few tuples.
    """
    h, c = params.hull, params.coefficients
    m, zg = h.mass_kg, h.z_g_m
    Ixx, Iyy, Izz = h.I_xx, h.I_yy, h.I_zz
    WB = h.weight_n - h.buoyancy_n
    zgW = zg * h.weight_n
    kprop = params.propeller.torque_per_thrust_m
    x_lat = params.lateral_thruster.x_m
    x_ver = params.vertical_thruster.x_m
    # mass matrix blocks, (u, w, q) and (v, p, r)
    a11, a12, a13, a21, a22, a23, a31, a32, a33 = _block_inverse([
        [m - c.X_udot, 0.0, m * zg],
        [0.0, m - c.Z_wdot, -c.Z_qdot],
        [m * zg, -c.M_wdot, Iyy - c.M_qdot]])
    b11, b12, b13, b21, b22, b23, b31, b32, b33 = _block_inverse([
        [m - c.Y_vdot, -m * zg, -c.Y_rdot],
        [-m * zg, Ixx - c.K_pdot, 0.0],
        [-c.N_vdot, 0.0, Izz - c.N_rdot]])
    X_uu, X_wq, X_qq, X_vr, X_rr = c.X_uu, c.X_wq, c.X_qq, c.X_vr, c.X_rr
    Y_vv, Y_rr, Y_ur, Y_wp, Y_pq, Y_uv, Y_d = c.Y_vv, c.Y_rr, c.Y_ur, c.Y_wp, c.Y_pq, c.Y_uv, \
        c.Y_uudr
    Z_ww, Z_qq, Z_uq, Z_vp, Z_rp, Z_uw, Z_d = c.Z_ww, c.Z_qq, c.Z_uq, c.Z_vp, c.Z_rp, c.Z_uw, \
        c.Z_uuds
    K_pp = c.K_pp
    M_ww, M_qq, M_uq, M_vp, M_rp, M_uw, M_d = c.M_ww, c.M_qq, c.M_uq, c.M_vp, c.M_rp, c.M_uw, \
        c.M_uuds
    N_vv, N_rr, N_ur, N_wp, N_pq, N_uv, N_d = c.N_vv, c.N_rr, c.N_ur, c.N_wp, c.N_pq, c.N_uv, \
        c.N_uudr
    dIzy, dIxz, dIyx = Izz - Iyy, Ixx - Izz, Iyy - Ixx
    sin, cos = math.sin, math.cos

    def deriv(phi: float, th: float, psi: float, u: float, v: float, w: float, p: float,  # noqa: PLR0917 (hot path)
              q: float, r: float, T: float, dr: float, ds: float, Fy: float, Fz: float,
              cn: float, ce: float, cd: float) -> tuple[float, ...]:
        sph, cph, sth, cth, sps, cps = sin(phi), cos(phi), sin(th), cos(th), sin(psi), cos(psi)
        uu = u * abs(u)  # fin lift: with the flow, so reversed when the vehicle backs
        # forces and moments without the acceleration terms, rigid-body terms moved right
        X = (-WB * sth + X_uu * u * abs(u) + X_wq * w * q + X_qq * q * q + X_vr * v * r
             + X_rr * r * r + T + m * (v * r - w * q - zg * p * r))
        Y = (WB * cth * sph + Y_vv * v * abs(v) + Y_rr * r * abs(r) + Y_ur * u * r
             + Y_wp * w * p + Y_pq * p * q + Y_uv * u * v + Y_d * uu * dr + Fy
             + m * (w * p - u * r - zg * q * r))
        Z = (WB * cth * cph + Z_ww * w * abs(w) + Z_qq * q * abs(q) + Z_uq * u * q
             + Z_vp * v * p + Z_rp * r * p + Z_uw * u * w + Z_d * uu * ds + Fz
             + m * (u * q - v * p + zg * (p * p + q * q)))
        K = (-zgW * cth * sph + K_pp * p * abs(p) + kprop * T - dIzy * q * r
             + m * zg * (u * r - w * p))
        M = (-zgW * sth + M_ww * w * abs(w) + M_qq * q * abs(q) + M_uq * u * q + M_vp * v * p
             + M_rp * r * p + M_uw * u * w + M_d * uu * ds - x_ver * Fz - dIxz * r * p
             - m * zg * (w * q - v * r))
        Nm = (N_vv * v * abs(v) + N_rr * r * abs(r) + N_ur * u * r + N_wp * w * p
              + N_pq * p * q + N_uv * u * v + N_d * uu * dr + x_lat * Fy - dIyx * p * q)
        # kinematics (ZYX Euler), current added back
        sthcph, sthsph = sth * cph, sth * sph
        dn = cps * cth * u + (cps * sthsph - sps * cph) * v + (cps * sthcph + sps * sph) * w + cn
        de = sps * cth * u + (sps * sthsph + cps * cph) * v + (sps * sthcph - cps * sph) * w + ce
        dd = -sth * u + cth * sph * v + cth * cph * w + cd
        qs_rc = q * sph + r * cph
        return (dn, de, dd,
                p + qs_rc * sth / cth, q * cph - r * sph, qs_rc / cth,
                a11 * X + a12 * Z + a13 * M,
                b11 * Y + b12 * K + b13 * Nm,
                a21 * X + a22 * Z + a23 * M,
                b21 * Y + b22 * K + b23 * Nm,
                a31 * X + a32 * Z + a33 * M,
                b31 * Y + b32 * K + b33 * Nm)

    def step(x: list[float], T: float, dr: float, ds: float, Fy: float, Fz: float,  # noqa: PLR0917
             cn: float, ce: float, cd: float, dt: float) -> None:
        _, _, _, phi, th, psi, u, v, w, p, q, r = x
        h2 = 0.5 * dt
        k1 = deriv(phi, th, psi, u, v, w, p, q, r, T, dr, ds, Fy, Fz, cn, ce, cd)
        k2 = deriv(phi + h2 * k1[3], th + h2 * k1[4], psi + h2 * k1[5], u + h2 * k1[6],
                   v + h2 * k1[7], w + h2 * k1[8], p + h2 * k1[9], q + h2 * k1[10],
                   r + h2 * k1[11], T, dr, ds, Fy, Fz, cn, ce, cd)
        k3 = deriv(phi + h2 * k2[3], th + h2 * k2[4], psi + h2 * k2[5], u + h2 * k2[6],
                   v + h2 * k2[7], w + h2 * k2[8], p + h2 * k2[9], q + h2 * k2[10],
                   r + h2 * k2[11], T, dr, ds, Fy, Fz, cn, ce, cd)
        k4 = deriv(phi + dt * k3[3], th + dt * k3[4], psi + dt * k3[5], u + dt * k3[6],
                   v + dt * k3[7], w + dt * k3[8], p + dt * k3[9], q + dt * k3[10],
                   r + dt * k3[11], T, dr, ds, Fy, Fz, cn, ce, cd)
        s = dt / 6.0
        for i in range(12):
            x[i] += s * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        yaw = x[5]
        if yaw > math.pi or yaw < -math.pi:
            x[5] = (yaw + math.pi) % (2.0 * math.pi) - math.pi

    return step


def steady_speed_mps(params: VehicleParams, thrust_n: float) -> float:
    """Surge speed where thrust balances axial drag (straight and level): ``T = -X_uu u^2``."""
    return math.copysign(math.sqrt(abs(thrust_n) / -params.coefficients.X_uu), thrust_n)
