"""Vehicle time between telemetry samples: extrapolated on the wall clock at the rate the
vehicle's clock is seen to run (1 in real time, K under an emulator's speed-up K).

Pure functions over :class:`companion.guidance_types.VehicleClock`. The clock also keeps
the run's own time (:func:`run_time_s`, what ``--max-time`` counts): from the first step on
the wall clock, from the first telemetry sample on the vehicle's clock (an autopilot may
have been up for hours when the companion starts), across a reboot without a jump, and
through a silence extrapolated without the bound the timers keep to (a link lost for good
must not stop the run's time). The estimate never runs
backwards but in two cases: a telemetry sample more than a second older than the newest
seen means the autopilot rebooted, and the clock starts again; and the guidance, when
telemetry comes back after it called the link lost, takes the estimate back to the
returning sample if that is behind it (:func:`clock_resync`): the vehicle's clock stood
still while no sample came (an emulator paused, an autopilot that froze), and the
estimate, which ran on through the silence, would otherwise make every fresh sample look
that old, and the link lost again at each one, until the vehicle's clock caught up.
Through a silence the estimate runs on at most ``ahead_max_s`` past the last sample
(:func:`clock_at`): far enough to call the link lost, not so far that the timers running
on vehicle time (a plan's timeout) fire on time nobody saw pass.

Samples reach us late by a varying delay (the autopilot's loop, the link, our own poll), and
a late sample says the vehicle's clock is behind where it is. So the extrapolation starts
from the least-delayed recent sample: a new sample becomes the base when it is ahead of the
current base's extrapolation at a rate ``BASE_LEAK`` slower than the observed one (the leak
lets a base age out). The delay's spread then leaves the setpoint times alone instead of
shifting each one by the last sample's delay.

The rate is only an estimate: a burst or a stall inside a rate window skews it by several
per cent, more than the leak. Extrapolated at a rate too high, a base is then ahead of every
later sample, never replaced, and its lead grows with the time it is held. So a sample also
moves the base when it is behind the extrapolation by more than ``LEAD_MAX_WALL_S`` of wall
time at the observed rate (``LEAD_MAX_FLOOR_S`` of vehicle time at the least), more than a
delay explains: back to that lead over the sample. At each sample the extrapolation is
then at most that far ahead of the sample, so of the vehicle, whatever the rate's error;
between samples it drifts by the rate's error over the gap (by all of it if the vehicle
stalls, which nothing here can tell). Pulled back only to the bound, the estimate (which
never goes back) stands still for no more than the excess over it, and the next timely
sample, ahead of the new base, takes over as usual.
"""

from __future__ import annotations

import dataclasses
import math

from companion.guidance_types import VehicleClock

RATE_WINDOW_WALL_S = 0.25
RATE_MIN = 0.05
RATE_MAX = 1000.0
RATE_SMOOTHING = 0.3
BASE_LEAK = 0.01  # above the rate's error (< 0.5 %: windows of 0.25 s, smoothed)
# the lead allowed over a sample: at 20x 0.2 s of vehicle time, a tenth of the default link
# timeout (2 s); far above the delay spread of a steady link, so its base stays put
LEAD_MAX_WALL_S = 0.01
# and at least this much vehicle time: in real time a serial link's delay spreads over tens
# of milliseconds, which must not move the base from the least-delayed sample either
LEAD_MAX_FLOOR_S = 0.05


