"""The paper's Figs. 3-5 for one plan, in one figure: path (top view and 3-D) with the
no-fly spheres and the dock; surge and sway against their bounds; heading and heading rate
against their bounds."""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from companion.config import Scenario
from companion.planner import PlanResult


def plan_figure(sc: Scenario, result: PlanResult) -> Figure:
    """The figure (not saved). Axes carry labels a test can read back."""
    tr = result.trajectory
    if tr is None:
        raise ValueError("plan has no trajectory")
    v = sc.vehicle
    fig = plt.figure(figsize=(14, 9), constrained_layout=True)
    grid = fig.add_gridspec(2, 3)
    top = fig.add_subplot(grid[0, 0])
    p = tr.position_ned_m
    top.plot(p[:, 1], p[:, 0], "b-", label="planned path")
    for z in sc.no_fly:
        top.add_patch(plt.Circle((z.center_ned_m[1], z.center_ned_m[0]), z.radius_m,
                                 color="r", alpha=0.3))
    d = np.asarray(sc.dock.position_ned_m)
    axis = sc.dock.axis_ned
    mouth_back = d - axis * sc.dock.approach_length_m
    top.plot([mouth_back[1], d[1]], [mouth_back[0], d[0]], "k--", label="dock axis")
    top.plot(d[1], d[0], "ks", label="dock")
    top.plot(p[0, 1], p[0, 0], "go", label="start")
    top.set(xlabel="east (m)", ylabel="north (m)", title="Top view (NED)", aspect="equal")
    top.legend(loc="best", fontsize="small", framealpha=0.5)
    ax3 = fig.add_subplot(grid[1, 0], projection="3d")
    ax3.plot(p[:, 1], p[:, 0], -p[:, 2], "b-", label="planned path")
    uu, vv = np.mgrid[0:2 * np.pi:16j, 0:np.pi:8j]
    for z in sc.no_fly:
        c, r = z.center_ned_m, z.radius_m
        ax3.plot_wireframe(c[1] + r * np.cos(uu) * np.sin(vv), c[0] + r * np.sin(uu) * np.sin(vv),
                           -(c[2] + r * np.cos(vv)), color="r", alpha=0.3, linewidth=0.5)
    ax3.plot([d[1]], [d[0]], [-d[2]], "ks")
    # true scale across, the vertical stretched (and said so) when the depth range is under
    # a quarter of the horizontal one, so that a dive shows and a sphere stays a sphere
    # across
    pts = np.vstack([p, *[np.asarray(z.center_ned_m) + z.radius_m * np.array(
        [[1, 1, 1], [-1, -1, -1]]) for z in sc.no_fly]])
    span = np.maximum(pts.max(axis=0) - pts.min(axis=0), 1.0)  # a level path: 1 m deep
    across = max(span[0], span[1])
    stretch = min(max(1, int(0.25 * across / span[2])), 10)
    ax3.set_box_aspect((span[1], span[0], span[2] * stretch))
    ax3.set(xlabel="east (m)", ylabel="north (m)", zlabel="up (m)",
            title="3-D path" + ("" if stretch == 1 else f" (vertical x{stretch})"))
    t = tr.t_s
    body = tr.body_velocity_mps
    sp = fig.add_subplot(grid[0, 1])
    sp.plot(t, body[:, 0], "b-", label="surge u")
    sp.axhline(v.surge_max_mps, color="r", label="surge bounds")
    sp.axhline(v.surge_min_mps, color="r")
    sp.set(xlabel="time (s)", ylabel="m/s", title="Surge")
    sp.legend(fontsize="small")
    sw = fig.add_subplot(grid[1, 1])
    sw.plot(t, body[:, 1], "b-", label="sway v")
    sw.axhline(v.sway_max_mps, color="r", label="sway bounds")
    sw.axhline(-v.sway_max_mps, color="r")
    sw.set(xlabel="time (s)", ylabel="m/s", title="Sway")
    sw.legend(fontsize="small")
    hd = fig.add_subplot(grid[0, 2])
    hd.plot(t, np.degrees(tr.yaw_rad), "b-", label="heading")
    hd.axhline(np.degrees(sc.dock.yaw_rad), color="k", linestyle="--", label="dock heading")
    hd.set(xlabel="time (s)", ylabel="deg", title="Heading")
    hd.legend(fontsize="small")
    hr = fig.add_subplot(grid[1, 2])
    rate = np.degrees(tr.yaw_rate_rad_s)
    hr.plot(t, rate, "b-", label="heading rate")
    lim = np.degrees(v.yaw_rate_max_rad_s)
    hr.axhline(lim, color="r", label="heading-rate bounds")
    hr.axhline(-lim, color="r")
    title = "Heading rate"
    peak = float(np.nanmax(np.abs(rate))) if rate.size else 0.0
    if peak > 3.0 * lim:  # a spike of an infeasible plan would flatten the rest
        hr.set_ylim(-3.0 * lim, 3.0 * lim)
        title += f" (clipped at 3x the bound; peak {peak:.0f} deg/s)"
    hr.set(xlabel="time (s)", ylabel="deg/s", title=title)
    hr.legend(fontsize="small")
    fig.suptitle(f"{sc.name}: {result.status.value}, flight time {result.flight_time_s:.1f} s, "
                 f"path {result.path_length_m:.1f} m ({result.solver})")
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

