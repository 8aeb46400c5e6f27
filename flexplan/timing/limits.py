"""Per-axis motion limits of the end effector's grippers and the controller rate.

Every gripper moves in x, y and z; the same per-axis limits apply to each gripper. The
defaults describe a gantry draping cell moving a prepreg ply quasi-statically (DESIGN.md
§8): the ply hangs from the grippers like a set of cables, and the motion must be slow and
smooth enough that the hanging fabric stays in the static shape the ply model predicts.

- ``v_max = 0.05 m/s``: a drape of a 300 mm ply covers about 0.1-0.3 m of gripper travel,
  i.e. a few seconds, which keeps the aerodynamic drag on the sheet negligible.
- ``a_max = 0.25 m/s^2`` (about 2.5 % of g): under a horizontal acceleration a a hanging
  strip swings out by an angle of about a/g, here 0.025 rad, so the sheet stays within a few
  percent of the static shape that the optimizer checked.
- ``j_max = 2.5 m/s^3``: the acceleration ramps in a_max / j_max = 0.1 s, a tenth of the
  pendulum period of a 0.1-0.3 m hanging strip (2 pi sqrt(L/g) = 0.6-1.1 s), so the ramps
  do not excite the sheet's swing.
- ``rate_hz = 250``: the 4 ms interpolation cycle of common external-motion interfaces
  (KUKA RSI, ABB EGM); PLC-driven gantries run at this rate or at a multiple of it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flexplan.errors import InputError

FloatArray = NDArray[np.float64]

DEFAULT_V_MAX = 0.05
DEFAULT_A_MAX = 0.25
DEFAULT_J_MAX = 2.5
DEFAULT_RATE_HZ = 250.0


def _axis_vector(value: ArrayLike, name: str) -> FloatArray:
    """``value`` (scalar or 3 numbers) as a read-only ``(3,)`` positive finite array."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"must be 3 numbers [x, y, z], got {value!r}", field=name) from exc
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,):
        raise InputError(f"must be 3 numbers [x, y, z], got shape {arr.shape}", field=name)
    bad = ~np.isfinite(arr) | (arr <= 0.0)
    if np.any(bad):
        i = int(np.argmax(bad))
        raise InputError(f"must be finite and > 0 on every axis, got {'xyz'[i]} = {arr[i]:g}",
                         field=name)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class MotionLimits:
    """Per-axis limits of every gripper and the controller rate.

    Parameters
    ----------
    v_max : ``(3,)`` float [m/s], velocity limit of the x, y and z axes (a scalar is
        broadcast to all three)
    a_max : ``(3,)`` float [m/s^2], acceleration limits
    j_max : ``(3,)`` float [m/s^3], jerk limits
    rate_hz : controller rate [Hz]; setpoints are spaced by ``1 / rate_hz`` [s]
    """

    v_max: FloatArray = field(default_factory=lambda: np.full(3, DEFAULT_V_MAX))
    a_max: FloatArray = field(default_factory=lambda: np.full(3, DEFAULT_A_MAX))
    j_max: FloatArray = field(default_factory=lambda: np.full(3, DEFAULT_J_MAX))
    rate_hz: float = DEFAULT_RATE_HZ

    def __post_init__(self) -> None:
        for name in ("v_max", "a_max", "j_max"):
            object.__setattr__(self, name, _axis_vector(getattr(self, name), f"limits.{name}"))
        try:
            rate = float(self.rate_hz)
        except (TypeError, ValueError):
            rate = math.nan
        if not math.isfinite(rate) or rate <= 0:
            raise InputError(f"must be finite and > 0 Hz, got {self.rate_hz!r}",
                             field="limits.rate_hz")
        object.__setattr__(self, "rate_hz", rate)

    @property
    def dt(self) -> float:
        """Controller period [s]."""
        return 1.0 / self.rate_hz

    def tiled(self, n_grippers: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(v, a, j)`` limits of the ``3 n`` stacked axes ``[x0, y0, z0, x1, ...]``."""
        return (np.tile(self.v_max, n_grippers), np.tile(self.a_max, n_grippers),
                np.tile(self.j_max, n_grippers))

    def to_dict(self) -> dict[str, Any]:
        """``{"v_max": [x, y, z], "a_max": ..., "j_max": ..., "rate_hz": ...}`` (plan.json)."""
        return {"v_max": self.v_max.tolist(), "a_max": self.a_max.tolist(),
                "j_max": self.j_max.tolist(), "rate_hz": self.rate_hz}

    @classmethod
    def from_dict(cls, data: dict[str, Sequence[float] | float]) -> MotionLimits:
        """Inverse of ``to_dict``; missing keys take the defaults."""
        unknown = set(data) - {"v_max", "a_max", "j_max", "rate_hz"}
        if unknown:
            raise InputError(f"unknown keys {sorted(unknown)}", field="limits")
        return cls(**data)  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MotionLimits):
            return NotImplemented
        return self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def _key(self) -> tuple[tuple[float, ...], ...]:
        return (tuple(self.v_max), tuple(self.a_max), tuple(self.j_max), (self.rate_hz,))
