"""Setpoint streams of one gripper over time: position, velocity, acceleration, jerk, limits."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexplan.errors import InputError
from flexplan.plots import canvas
from flexplan.plots.folder import PlanFolder, Setpoints

AXES = "xyz"


def _limit(limits: dict[str, Any], key: str, axis: int) -> float | None:
    v = limits.get(key)
    return None if v is None else float(v[axis])


def finite_jerk(sp: Setpoints, g: int) -> tuple[np.ndarray, np.ndarray]:
    """Jerk of gripper ``g`` by first differences of its acceleration: ``(t (M-1,), (M-1, 3))``.

    An independent look at the jerk limit: the stream itself carries no jerk column.
    """
    dt = np.diff(sp.t)
    j = np.diff(sp.acceleration[:, g], axis=0) / np.where(dt > 0, dt, np.inf)[:, None]
    return 0.5 * (sp.t[1:] + sp.t[:-1]), j


def setpoints_figure(folder: PlanFolder, g: int, path: Path) -> Path:
    """Four stacked panels for gripper ``g`` (position, velocity, acceleration, jerk)."""
    sp = folder.setpoints
    if sp is None:
        raise InputError("no setpoints (the plan is infeasible)", file=str(folder.path))
    traj = folder.plan.get("trajectory") or {}
    limits = traj.get("limits") or {}
    fig = canvas.new_figure("setpoints")
    axes = fig.subplots(4, 1, sharex=True)
    used = [0, 2] if folder.is_2d else [0, 1, 2]
    jt, jerk = finite_jerk(sp, g)
    series = [
        (sp.t, sp.position[:, g] * 1e3, "position [mm]", None),
        (sp.t, sp.velocity[:, g], "velocity [m/s]", "v_max"),
        (sp.t, sp.acceleration[:, g], "acceleration [m/s²]", "a_max"),
        (jt, jerk, "jerk [m/s³]\n(finite diff.)", "j_max"),
    ]
    for ax, (t, y, label, key) in zip(axes, series, strict=True):
        for a in used:
            colour = canvas.AXIS_COLOURS[a]
            ax.plot(t, y[:, a], color=colour, lw=1.0, label=AXES[a])
            lim = _limit(limits, key, a) if key else None
            if lim is not None:
                for sign in (1, -1):
                    ax.axhline(sign * lim, color=colour, ls="--", lw=0.8, alpha=0.8)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
        ax.tick_params(labelsize=7)
    for tw in traj.get("waypoint_times_s") or []:
        axes[0].axvline(tw, color="0.85", lw=0.4, zorder=0)
    axes[0].legend(fontsize=7, ncol=3, loc="upper right")
    axes[-1].set_xlabel("t [s]")
    gid = folder.ids[g]
    dur = traj.get("duration_s", float(sp.t[-1]))
    fig.suptitle(f"setpoints of gripper {gid}: {traj.get('mode', '?')} mode, "
                 f"{traj.get('rate_hz', '?')} Hz, {dur:.2f} s; dashed: per-axis limits; "
                 "grey: waypoint times", fontsize=9)
    fig.subplots_adjust(left=0.1, right=0.98, top=0.94, bottom=0.06, hspace=0.12)
    return canvas.save(fig, path)
