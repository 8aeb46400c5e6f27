"""Committing contact: what touched the mold in an evaluation is fixed there for good.

``commit_contact`` turns an evaluation into the next ``ContactState`` (paper Fig. 8):
grippers within GrpTol of the mold are placed; every run of span samples within ConTol
becomes a contact interval on its cable, laid on the mold below the samples; a run that
starts at a contact front extends it. ``contact_segments`` groups the intervals and the
placed grippers into connected contact segments; more than one segment means the ply
will wrinkle or bridge (paper Sec. 3.2, Fig. 9).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flexplan.cable.contact import ContactInterval, ContactState
from flexplan.cable.ply_model import PlyEvaluation, PlyModel
from flexplan.geometry.surface import FloatArray

#: Fabric-coordinate tolerance [m] for "this interval reaches the cable's end".
END_TOL = 1e-6


@dataclass(frozen=True)
class Segment:
    """One connected contact segment."""

    intervals: tuple[ContactInterval, ...]
    grippers: tuple[int, ...]  #: placed grippers in the segment

    def bounds(self) -> FloatArray:
        """Plan-view bounding box ``[[x_min, y_min], [x_max, y_max]]`` [m] of its end points."""
        pts = [iv.p0 for iv in self.intervals] + [iv.p1 for iv in self.intervals]
        arr = np.array(pts, dtype=float)[:, :2] if pts else np.zeros((0, 2))
        return np.array([arr.min(axis=0), arr.max(axis=0)]) if len(arr) else np.full((2, 2),
                                                                                     np.nan)


@dataclass(frozen=True)
class CommitResult:
    """The next contact state and what changed."""

    state: ContactState
    newly_placed: tuple[int, ...]
    new_intervals: int  #: runs that started away from every front (new contact)
    segments: tuple[Segment, ...]


def _cable_length(model: PlyModel, state: ContactState, ev: PlyEvaluation, cable: int) -> float:
    frozen = state.frozen_length(cable)
    if frozen is not None:
        return frozen
    c = model.cables[cable]
    if c.kind == "edge":
        return c.length
    return float(model.cable_lengths(ev.cell_cos, state)[cable])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive index ranges of the True runs of a 1D mask."""
    out: list[tuple[int, int]] = []
    k, n = 0, len(mask)
    while k < n:
        if mask[k]:
            j = k
            while j + 1 < n and mask[j + 1]:
                j += 1
            out.append((k, j))
            k = j + 1
        else:
            k += 1
    return out


@dataclass(frozen=True)
class SeedPatch:
    """The ply around a 3D seed gripper, one contact segment with it (beyond the paper).

    The cable net samples the ply sparsely: where the mold rises away from the seed
    (Example 1), two cables leaving the seed gripper touch the mold a few centimetres from
    it before the gripper lands, at points the net does not connect although the fabric
    between them lies on the same patch of mold. Contact intervals on the seed gripper's
    own cables whose end nearer the seed lies within ``radius`` (plan view) of the seed
    point are therefore counted with the seed gripper as one segment. The drape uses the
    same patch around every gripper the contact has reached (``_Drape.patches``).
    """

    gripper: int  #: the seed gripper
    point: tuple[float, float, float]  #: the seed point (its target) [m]
    radius: float  #: plan-view radius of the patch [m]


