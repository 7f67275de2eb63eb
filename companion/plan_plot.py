"""The paper's Figs. 3-5 for one plan, in one figure: path (top view and 3-D) with the
no-fly spheres and the dock; surge and sway against their bounds; heading and heading rate
against their bounds; and depth and pitch against theirs, so that every limit a plan can
break has a panel (an infeasible plan's figure shows what was violated where)."""

from __future__ import annotations

import io
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.axes3d import Axes3D

from companion.config import Scenario
from companion.planner import PlanResult, Trajectory
from companion.plot_scale import box_aspect, few_ticks

RATE_CLIP = 3.0  # the heading-rate panel shows at most this many times the bound
DEPTH_NEAR_M = 2.0  # a depth limit this near the path (or its depth range) is drawn


def _top_view(ax: Axes, sc: Scenario, tr: Trajectory) -> None:
    p = tr.position_ned_m
    ax.plot(p[:, 1], p[:, 0], "b-", label="planned path")
    for z in sc.no_fly:
        ax.add_patch(plt.Circle((z.center_ned_m[1], z.center_ned_m[0]), z.radius_m,
                                color="r", alpha=0.3))
    d = np.asarray(sc.dock.position_ned_m)
    back = d - sc.dock.axis_ned * sc.dock.approach_length_m
    ax.plot([back[1], d[1]], [back[0], d[0]], "k--", label="dock axis")
    ax.plot(d[1], d[0], "ks", label="dock")
    ax.plot(p[0, 1], p[0, 0], "go", label="start")
    # true scale, the panel kept its size: the shorter extent is widened instead (a path
    # mostly north-south left a sliver of a panel, its legend over the dock)
    ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.08)
    ax.set(xlabel="east (m)", ylabel="north (m)", title="Top view (NED)")
    ax.legend(loc="best", fontsize="small", framealpha=0.7)


def _path_3d(ax: Axes3D, sc: Scenario, tr: Trajectory) -> None:
    p = tr.position_ned_m
    ax.plot(p[:, 1], p[:, 0], -p[:, 2], "b-", label="planned path")
    uu, vv = np.mgrid[0:2 * np.pi:16j, 0:np.pi:8j]
    for z in sc.no_fly:
        c, r = z.center_ned_m, z.radius_m
        ax.plot_wireframe(c[1] + r * np.cos(uu) * np.sin(vv), c[0] + r * np.sin(uu) * np.sin(vv),
                          -(c[2] + r * np.cos(vv)), color="r", alpha=0.3, linewidth=0.5)
    d = sc.dock.position_ned_m
    ax.plot([d[1]], [d[0]], [-d[2]], "ks")
    box = box_aspect([p], [(z.center_ned_m, z.radius_m) for z in sc.no_fly])
    assert box is not None  # the plan has samples
    aspect, stretch = box
    ax.set_box_aspect(aspect)
    few_ticks(ax)
    # the vertical axis named in the title: its own label ran into the next panel's
    ax.set(xlabel="east (m)", ylabel="north (m)",
           title="3-D path, vertical: up (m)" + ("" if stretch == 1 else f", x{stretch}"))


def _bounded(ax: Axes, t: np.ndarray, y: np.ndarray, *, label: str, lo: float, hi: float,
             bounds: str, unit: str, title: str) -> None:
    ax.plot(t, y, "b-", label=label)
    ax.axhline(hi, color="r", label=bounds)
    ax.axhline(lo, color="r")
    ax.set(xlabel="time (s)", ylabel=unit, title=title)
    ax.legend(fontsize="small")


def dock_heading_deg(sc: Scenario, tr: Trajectory) -> float:
    """The dock's heading in the plan's unwrapped branch, near its last heading (deg): a dock
    at -175 deg with the plan ending at 185 deg was drawn 360 deg away, the plan flattened."""
    end = float(tr.yaw_rad[-1])
    return math.degrees(end + math.remainder(sc.dock.yaw_rad - end, 2.0 * math.pi))


