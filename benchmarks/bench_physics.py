"""Real-time factor of the emulator's physics: VehicleSim.step with the inner loops.

Ten minutes of simulated time at the configured step (100 Hz), the vehicle tracking a
position + velocity + yaw stream updated at 10 Hz around a circle in a Gauss-Markov current;
median of three repetitions. Run: ``python benchmarks/bench_physics.py``.
"""

from __future__ import annotations

import math
import statistics
import time

from sitl_sim.control import GuidedTarget
from sitl_sim.ocean import Ocean, OceanParams
from sitl_sim.physics import VehicleSim
from sitl_sim.vehicle_params import load_vehicle_params

SIM_SECONDS = 600.0
REPS = 3


def run_once(sim_seconds: float = SIM_SECONDS) -> tuple[float, int]:
    params = load_vehicle_params()
    ocean = Ocean(OceanParams(speed_mps=0.3, direction_rad=1.0, mu_speed=0.01,
                              noise_speed=0.02, speed_max_mps=0.5, noise_direction=0.02,
                              direction_dev_max_rad=0.5), seed=1)
    radius, speed = 40.0, 1.5
    sim = VehicleSim(params, ocean, (0.0, 0.0, 10.0), 0.0, speed_mps=speed)
    steps = round(sim_seconds / sim.dt_s)
    targets = []
    for k in range(0, steps, 10):
        a = speed * k * sim.dt_s / radius
        targets.append(GuidedTarget(
            position_ned_m=(radius * math.sin(a), radius * (1 - math.cos(a)), 10.0),
            velocity_ned_mps=(speed * math.cos(a), speed * math.sin(a), 0.0), yaw_rad=a))
    t0 = time.perf_counter()
    for k in range(steps):
        sim.step(targets[k // 10], True)
    return time.perf_counter() - t0, steps


def run(quick: bool = False) -> dict[str, float]:
    """Median of ``REPS`` runs (60 simulated s each when ``quick``) as a dict."""
    sim_s = 60.0 if quick else SIM_SECONDS
    runs = [run_once(sim_s) for _ in range(REPS)]
    walls = [r[0] for r in runs]
    wall = statistics.median(walls)
    return {"sim_s": sim_s, "reps": REPS, "steps": runs[0][1], "wall_s": wall,
            "us_per_step": wall / runs[0][1] * 1e6, "real_time_factor": sim_s / wall,
            "spread": (max(walls) - min(walls)) / wall}


def main() -> None:
    runs = [run_once() for _ in range(REPS)]
    wall = statistics.median(r[0] for r in runs)
    steps = runs[0][1]
    print(f"sim time {SIM_SECONDS:.0f} s in {steps} steps; median wall {wall:.2f} s "
          f"of {REPS}; {wall / steps * 1e6:.1f} us/step; real-time factor "
          f"{SIM_SECONDS / wall:.0f}x")


if __name__ == "__main__":
    main()
