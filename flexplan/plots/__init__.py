"""Figures of a plan output folder (the optional ``plot`` extra: matplotlib).

``plot_folder(outdir)`` writes PNGs into ``outdir/figures/``:

==========================  ===============================================================
``drape.png``               the ply at chosen waypoints over the mold (paper Figs. 9, 15,
                            17, 18)
``target_net.png``          the kinematic-mapping net coloured by shear, locking angle on
                            the colour bar
``paths.png``               every gripper's path (3D and plan view; x-z in 2D) and its
                            distance to target
``iterations.png``          objective, front angles, contact fronts and segments per
                            iteration
``setpoints_<id>.png``      position, velocity, acceleration and jerk of each gripper with
                            the limits (only when setpoints exist)
==========================  ===============================================================

matplotlib is imported only inside these functions (Agg canvas, no pyplot); the core
never imports this package. Without matplotlib, ``MissingPlotExtraError`` (an ``InputError``,
exit code 2) says how to install it.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from flexplan.plots.canvas import (
    FIGURE_PX,
    INSTALL_HINT,
    MissingPlotExtraError,
    require_matplotlib,
)
from flexplan.plots.folder import PlanFolder, choose_frames, load_folder, parse_iterations

log = logging.getLogger(__name__)

#: Sub-folder of the output folder that receives the figures.
FIGURES_DIR = "figures"
#: Ways to colour the ply cells of a 3D drape figure.
COLOR_BY = ("height", "shear")


@dataclass(frozen=True)
class FigureFile:
    """One written figure."""

    kind: str  #: ``drape``, ``target_net``, ``paths``, ``iterations``, ``setpoints``
    path: Path
    caption: str
    size_px: tuple[int, int]  #: (width, height) of the PNG


def _drape_caption(folder: PlanFolder, frames: list[int]) -> str:
    its = ", ".join(map(str, frames))
    if folder.is_2d:
        return (f"The ply (cable model, re-simulated) at iterations {its}: grey dashed "
                "intermediate, red the last one; mold black; grippers dots, targets blue "
                "crosses, orange the contact portions of the last iteration (cf. paper "
                "Figs. 9 and 15).")
    return (f"The ply cells (Coons patches of the re-simulated edge cables) at iterations "
            f"{its} over the mold; grippers as circles of the gripper diameter (green dot: "
            "placed), red dots contact fronts, blue dashed the prescribed boundary "
            "(outline of the target net, or of the target grid for explicit targets) (cf. "
            "paper Figs. 17 and 18).")


def plot_folder(outdir: str | Path, iterations: list[int] | None = None, *,
                color_by: str = "height", mold: str | None = None, ply: str | None = None,
                settings: str | None = None) -> list[FigureFile]:
    """Write every figure that can be drawn for a plan output folder; return them.

    ``iterations`` are waypoint numbers ``k`` (0 = start) for the drape sequence; by
    default about six spread evenly, first and last included. ``mold``/``ply``/
    ``settings`` override the input files named in ``plan.json``. An infeasible plan is
    drawn too (no setpoint figures); without the input files the ply is not drawn.
    """
    require_matplotlib()
    folder = load_folder(outdir, mold=mold, ply=ply, settings=settings)
    return draw_figures(folder, iterations, color_by=color_by)


def draw_figures(folder: PlanFolder, iterations: list[int] | None = None, *,
                 color_by: str = "height") -> list[FigureFile]:
    """``plot_folder`` for a folder already read with ``load_folder``."""
    require_matplotlib()
    from flexplan.errors import InputError
    from flexplan.plots.drape import drape_figure, drape_px
    from flexplan.plots.iterations import iterations_figure
    from flexplan.plots.motion import setpoints_figure
    from flexplan.plots.net import net_figure
    from flexplan.plots.paths import paths_figure

    if color_by not in COLOR_BY:
        raise InputError(f"must be one of {', '.join(COLOR_BY)}, got {color_by!r}",
                         field="--color")
    frames = choose_frames([w["k"] for w in folder.waypoints], iterations)
    out = folder.path / FIGURES_DIR
    dim = "2d" if folder.is_2d else "3d"
    written = [FigureFile("drape", drape_figure(folder, frames, out / "drape.png", color_by),
                          _drape_caption(folder, frames), drape_px(folder, frames))]
    if folder.targets:
        written.append(FigureFile(
            "target_net", net_figure(folder, out / "target_net.png"),
            "The target net of the kinematic mapping coloured by shear angle; the red line "
            "on the colour bar is the locking angle (cells past it are red).",
            FIGURE_PX[f"target_net_{dim}"]))
    written.append(FigureFile(
        "paths", paths_figure(folder, out / "paths.png"),
        "Every gripper's path through the waypoints (o start, x target) and its distance "
        "to the target per iteration.", FIGURE_PX["paths"]))
    written.append(FigureFile(
        "iterations", iterations_figure(folder, out / "iterations.png"),
        "Per-iteration objective, sum of ply-mold angles at the contact fronts, contact "
        "fronts/segments and placed grippers, penetration and tilt.", FIGURE_PX["iterations"]))
    if folder.setpoints is not None:
        for g, gid in enumerate(folder.ids):
            written.append(FigureFile(
                "setpoints", setpoints_figure(folder, g, out / f"setpoints_{gid}.png"),
                f"Setpoints of gripper {gid}: position, velocity, acceleration and jerk (by "
                "finite differences) over time; dashed lines are the per-axis limits.",
                FIGURE_PX["setpoints"]))
    for f in written:
        log.info("wrote %s", f.path)
    return written


__all__ = [
    "COLOR_BY",
    "FIGURES_DIR",
    "FIGURE_PX",
    "INSTALL_HINT",
    "FigureFile",
    "MissingPlotExtraError",
    "PlanFolder",
    "choose_frames",
    "draw_figures",
    "load_folder",
    "parse_iterations",
    "plot_folder",
    "require_matplotlib",
]
