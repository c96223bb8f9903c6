"""Figures of a planned and simulated trajectory, per joint, like the thesis's Figs. 5.5–5.10.

Built as `matplotlib.figure.Figure` objects (no pyplot, so no global figure state and no
display needed); the caller decides where to save them.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from modbot.motion.planning import TrajectoryPlan
from modbot.motion.simulation import SimulationResult


def _unit(plan: TrajectoryPlan, joint: int) -> tuple[float, str]:
    """Millimetres for a linear joint (metres in the plan), degrees for a rotary one."""
    if plan.rotary[joint]:
        return float(np.degrees(1.0)), "°"
    return 1e3, "mm"


def planned_position_figure(plan: TrajectoryPlan, joint: int, label: str) -> Figure:
    """The planned position of one joint over time, key points marked (thesis Figs. 5.5–5.7)."""
    scale, unit = _unit(plan, joint)
    table = plan.table(1000.0)
    figure = Figure(figsize=(7.0, 3.6), layout="constrained")
    axes = figure.add_subplot()
    axes.plot(table.time, table.position[:, joint] * scale, label=f"{plan.spline} cubic spline")
    axes.plot(plan.knots, plan.joint_points[:, joint] * scale, "o", color="red", label="key points")
    for k, (t, q) in enumerate(zip(plan.knots, plan.joint_points[:, joint], strict=True)):
        axes.annotate(f"P{k}", (t, q * scale), textcoords="offset points", xytext=(4, 6))
    axes.set_xlabel("time (s)")
    axes.set_ylabel(f"position ({unit})")
    axes.set_title(f"planned trajectory, {label}")
    axes.grid(True, alpha=0.3)
    axes.legend(loc="best")
    return figure


def tracking_figure(
    plan: TrajectoryPlan, result: SimulationResult, joint: int, label: str, controller: str
) -> Figure:
    """Reference against simulated position, and the tracking error (thesis Figs. 5.8–5.10)."""
    scale, unit = _unit(plan, joint)
    record = result.record
    time = record.time - result.trajectory_start_s
    figure = Figure(figsize=(7.0, 5.4), layout="constrained")
    top, bottom = figure.subplots(2, 1, sharex=True, height_ratios=(2, 1))
    top.plot(time, record.reference[:, joint] * scale, label="reference")
    top.plot(time, record.position[:, joint] * scale, "--", label="simulated")
    top.plot(plan.knots - plan.knots[0], plan.joint_points[:, joint] * scale, "o", color="red")
    top.set_ylabel(f"position ({unit})")
    top.set_title(f"{controller} control, {label}")
    top.grid(True, alpha=0.3)
    top.legend(loc="best")
    error = (record.position[:, joint] - record.reference[:, joint]) * scale
    bottom.plot(time, error, color="tab:red")
    bottom.axvspan(0.0, plan.duration, color="0.9", zorder=0)
    bottom.set_xlabel("time from trajectory start (s)")
    bottom.set_ylabel(f"error ({unit})")
    bottom.grid(True, alpha=0.3)
    return figure
