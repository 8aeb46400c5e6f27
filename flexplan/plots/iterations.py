"""Per-iteration diagnostics: objective, front angles, contact fronts and segments."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from flexplan.plots import canvas
from flexplan.plots.folder import PlanFolder


def _series(folder: PlanFolder, key: str, scale: float = 1.0) -> np.ndarray:
    return np.array([float(w.get(key) or 0.0) * scale for w in folder.waypoints])


def _events(axes: Any, folder: PlanFolder) -> None:
    """Second contact segment (red) and recovery events (orange) on every panel."""
    diag = folder.plan.get("diagnostics") or {}
    second = diag.get("first_second_segment") or {}
    for ax in axes:
        if second.get("iteration") is not None:
            ax.axvline(second["iteration"], color="tab:red", lw=1.0, ls="-", alpha=0.7)
        for e in diag.get("recovery_events") or []:
            ax.axvline(e["k"], color="tab:orange", lw=0.9, ls="--")
            if e.get("back_to") is not None:
                ax.axvspan(e["back_to"], e["k"], color="tab:orange", alpha=0.08)


def iterations_figure(folder: PlanFolder, path: Path) -> Path:
    """Objective, front angle sum, contact counts, penetration and tilt per iteration."""
    fig = canvas.new_figure("iterations")
    axes = fig.subplots(2, 2, sharex=True).ravel()
    k = np.array([w["k"] for w in folder.waypoints])
    ax = axes[0]
    ax.plot(k, _series(folder, "objective"), ".-", color="k", ms=3, lw=1, label="waypoint")
    diag = (folder.plan.get("diagnostics") or {}).get("iterations") or []
    failed = [(d["k"], d.get("objective") or 0.0) for d in diag if not d.get("success", True)]
    if failed:
        fk, fo = zip(*failed, strict=True)
        ax.plot(fk, fo, "x", color="tab:red", ms=6, label="optimizer did not converge")
    ax.set_ylabel("objective [-]")
    ax.set_title("objective (seed distance / sum of front angles + penalties)", fontsize=9)
    ax.legend(fontsize=7)
    ax = axes[1]
    ax.plot(k, _series(folder, "front_angle_sum_deg"), ".-", color="tab:purple", ms=3, lw=1)
    ax.set_ylabel("sum of front angles [deg]")
    ax.set_title("ply-mold angle at the contact fronts", fontsize=9)
    ax = axes[2]
    for key, colour, label in (("contact_segments", "tab:red", "contact segments"),
                               ("fronts", "tab:blue", "contact fronts")):
        ax.step(k, _series(folder, key), where="post", color=colour, lw=1.3, label=label)
    placed = np.array([len(w.get("placed", [])) for w in folder.waypoints])
    ax.step(k, placed, where="post", color="tab:green", lw=1.3, label="grippers placed")
    ax.set_ylabel("count")
    ax.set_xlabel("iteration (waypoint k)")
    ax.legend(fontsize=7)
    ax.set_title("contact (red line: first second segment; orange: back-tracking)", fontsize=9)
    ax = axes[3]
    ax.plot(k, _series(folder, "max_penetration_m", 1e3), color="tab:brown", lw=1.2,
            label="max penetration [mm]")
    ax.set_ylabel("max penetration [mm]", color="tab:brown")
    tw = ax.twinx()
    tw.plot(k, _series(folder, "max_tilt_deg"), color="tab:cyan", lw=1.2)
    tw.set_ylabel("max gripper tilt [deg]", color="tab:cyan")
    ax.set_xlabel("iteration (waypoint k)")
    ax.set_title("penetration and tilt", fontsize=9)
    for a in axes:
        a.grid(alpha=0.3)
        a.tick_params(labelsize=7)
    _events(axes, folder)
    q = folder.plan.get("quality") or {}
    fig.suptitle(f"per-iteration diagnostics: {folder.plan['status']}, "
                 f"{q.get('iterations', len(k) - 1)} iterations, max "
                 f"{q.get('max_contact_segments', '?')} contact segment(s)", fontsize=10)
    fig.subplots_adjust(left=0.07, right=0.93, top=0.91, bottom=0.08, hspace=0.2, wspace=0.28)
    return canvas.save(fig, path)
