"""Seeded, reproducible perturbations of a scenario per Monte Carlo experiment.

The reading of the paper's experiments is the one ``planner.md`` decides: the paper's
``N(0, sigma)`` are perturbations added to the scenario's nominal values.

- ``standard``: the nominal scenario, unperturbed;
- ``1``: start x, y and dock x, y + N(0, 10 m); start z and dock z + N(0, 2 m); start and
  dock heading + N(0, 45 deg);
- ``2``: experiment 1 plus current speed + N(0, 0.3 m/s) (a negative speed flips the
  direction) and current direction + N(0, 90 deg);
- ``3``: experiment 2 with start heading, current direction and dock heading drawn from
  U(0, 360 deg) instead.

A draw whose geometry the scenario loader would reject
(:func:`companion.scenario_geometry.check_geometry`:
start or dock inside a grown no-fly zone, out of the depth band, which includes a dock above
the surface, or a no-fly zone across the dock's approach corridor) is drawn again; the
redraws are counted and their causes kept.

Every run's random stream depends only on ``(seed, experiment, run index)``: a
:class:`numpy.random.SeedSequence` with the spawn key ``(experiment number, run index)``.
Hence one worker or many, locally or on a cluster, give the same draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from companion.config import Scenario
from companion.errors import CompanionError, ConfigError
from companion.scenario_geometry import check_geometry

EXPERIMENTS = ("standard", "1", "2", "3")
MAX_REDRAWS = 1000

POSITION_SIGMA_M = 10.0
DEPTH_SIGMA_M = 2.0
HEADING_SIGMA_RAD = math.radians(45.0)
CURRENT_SPEED_SIGMA_MPS = 0.3
CURRENT_DIRECTION_SIGMA_RAD = math.radians(90.0)


class DrawError(CompanionError, RuntimeError):
    """No acceptable draw within ``MAX_REDRAWS`` attempts."""


@dataclass(frozen=True, slots=True)
class Draw:
    """One run's scenario and the values that were drawn (NED metres, radians, m/s)."""

    experiment: str
    run_index: int
    seed: int
    redraws: int
    redraw_causes: tuple[str, ...]
    scenario: Scenario

    def inputs(self) -> dict[str, float]:
        """The perturbed inputs, flat, in the row's units (metres, degrees, m/s)."""
        sc = self.scenario
        s, d, c = sc.start, sc.dock, sc.current
        return {
            "start_x_m": s.position_ned_m[0], "start_y_m": s.position_ned_m[1],
            "start_z_m": s.position_ned_m[2], "start_yaw_deg": math.degrees(s.yaw_rad),
            "dock_x_m": d.position_ned_m[0], "dock_y_m": d.position_ned_m[1],
            "dock_z_m": d.position_ned_m[2], "dock_yaw_deg": math.degrees(d.yaw_rad),
            "current_speed_mps": c.speed_mps,
            "current_direction_deg": math.degrees(c.direction_rad),
        }


def check_experiment(experiment: str) -> int:
    """The experiment's number in the spawn key; raises ValueError for an unknown name."""
    if experiment not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {experiment!r} (one of {', '.join(EXPERIMENTS)})")
    return EXPERIMENTS.index(experiment)


def run_rng(seed: int, experiment: str, run_index: int) -> np.random.Generator:
    """The random stream of one run: depends only on (seed, experiment, run index)."""
    if seed < 0 or run_index < 0:
        raise ValueError(f"seed and run index must be >= 0, got {seed}, {run_index}")
    key = (check_experiment(experiment), run_index)
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def emulator_seed(sim_seed: int, seed: int, experiment: str, run_index: int) -> int:
    """The emulator's seed (beacon noise, a noisy current) for one closed-loop run: from the
    campaign's seed, the run and the scenario's own ``[sim].seed``, in [0, 2**31). Every
    run took ``[sim].seed`` itself, so a noisy campaign flew one noise sequence N times,
    whatever ``--seed`` was."""
    ss = np.random.SeedSequence([seed, sim_seed],
                                spawn_key=(check_experiment(experiment), run_index))
    return int(ss.generate_state(1)[0] >> 1)


def _wrap(angle_rad: float) -> float:
    return math.remainder(angle_rad, 2.0 * math.pi)


def perturb(base: Scenario, experiment: str, rng: np.random.Generator) -> Scenario:
    """One candidate scenario of ``experiment`` (not yet checked); draws in a fixed order."""
    if experiment == "standard":
        return base
    s, d, c = base.start, base.dock, base.current
    dxy = rng.normal(0.0, POSITION_SIGMA_M, 4)
    dz = rng.normal(0.0, DEPTH_SIGMA_M, 2)
    dyaw = rng.normal(0.0, HEADING_SIGMA_RAD, 2)
    start_pos = (float(s.position_ned_m[0] + dxy[0]), float(s.position_ned_m[1] + dxy[1]),
                 float(s.position_ned_m[2] + dz[0]))
    dock_pos = (float(d.position_ned_m[0] + dxy[2]), float(d.position_ned_m[1] + dxy[3]),
                float(d.position_ned_m[2] + dz[1]))
    start_yaw, dock_yaw = s.yaw_rad + dyaw[0], d.yaw_rad + dyaw[1]
    speed, direction = c.speed_mps, c.direction_rad
    if experiment in ("2", "3"):
        speed += rng.normal(0.0, CURRENT_SPEED_SIGMA_MPS)
        direction += rng.normal(0.0, CURRENT_DIRECTION_SIGMA_RAD)
        if speed < 0.0:
            speed, direction = -speed, direction + math.pi
    if experiment == "3":
        start_yaw, direction, dock_yaw = rng.uniform(0.0, 2.0 * math.pi, 3)
    return replace(
        base,
        start=replace(s, position_ned_m=start_pos,
                      yaw_rad=_wrap(float(start_yaw))),
        dock=replace(d, position_ned_m=dock_pos,
                     yaw_rad=_wrap(float(dock_yaw))),
        current=replace(c, speed_mps=float(speed), direction_rad=_wrap(float(direction))),
    )


def _cause(exc: ConfigError) -> str:
    text = str(exc)
    if "inside no_fly" in text:
        return "start_in_no_fly" if "[start]" in text else "dock_in_no_fly"
    if "depth" in text and "[start]" in text:
        return "start_depth"
    if "depth" in text:
        return "dock_depth"
    if "corridor" in text:
        return "corridor_blocked"
    return "geometry"


def draw(base: Scenario, experiment: str, run_index: int, seed: int) -> Draw:
    """The scenario of run ``run_index`` of ``experiment``, redrawn until its geometry is
    acceptable; raises :class:`DrawError` after ``MAX_REDRAWS`` rejections."""
    rng = run_rng(seed, experiment, run_index)
    causes: list[str] = []
    for _ in range(MAX_REDRAWS + 1):
        sc = perturb(base, experiment, rng)
        try:
            check_geometry(base.source_path, sc)
        except ConfigError as exc:
            if experiment == "standard":
                raise
            causes.append(_cause(exc))
            continue
        sim = {**sc.sim, "seed": emulator_seed(int(sc.sim.get("seed", 0)), seed, experiment,
                                                run_index)}
        return Draw(experiment, run_index, seed, len(causes), tuple(causes),
                    replace(sc, sim=sim))
    raise DrawError(f"experiment {experiment} run {run_index}: no acceptable draw in "
                    f"{MAX_REDRAWS} attempts (last: {causes[-1]})")