def commit_contact(model: PlyModel, state: ContactState, ev: PlyEvaluation, *,
                   con_tol: float, grp_tol: float,
                   patch: SeedPatch | Sequence[SeedPatch] | None = None) -> CommitResult:
    """The contact state after evaluation ``ev`` (ConTol, GrpTol [m], paper Table 2);
    ``patch``: the seed patch of a 3D drape, for the segment count."""
    surface = model.surface
    P = ev.positions
    gap_g = P[:, 2] - surface.height(P[:, :2])
    placed = list(state.placed)
    placed_at = list(state.placed_at)
    newly = []
    for g in range(model.grid.count):
        if g not in placed and gap_g[g] < grp_tol:
            placed.append(g)
            placed_at.append(tuple(float(v) for v in P[g]))
            newly.append(g)
    lay = ev.layout
    new_ivs: list[ContactInterval] = []
    fresh = 0
    for i in range(len(lay.cable)):
        if ev.replaced[i]:
            continue
        gap = ev.gap[i]
        mask = gap < con_tol
        for e, k in ((0, 0), (1, -1)):
            if not lay.is_fixed[i, e]:
                mask[k] = False  # a free gripper end is placed by GrpTol, not by ConTol
        m = len(gap)
        for k0, k1 in _runs(mask):
            at_a = k0 == 0 and lay.is_fixed[i, 0] and not np.isnan(lay.fixed[i, 0, 0])
            at_b = k1 == m - 1 and lay.is_fixed[i, 1] and not np.isnan(lay.fixed[i, 1, 0])
            s0, p0 = _run_end(ev, i, k0, -1, con_tol, surface, at_a, 0)
            s1, p1 = _run_end(ev, i, k1, +1, con_tol, surface, at_b, 1)
            if s1 - s0 < END_TOL and not (at_a or at_b):
                continue
            touches_front = at_a or at_b or (k0 == 0 and lay.is_fixed[i, 0]) or (
                k1 == m - 1 and lay.is_fixed[i, 1])
            if not touches_front:
                fresh += 1
            new_ivs.append(ContactInterval(int(lay.cable[i]), s0, s1, p0, p1))
    intervals = _merge(list(state.intervals) + new_ivs)
    frozen = dict(state.frozen_lengths)
    for iv in intervals:
        c = model.cables[iv.cable]
        if c.kind == "diagonal" and iv.cable not in frozen:
            frozen[iv.cable] = _cable_length(model, state, ev, iv.cable)
    new_state = ContactState(placed=tuple(placed), placed_at=tuple(placed_at),  # type: ignore[arg-type]
                             intervals=tuple(intervals),
                             frozen_lengths=tuple(sorted(frozen.items())))
    return CommitResult(state=new_state, newly_placed=tuple(newly), new_intervals=fresh,
                        segments=contact_segments(model, new_state, ev, patch))


def _run_end(ev: PlyEvaluation, span: int, k: int, direction: int, con_tol: float, surface,
             at_fixed_end: bool, end: int) -> tuple[float, tuple[float, float, float]]:
    """Fabric coordinate and mold point of one end of a contact run, refined to where the
    gap crosses ConTol between samples; at a fixed end, the end itself (exact fabric)."""
    lay = ev.layout
    if at_fixed_end:
        p = lay.fixed[span, end]
        return float(ev.s[span, 0 if end == 0 else -1]), tuple(float(v) for v in p)  # type: ignore[return-value]
    gap, s, pts = ev.gap[span], ev.s[span], ev.points[span]
    j = k + direction
    if 0 <= j < len(gap) and gap[j] != gap[k]:
        f = float(np.clip((con_tol - gap[k]) / (gap[j] - gap[k]), 0.0, 1.0))
    else:
        f = 0.0
        j = k
    sv = s[k] + f * (s[j] - s[k])
    xy = pts[k, :2] + f * (pts[j, :2] - pts[k, :2])
    p = surface.point(xy[None])[0]
    return float(sv), (float(p[0]), float(p[1]), float(p[2]))


def _merge(intervals: list[ContactInterval]) -> list[ContactInterval]:
    """Union of overlapping or touching intervals on each cable, sorted."""
    out: list[ContactInterval] = []
    for cable in sorted({iv.cable for iv in intervals}):
        ivs = sorted((iv for iv in intervals if iv.cable == cable), key=lambda iv: iv.s0)
        cur = ivs[0]
        for iv in ivs[1:]:
            if iv.s0 <= cur.s1 + END_TOL:
                if iv.s1 > cur.s1:
                    cur = ContactInterval(cable, cur.s0, iv.s1, cur.p0, iv.p1)
            else:
                out.append(cur)
                cur = iv
        out.append(cur)
    return out


