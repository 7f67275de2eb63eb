"""Docks seen late: closed-loop flights to a dock that is not where the config says and
whose beacon is seen only on the terminal run.

    python -m benchmarks.late_dock [--offsets 0.5 0.8 ...] [--currents 0 0.2 0.4]
    python -m benchmarks.late_dock --beacon-noise 0.1 0.2 0.3 [--seeds 5]

The scenario is the loop tests' 75 m run with the paper's vehicle and funnel (start at
the origin heading 10 deg, 8 m deep; the configured dock 75 m north, 8 m east, 10 m deep,
axis north; one zone off to the side), with the dock really ``offset`` m further east
and a beacon of 7.5 m range: the companion learns where the dock is a few metres before
the mouth. The current runs east, across the dock axis, at each of ``currents``. Each
flight is the Monte Carlo's in-process lockstep loop
(:class:`companion.montecarlo.closed_loop.LockstepRun`), judged at the first crossing of
the mouth plane within the judge's radius, as the campaigns are.

With ``--beacon-noise`` it flies the dock where the config says instead, its beacon seen
all the way at 2 Hz with that noise per axis, ``--seeds`` seeds each, in a 0.2 m/s
current, and prints how many docked.

Printed per flight: the outcome, where the first abort came (metres before the mouth
plane) and the nearest the vehicle came to the true dock axis near the dock (from half a
metre before the mouth plane to half a metre past the funnel) while backing off: a
back-off that swept across the mouth shows here. Then the outcomes counted.
"""

from __future__ import annotations

import argparse
import math
import sys
import tomllib
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from companion.config import parse_scenario
from companion.guidance_types import GuidanceState
from companion.montecarlo.closed_loop import LockstepRun
from sitl_sim.physics import TruthState

PAPER = Path(__file__).resolve().parents[1] / "configs" / "paper.toml"
OFFSETS_M = (0.5, 0.8, 1.0, 1.5, 2.0, 2.5, 3.0, 4.5, 6.0)
CURRENTS_MPS = (0.0, 0.2, 0.4)
BEACON_RANGE_M = 7.5
MAX_TIME_S = 400.0


def scenario_data(offset_m: float, current_mps: float) -> dict[str, Any]:
    """The scenario as TOML data: the paper's vehicle and funnel, the loop tests' run."""
    data = tomllib.loads(PAPER.read_text())
    data.pop("planner", None)  # the planner's defaults, as the loop tests have them
    data.update(
        name="late-dock",
        start={"position": [0.0, 0.0, 8.0], "yaw_deg": 10.0, "speed": 1.0},
        dock={**data["dock"], "position": [75.0, 8.0, 10.0], "yaw_deg": 0.0},
        current={"speed": current_mps, "direction_deg": 90.0},
        no_fly=[{"center": [20.0, 12.0, 8.0], "radius": 3.0}],
        sim={"dock_truth": {"offset_m": [0.0, offset_m, 0.0]},
             "beacon": {"max_range_m": BEACON_RANGE_M}})
    return data


def noisy_data(noise_m: float, seed: int, current_mps: float = 0.2) -> dict[str, Any]:
    """The dock where the config says, seen all the way (unlimited range, 2 Hz) through
    beacon noise of ``noise_m`` per axis, drawn with ``seed``."""
    data = scenario_data(0.0, current_mps)
    data["sim"] = {"seed": seed, "beacon": {"noise_m": noise_m, "rate_hz": 2.0}}
    return data


def fly(offset_m: float, current_mps: float, data: dict[str, Any] | None = None
        ) -> dict[str, Any]:
    sc = parse_scenario(data if data is not None else scenario_data(offset_m, current_mps))
    track: list[tuple[tuple[float, float, float], bool]] = []

    def observe(truth: TruthState, state: GuidanceState) -> None:
        track.append((truth.position_ned_m, state == GuidanceState.ABORT))

    run = LockstepRun(sc, max_time_s=MAX_TIME_S, observe=observe)
    out = run.run()
    pose = run.judge.pose(0.0)
    p = np.array([x for x, _ in track])
    backing = np.array([b for _, b in track])
    rel = p - pose.mouth_ned_m
    along = rel @ pose.axis_ned
    radial = np.linalg.norm(rel - along[:, None] * pose.axis_ned, axis=1)
    row: dict[str, Any] = {"offset_m": offset_m, "current_mps": current_mps,
                           "outcome": out["outcome"], "reason": out["flight_reason"],
                           "abort_before_mouth_m": math.nan, "backoff_nearest_axis_m": math.nan}
    if backing.any():
        row["abort_before_mouth_m"] = float(-along[np.argmax(backing)])
        near = backing & (along > -0.5) & (along < sc.dock.length_m + 0.5)
        if near.any():
            row["backoff_nearest_axis_m"] = float(radial[near].min())
    return row


def run(offsets_m: tuple[float, ...] = OFFSETS_M,
        currents_mps: tuple[float, ...] = CURRENTS_MPS) -> dict[str, Any]:
    rows = [fly(o, c) for c in currents_mps for o in offsets_m]
    return {"rows": rows, "outcomes": dict(Counter(r["outcome"] for r in rows))}


def run_noise(noises_m: tuple[float, ...], seeds: int) -> dict[str, Any]:
    """Docked flights of :func:`noisy_data` per noise level, over ``seeds`` seeds."""
    docked = {n: sum(fly(0.0, 0.2, noisy_data(n, k))["outcome"] == "docked"
                     for k in range(seeds)) for n in noises_m}
    return {"seeds": seeds, "docked": docked}


def _fmt(x: float) -> str:
    return "-" if math.isnan(x) else f"{x:.2f}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--offsets", type=float, nargs="+", default=list(OFFSETS_M), metavar="M")
    ap.add_argument("--currents", type=float, nargs="+", default=list(CURRENTS_MPS),
                    metavar="MPS")
    ap.add_argument("--beacon-noise", type=float, nargs="+", metavar="M",
                    help="instead: the dock where the config says, a beacon seen all the "
                         "way with this noise per axis (2 Hz, 0.2 m/s current)")
    ap.add_argument("--seeds", type=int, default=5, help="with --beacon-noise (default 5)")
    ns = ap.parse_args(argv)
    if ns.beacon_noise:
        noisy = run_noise(tuple(ns.beacon_noise), ns.seeds)
        for n, k in noisy["docked"].items():
            print(f"beacon noise {n:g} m: docked {k} of {noisy['seeds']}")
        return 0
    out = run(tuple(ns.offsets), tuple(ns.currents))
    print("| dock offset m | current m/s | outcome | first abort, m before the mouth "
          "| back-off's nearest to the axis near the dock, m | why |")
    print("|---|---|---|---|---|---|")
    for r in out["rows"]:
        print(f"| {r['offset_m']:g} | {r['current_mps']:g} | {r['outcome']} | "
              f"{_fmt(r['abort_before_mouth_m'])} | {_fmt(r['backoff_nearest_axis_m'])} | "
              f"{r['reason']} |")
    print()
    print("outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(out["outcomes"].items())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
