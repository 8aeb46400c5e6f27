"""The ply at a waypoint, re-simulated with the cable model, as drawable geometry.

``flexplan.simulate.simulate`` gives the free sub-cables; the portions already on the
mold are the contact intervals of the waypoint's contact state (paper Fig. 8). Each
cable is put back together from both, ordered by fabric arc length ``s``, and every
unit cell is filled with a Coons patch of its four edge cables. Pure numpy: no
matplotlib here.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexplan.problem import Problem
from flexplan.simulate import simulate

#: Points per contact portion drawn on the mold (2-3 mm apart on a 150 mm cable).
CONTACT_POINTS = 41
#: Samples per edge of a Coons patch: 17 resolves the sag of a 150 mm cell (~9 mm apart).
PATCH_SAMPLES = 17


@dataclass(frozen=True)
class PlyShape:
    """The ply at one waypoint [m]."""

    k: int  #: waypoint index
    grippers: np.ndarray  #: (N, 3) gripper positions
    cables: dict[str, np.ndarray]  #: label -> (n, 3) whole cable, gripper to gripper
    contact: list[np.ndarray]  #: (n, 3) portions fixed on the mold
    fronts: np.ndarray  #: (m, 3) contact fronts
    cells: list[np.ndarray]  #: (n, n, 3) Coons patch of every unit cell
    segments: int  #: contact segments reported by the model


def mold_points(problem: Problem, p0: np.ndarray, p1: np.ndarray,
                n: int = CONTACT_POINTS) -> np.ndarray:
    """Points on the mold below the straight plan-view line p0 -> p1, ``(n, 3)`` [m]."""
    w = np.linspace(0.0, 1.0, n)[:, None]
    xy = (1.0 - w) * np.asarray(p0, float)[None, :2] + w * np.asarray(p1, float)[None, :2]
    return np.column_stack([xy, problem.surface.height(xy)])


def _chord_s(points: np.ndarray, s0: float, s1: float) -> np.ndarray:
    """Arc-length coordinates of a piece's points spread by chord length over [s0, s1]."""
    d = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    if d[-1] <= 0.0:
        return np.linspace(s0, s1, len(points))
    return s0 + (s1 - s0) * d / d[-1]


def assemble_cables(problem: Problem, doc: dict[str, Any], state: dict[str, Any]
                    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[np.ndarray]]:
    """Whole cables from a ``simulate`` document and the contact state it was given.

    Returns ``(points, s, contact)``: label -> ``(n, 3)`` [m], label -> ``(n,)`` fabric
    arc length [m] (increasing), and the contact portions ``(n, 3)`` [m].
    """
    pieces: dict[str, list[tuple[float, np.ndarray, np.ndarray]]] = {}
    for c in doc["cables"]:
        pts = np.asarray(c["points"], dtype=float)
        s0, s1 = (float(v) for v in c["s_m"])
        pieces.setdefault(c["cable"], []).append((s0, pts, _chord_s(pts, s0, s1)))
    contact = []
    for iv in state.get("intervals", []):
        pts = mold_points(problem, iv["p0"], iv["p1"])
        s0, s1 = (float(v) for v in iv["s_m"])
        contact.append(pts)
        pieces.setdefault(iv["cable"], []).append((s0, pts, np.linspace(s0, s1, len(pts))))
    points, arc = {}, {}
    for label, parts in pieces.items():
        parts.sort(key=lambda p: p[0])
        points[label] = np.concatenate([p[1] for p in parts])
        arc[label] = np.maximum.accumulate(np.concatenate([p[2] for p in parts]))
    return points, arc, contact


def resample(points: np.ndarray, s: np.ndarray, n: int) -> np.ndarray:
    """``n`` points at equal fabric arc length along a cable, ``(n, 3)``."""
    if s[-1] <= s[0]:
        return np.repeat(points[:1], n, axis=0)
    q = np.linspace(s[0], s[-1], n)
    return np.column_stack([np.interp(q, s, points[:, i]) for i in range(3)])