def contact_segments(model: PlyModel, state: ContactState, ev: PlyEvaluation | None = None,
                     patch: SeedPatch | Sequence[SeedPatch] | None = None,
                     crossover_radius: float = 0.0, join_fabric: float = END_TOL
                     ) -> tuple[Segment, ...]:
    """Connected contact segments of a state.

    Intervals and placed grippers are nodes; an interval reaching a cable end joins the
    placed gripper there, and intervals holding the midpoints of both diagonals of a cell
    join at the crossover; with a ``patch`` (or several), the intervals of the patch join
    its gripper (placed or not; see ``SeedPatch``). With ``crossover_radius`` [m of
    fabric] > 0, where one diagonal of a cell lies on the mold through its midpoint (the
    cell's crossover, a point of the fabric both diagonals share), an interval of the other
    diagonal ending within that distance of its own midpoint joins it: the fabric around
    a laid crossover is one patch, whichever diagonal cable touches there first.

    ``join_fabric`` [m of fabric]: an interval ending that close to the gripper at its
    cable's end joins that gripper, placed or not, and so every other interval ending
    that close to it. The drape passes ConTol: fabric that short between two points on
    the mold cannot stand farther than ConTol from it, so it is in contact by the paper's
    own tolerance. Without it, the 2D drape counted as second segments an interval ending
    1.35 um (of fabric) before a placed gripper and two intervals 52 and 32 um either side
    of a free one, and stepped back for them until its recovery budget was spent.
    """
    ivs = list(state.intervals)
    n_iv = len(ivs)
    nodes = n_iv + model.grid.count
    parent = list(range(nodes))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(a: int, b: int) -> None:
        parent[find(a)] = find(b)

    lengths = {}
    for k, iv in enumerate(ivs):
        c = model.cables[iv.cable]
        L = state.frozen_length(iv.cable) or c.length
        lengths[k] = L
        # within END_TOL a placed gripper; with a wider join_fabric any gripper (and so
        # the other side's interval)
        reach = max(join_fabric, END_TOL)
        any_gripper = join_fabric > END_TOL
        if iv.s0 <= reach and (any_gripper or state.is_placed(c.a)):
            union(k, n_iv + c.a)
        if iv.s1 >= L - reach and (any_gripper or state.is_placed(c.b)):
            union(k, n_iv + c.b)
    patches = () if patch is None else (patch,) if isinstance(patch, SeedPatch) else patch
    for patch in patches:
        centre = np.asarray(patch.point[:2], dtype=float)
        for k, iv in enumerate(ivs):
            c = model.cables[iv.cable]
            if patch.gripper not in (c.a, c.b):
                continue
            near_end = iv.p0 if c.a == patch.gripper else iv.p1
            if np.linalg.norm(np.asarray(near_end[:2]) - centre) <= patch.radius:
                union(k, n_iv + patch.gripper)
    mids: dict[int, list[int]] = {}
    for k, iv in enumerate(ivs):
        c = model.cables[iv.cable]
        if c.kind == "diagonal" and iv.s0 - END_TOL <= 0.5 * lengths[k] <= iv.s1 + END_TOL:
            mids.setdefault(c.cell, []).append(k)
    for members in mids.values():
        for k in members[1:]:
            union(members[0], k)
    if crossover_radius > 0.0:
        for cell, members in mids.items():
            holders = {ivs[k].cable for k in members}
            for k, iv in enumerate(ivs):
                c = model.cables[iv.cable]
                if c.kind != "diagonal" or c.cell != cell or iv.cable in holders:
                    continue
                mid = 0.5 * lengths[k]
                if min(abs(iv.s0 - mid), abs(iv.s1 - mid)) <= crossover_radius:
                    union(members[0], k)
    groups: dict[int, tuple[list[ContactInterval], list[int]]] = {}
    for k, iv in enumerate(ivs):
        groups.setdefault(find(k), ([], []))[0].append(iv)
    for g in state.placed:
        groups.setdefault(find(n_iv + g), ([], []))[1].append(g)
    return tuple(Segment(tuple(a), tuple(sorted(b))) for a, b in groups.values())
