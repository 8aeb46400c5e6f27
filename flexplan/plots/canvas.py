"""The one place that imports matplotlib: the optional ``plot`` extra, Agg figures.

Figures are ``matplotlib.figure.Figure`` objects drawn on the Agg canvas directly, so
pyplot's global state (and whatever backend a user's session has chosen) is never
touched. Every figure has a fixed size in pixels (``FIGURE_PX``) so tests and the report
can rely on it.
"""

from __future__ import annotations

import contextlib
import importlib
from pathlib import Path
from typing import Any

from flexplan.errors import InputError

#: How to get the optional dependency (pyproject.toml ``[project.optional-dependencies]``).
INSTALL_HINT = "pip install 'flexplan[plot]'"
#: Resolution of every figure [dots per inch]: ~100 keeps PNGs well under 200 kB.
DPI = 100
#: Colours of the PNG palette (256: no visible banding in the colour maps used here).
PALETTE_COLOURS = 256
#: Palette entries kept for a figure's colour map (the rest fit the image).
RESERVED_COLOURS = 96
#: Colours always kept exactly in the palette: the marker and line colours used.
KEY_COLOURS = ("black", "white", "tab:red", "tab:blue", "tab:green", "tab:orange",
               "tab:purple", "tab:brown", "tab:cyan", "0.55", "0.25")
#: Size of each figure kind [px] (width, height) at ``DPI``.
FIGURE_PX: dict[str, tuple[int, int]] = {
    "drape_2d": (1100, 430),
    "drape_3d": (1350, 880),  # two rows of panels; see drape.drape_3d_layout
    "target_net_2d": (1000, 420),
    "target_net_3d": (1300, 560),
    "paths": (1400, 480),
    "setpoints": (1000, 860),
    "iterations": (1100, 720),
}

#: Colours shared by the figures (the paper's: mold black, ply red/grey, boundary blue).
MOLD = "black"
FINAL = "tab:red"
INTERMEDIATE = "0.55"
BOUNDARY = "tab:blue"
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")  # x, y, z


class MissingPlotExtraError(InputError):
    """matplotlib (the ``plot`` extra) is not installed."""


def require_matplotlib() -> Any:
    """Import matplotlib or raise ``MissingPlotExtraError`` saying how to install it."""
    try:
        mpl = importlib.import_module("matplotlib")
        importlib.import_module("matplotlib.figure")
        importlib.import_module("matplotlib.backends.backend_agg")
    except ImportError:
        raise MissingPlotExtraError(f"figures need matplotlib, which is not installed: "
                               f"{INSTALL_HINT}") from None
    return mpl


def new_figure(kind: str | tuple[int, int]) -> Any:
    """An empty Agg ``Figure`` of the size of ``kind`` (a key of ``FIGURE_PX``) or (w, h) [px]."""
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    w, h = FIGURE_PX[kind] if isinstance(kind, str) else kind
    fig = Figure(figsize=(w / DPI, h / DPI), dpi=DPI)
    FigureCanvasAgg(fig)
    return fig


def add_3d(fig: Any, *args: Any, rect: tuple[float, float, float, float] | None = None,
           **kwargs: Any) -> Any:
    """A 3D axes: a subplot (``args``) or at ``rect`` in figure fractions (registers mplot3d)."""
    importlib.import_module("mpl_toolkits.mplot3d")
    if rect is not None:
        return fig.add_axes(rect, projection="3d", **kwargs)
    return fig.add_subplot(*args, projection="3d", **kwargs)


def save(fig: Any, path: Path, reserve: Any = None) -> Path:
    """Write ``fig`` as PNG at its own size (no tight bounding box: the size is fixed).

    The image is reduced to a palette of ``PALETTE_COLOURS`` with Pillow (a dependency
    of matplotlib), which keeps shaded 3D figures well under 200 kB. ``reserve``
    (``(n, 3|4)`` RGB(A) in [0, 1], e.g. samples of a colour map) and ``KEY_COLOURS`` are
    kept exactly, so a colour bar stays smooth and small markers keep their colour; the
    rest of the palette is fitted to the image. An unwritable path is an ``InputError``.
    """
    tmp = path.with_name(f".{path.name}.partial")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_png(fig, tmp, reserve)
        tmp.replace(path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink(missing_ok=True)
        raise InputError(f"cannot write ({exc.strerror or exc})", file=str(path)) from None
    return path


def _write_png(fig: Any, tmp: Path, reserve: Any) -> None:
    """The PNG of ``save`` (palette image, or plain RGBA without Pillow)."""
    import numpy as np

    try:
        from PIL import Image
    except ImportError:  # matplotlib without Pillow: a plain RGBA PNG
        fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None})
    else:
        fig.canvas.draw()
        rgb = np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
        image = Image.fromarray(rgb, "RGB")
        from matplotlib.colors import to_rgb

        keep = [to_rgb(c) for c in KEY_COLOURS]
        if reserve is not None:
            keep += [tuple(c[:3]) for c in np.asarray(reserve, float)]
        fixed = np.round(np.array(keep) * 255).astype(np.uint8)
        fitted = image.quantize(PALETTE_COLOURS - len(fixed), method=Image.Quantize.MEDIANCUT)
        own = np.array(fitted.getpalette()[:3 * (PALETTE_COLOURS - len(fixed))],
                       np.uint8).reshape(-1, 3)
        palette = np.concatenate([fixed, own])
        image = Image.fromarray(nearest_index(rgb, palette), "P")
        image.putpalette(palette.ravel().tolist())
        image.save(tmp, format="PNG", optimize=True)


def nearest_index(rgb: Any, palette: Any) -> Any:
    """Index of the nearest ``palette`` colour of every pixel, ``(h, w)`` uint8.

    ``rgb`` is ``(h, w, 3)`` uint8, ``palette`` ``(n <= 256, 3)`` uint8. Exact (Pillow's
    own palette mapping goes through a reduced-precision cache and can turn white grey);
    the work is per distinct colour, of which a figure has a few ten thousand.
    """
    import numpy as np

    packed = (rgb[..., 0].astype(np.int32) << 16) | (rgb[..., 1].astype(np.int32) << 8) | (
        rgb[..., 2])
    colours, inverse = np.unique(packed.ravel(), return_inverse=True)
    c = np.stack([colours >> 16, (colours >> 8) & 255, colours & 255], axis=1).astype(float)
    best = np.empty(len(c), np.uint8)
    p = palette.astype(float)
    for lo in range(0, len(c), 8192):  # bounded memory: 8192 x 256 distances at a time
        d = ((c[lo:lo + 8192, None, :] - p[None, :, :]) ** 2).sum(axis=2)
        best[lo:lo + 8192] = np.argmin(d, axis=1)
    return best[inverse].reshape(rgb.shape[:2])


def colormap_samples(cmap: Any, n: int = RESERVED_COLOURS) -> Any:
    """``n`` evenly spaced RGBA colours of a colour map (for ``save(reserve=...)``)."""
    import numpy as np

    return cmap(np.linspace(0.0, 1.0, n))


def colormap(name: str) -> Any:
    """A copy of a registered colormap (safe to modify)."""
    import matplotlib

    return matplotlib.colormaps[name].copy()