def clock_on_telemetry(c: VehicleClock, t_boot_s: float, wall_s: float) -> VehicleClock:
    """The clock after a telemetry sample of vehicle time ``t_boot_s`` at ``wall_s``."""
    if t_boot_s < c.last_t_boot_s - 1.0:  # a reboot: the run's time goes on from its count
        c = VehicleClock(run_start_wall_s=c.run_start_wall_s,
                         run_origin_t_boot_s=t_boot_s - (c.now_t_boot_s - c.run_origin_t_boot_s))
    # the changes are gathered and made in one replace: this runs for every sample
    ch: dict[str, float | bool] = {"now_t_boot_s": max(c.now_t_boot_s, t_boot_s)}
    if math.isnan(c.run_origin_t_boot_s):  # the first sample: the wall time before it counts
        before_s = wall_s - c.run_start_wall_s if c.run_start_wall_s > -math.inf else 0.0
        ch["run_origin_t_boot_s"] = t_boot_s - max(before_s, 0.0)
    rate = c.rate
    if c.anchor_wall_s == -math.inf:
        ch["anchor_t_boot_s"], ch["anchor_wall_s"] = t_boot_s, wall_s
    elif wall_s - c.anchor_wall_s >= RATE_WINDOW_WALL_S:
        r = (t_boot_s - c.anchor_t_boot_s) / (wall_s - c.anchor_wall_s)
        if r > 0.0:
            r = min(max(r, RATE_MIN), RATE_MAX)
            rate = r if not c.rate_known else (1.0 - RATE_SMOOTHING) * c.rate + RATE_SMOOTHING * r
            ch["rate"], ch["rate_known"] = rate, True
        ch["anchor_t_boot_s"], ch["anchor_wall_s"] = t_boot_s, wall_s
    if t_boot_s >= c.last_t_boot_s:
        ch["last_t_boot_s"], ch["last_wall_s"] = t_boot_s, wall_s
        base_t_boot_s = t_boot_s if c.base_wall_s == -math.inf else new_base_t_boot_s(
            c, t_boot_s, wall_s, rate)
        if base_t_boot_s is not None:
            ch["base_t_boot_s"], ch["base_wall_s"] = base_t_boot_s, wall_s
    return dataclasses.replace(c, **ch)  # type: ignore[arg-type]


def clock_resync(c: VehicleClock, t_boot_s: float, wall_s: float) -> VehicleClock:
    """The clock after the first sample back from a lost link: when the estimate ran ahead
    of it (the vehicle's clock stood still), from that sample, with the rate window
    started afresh (the silence is no slow rate); else as :func:`clock_on_telemetry`."""
    if c.base_wall_s != -math.inf and c.last_t_boot_s - 1.0 <= t_boot_s < c.now_t_boot_s:
        c = dataclasses.replace(c, now_t_boot_s=t_boot_s, base_t_boot_s=t_boot_s,
                                base_wall_s=wall_s, anchor_t_boot_s=t_boot_s,
                                anchor_wall_s=wall_s)
    return clock_on_telemetry(c, t_boot_s, wall_s)


def new_base_t_boot_s(c: VehicleClock, t_boot_s: float, wall_s: float,
                      rate: float | None = None) -> float | None:
    """The vehicle time a sample sets the base to at ``wall_s``, or None to keep the base: a
    sample less delayed than the base (ahead of its extrapolation, less the leak) becomes
    the base; one so far behind the extrapolation that the rate (or the vehicle's clock) is
    off pulls the base back to the most the estimate may lead it by, not to the sample
    itself (the estimate never goes back, and would stand still for the whole lead).
    ``rate``: the clock's rate as this sample leaves it (default ``c.rate``)."""
    rate = c.rate if rate is None else rate
    held_wall_s = wall_s - c.base_wall_s
    extrapolated_t_boot_s = c.base_t_boot_s + held_wall_s * rate
    if t_boot_s >= extrapolated_t_boot_s - held_wall_s * rate * BASE_LEAK:
        return t_boot_s
    lead_max_s = max(LEAD_MAX_WALL_S * rate, LEAD_MAX_FLOOR_S)
    if t_boot_s < extrapolated_t_boot_s - lead_max_s:
        return t_boot_s + lead_max_s
    return None


def clock_at(c: VehicleClock, wall_s: float, ahead_max_s: float = math.inf) -> VehicleClock:
    """The clock extrapolated to ``wall_s`` (unchanged before any telemetry), at most
    ``ahead_max_s`` past the last sample. The first call starts the run's time."""
    if c.run_start_wall_s == -math.inf:
        c = dataclasses.replace(c, run_start_wall_s=wall_s)
    if c.base_wall_s == -math.inf:
        return c
    guess = min(c.base_t_boot_s + max(wall_s - c.base_wall_s, 0.0) * c.rate,
                c.last_t_boot_s + ahead_max_s)
    return dataclasses.replace(c, now_t_boot_s=guess) if guess > c.now_t_boot_s else c


def run_time_s(c: VehicleClock, wall_s: float) -> float:
    """Seconds of the run at ``wall_s``: wall seconds since the first step until a telemetry
    sample came, then vehicle seconds on from there, extrapolated at the observed rate
    through any silence (0 before the first step)."""
    if math.isnan(c.run_origin_t_boot_s):
        return wall_s - c.run_start_wall_s if c.run_start_wall_s > -math.inf else 0.0
    return clock_at(c, wall_s).now_t_boot_s - c.run_origin_t_boot_s