def plan_figure(sc: Scenario, result: PlanResult) -> Figure:
    """The figure (not saved). Axes carry labels a test can read back."""
    tr = result.trajectory
    if tr is None:
        raise ValueError("plan has no trajectory")
    v = sc.vehicle
    fig = plt.figure(figsize=(17, 9), constrained_layout=True)
    grid = fig.add_gridspec(2, 4, width_ratios=(1.3, 1, 1, 1))
    _top_view(fig.add_subplot(grid[0, 0]), sc, tr)
    ax3 = fig.add_subplot(grid[1, 0], projection="3d")
    assert isinstance(ax3, Axes3D)
    _path_3d(ax3, sc, tr)
    t, body = tr.t_s, tr.body_velocity_mps
    _bounded(fig.add_subplot(grid[0, 1]), t, body[:, 0], label="surge u",
             lo=v.surge_min_mps, hi=v.surge_max_mps, bounds="surge bounds", unit="m/s",
             title="Surge")
    _bounded(fig.add_subplot(grid[1, 1]), t, body[:, 1], label="sway v", lo=-v.sway_max_mps,
             hi=v.sway_max_mps, bounds="sway bounds", unit="m/s", title="Sway")
    hd = fig.add_subplot(grid[0, 2])
    hd.plot(t, np.degrees(tr.yaw_rad), "b-", label="heading")
    hd.axhline(dock_heading_deg(sc, tr), color="k", linestyle="--", label="dock heading")
    hd.set(xlabel="time (s)", ylabel="deg", title="Heading")
    hd.legend(fontsize="small")
    hr = fig.add_subplot(grid[1, 2])
    rate = np.degrees(tr.yaw_rate_rad_s)
    lim = math.degrees(v.yaw_rate_max_rad_s)
    title = "Heading rate"
    peak = float(np.nanmax(np.abs(rate))) if rate.size else 0.0
    _bounded(hr, t, rate, label="heading rate", lo=-lim, hi=lim, bounds="heading-rate bounds",
             unit="deg/s", title=title)
    if peak > RATE_CLIP * lim:  # a spike of an infeasible plan would flatten the rest
        hr.set_ylim(-RATE_CLIP * lim, RATE_CLIP * lim)
        hr.set_title(f"{title} (peak {peak:.0f}, clipped)")
    dp = fig.add_subplot(grid[0, 3])
    depth = tr.position_ned_m[:, 2]
    _bounded(dp, t, depth, label="depth", lo=v.depth_min_m, hi=v.depth_max_m,
             bounds="depth limits", unit="m",
             title=f"Depth (limits {v.depth_min_m:g}-{v.depth_max_m:g} m)")
    # the path's own range, a limit shown when near it: 1-100 m flattened a 5 m dive
    span = max(float(np.ptp(depth)), DEPTH_NEAR_M)
    near = [x for x in (v.depth_min_m, v.depth_max_m)
            if abs(x - float(np.clip(x, depth.min(), depth.max()))) <= span]
    lo, hi = min([float(depth.min()), *near]), max([float(depth.max()), *near])
    dp.set_ylim(hi + 0.1 * span, lo - 0.1 * span)  # down is down
    pitch_max = math.degrees(v.pitch_max_rad)
    _bounded(fig.add_subplot(grid[1, 3]), t, np.degrees(tr.pitch_rad), label="pitch",
             lo=-pitch_max, hi=pitch_max, bounds="pitch bounds", unit="deg", title="Pitch")
    fig.suptitle(f"{sc.name}: {result.status.value}, flight time {result.flight_time_s:.1f} s, "
                 f"path {result.path_length_m:.1f} m ({result.solver})"
                 + ("" if result.feasible else f"; {result.message}"))
    return fig


def plan_figure_png(sc: Scenario, result: PlanResult) -> bytes:
    """The figure as PNG bytes (written by the caller with its other outputs)."""
    fig = plan_figure(sc, result)
    try:
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=90)
        return buf.getvalue()
    finally:
        plt.close(fig)