def coons_patch(bottom: np.ndarray, top: np.ndarray, left: np.ndarray, right: np.ndarray
                ) -> np.ndarray:
    """Bilinearly blended Coons patch of four boundary curves, ``(n, n, 3)``.

    ``bottom``/``top`` run along u (``(n, 3)``, from the left to the right edge),
    ``left``/``right`` along v (from the bottom to the top edge). Entry ``[i, j]`` is the
    point at ``u = i / (n - 1)``, ``v = j / (n - 1)``; the patch reproduces all four curves.
    """
    n = len(bottom)
    u = np.linspace(0.0, 1.0, n)[:, None, None]
    v = np.linspace(0.0, 1.0, n)[None, :, None]
    p00, p10, p01, p11 = bottom[0], bottom[-1], top[0], top[-1]
    ruled_v = (1 - v) * bottom[:, None, :] + v * top[:, None, :]
    ruled_u = (1 - u) * left[None, :, :] + u * right[None, :, :]
    corners = ((1 - u) * (1 - v) * p00 + u * (1 - v) * p10 + (1 - u) * v * p01
               + u * v * p11)
    return ruled_v + ruled_u - corners


def patch_shear_deg(patch: np.ndarray) -> np.ndarray:
    """Shear angle of every quad of a patch, ``(n-1, n-1)`` [deg]: 90 minus the fibre angle."""
    du = np.diff(patch, axis=0)[:, :-1] + np.diff(patch, axis=0)[:, 1:]
    dv = np.diff(patch, axis=1)[:-1] + np.diff(patch, axis=1)[1:]
    cos = np.sum(du * dv, axis=-1) / np.maximum(
        np.linalg.norm(du, axis=-1) * np.linalg.norm(dv, axis=-1), 1e-300)
    return 90.0 - np.degrees(np.arccos(np.clip(np.abs(cos), 0.0, 1.0)))


def _edge(points: dict[str, np.ndarray], arc: dict[str, np.ndarray], a: str, b: str,
          n: int) -> np.ndarray:
    """Edge cable from gripper ``a`` to gripper ``b``, resampled to ``n`` points."""
    if f"{a}-{b}" in points:
        return resample(points[f"{a}-{b}"], arc[f"{a}-{b}"], n)
    return resample(points[f"{b}-{a}"], arc[f"{b}-{a}"], n)[::-1]


def ply_shape(problem: Problem, waypoint: dict[str, Any], ids: list[str],
              samples: int = PATCH_SAMPLES) -> PlyShape:
    """Re-simulate the ply at a ``plan.json`` waypoint (its positions and contact state)."""
    state = waypoint.get("contact_state") or {}
    doc = simulate(problem, waypoint["positions"], state, check_stretch=False)
    points, arc, contact = assemble_cables(problem, doc, state)
    cells = []
    for a, b, c, d in problem.ply.grid.cells:
        ga, gb, gc, gd = (ids[i] for i in (a, b, c, d))
        cells.append(coons_patch(_edge(points, arc, ga, gb, samples),
                                 _edge(points, arc, gd, gc, samples),
                                 _edge(points, arc, ga, gd, samples),
                                 _edge(points, arc, gb, gc, samples)))
    fronts = np.array([f["point"] for f in doc["contact"]["fronts"]], dtype=float).reshape(-1, 3)
    grippers = np.array([waypoint["positions"][g] for g in ids], dtype=float)
    return PlyShape(k=int(waypoint["k"]), grippers=grippers, cables=points, contact=contact,
                    fronts=fronts, cells=cells, segments=int(doc["contact"]["segments"]))


def strip_curve(shape: PlyShape, ids: list[str]) -> np.ndarray:
    """A 2D strip as one curve from its first to its last gripper, ``(n, 3)`` [m]."""
    parts = []
    for a, b in itertools.pairwise(ids):
        pts = shape.cables.get(f"{a}-{b}")
        parts.append(pts if pts is not None else shape.cables[f"{b}-{a}"][::-1])
    return np.concatenate(parts)
