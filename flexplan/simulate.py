"""``flexplan simulate``: the ply state for given gripper positions and contact, as JSON.

Gripper ids are ``g<i>_<j>``; cables are labelled by their two grippers
(``g1_1-g2_1`` for an edge, ``g1_1-g2_2`` for a diagonal). The contact state
round-trips: the ``contact_state`` of the output can be given back with ``--contact``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from flexplan.cable.advance import commit_contact
from flexplan.cable.contact import ContactInterval, ContactState
from flexplan.cable.ply_model import PlyEvaluation, PlyModel
from flexplan.errors import InputError
from flexplan.problem import Problem

#: Points written per cable in the output (the issue asks for at least 20).
OUTPUT_POINTS = 21
#: Largest accepted coordinate [m]: a draping cell is a few metres across; beyond this
#: the cable model's squares overflow long before the input could be meaningful.
MAX_COORDINATE = 100.0
#: Smallest horizontal span of a cable [m]: Eq. (1) is written over the span, so a
#: vertical chord has no solution; 1 mm is far below the 40 mm gripper diameter.
MIN_CABLE_SPAN = 1e-3
#: Edge neighbours may be this much (relative) farther apart than their fabric: round-off
#: of a plan's waypoints (constraint (c) keeps them within c_max,seg = 0.99 of it, Eq. 6).
STRETCH_TOL = 1e-3


def cable_labels(model: PlyModel) -> list[str]:
    """Label of every cable: its two gripper ids joined by ``-``."""
    ids = model.grid.ids
    return [f"{ids[c.a]}-{ids[c.b]}" for c in model.cables]


def state_to_json(model: PlyModel, state: ContactState) -> dict[str, Any]:
    """Contact state with gripper ids and cable labels."""
    ids, labels = model.grid.ids, cable_labels(model)
    return {
        "placed": {ids[g]: list(p) for g, p in zip(state.placed, state.placed_at, strict=True)},
        "intervals": [{"cable": labels[iv.cable], "s_m": [iv.s0, iv.s1], "p0": list(iv.p0),
                       "p1": list(iv.p1)} for iv in state.intervals],
        "frozen_lengths_m": {labels[c]: v for c, v in state.frozen_lengths},
    }


def _point(value: Any, source: str, fld: str) -> tuple[float, float, float]:
    """A finite ``[x, y, z]`` [m] no farther than ``MAX_COORDINATE`` from the origin."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError("must be [x, y, z] in metres", file=source, field=fld) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError("must be 3 finite numbers [x, y, z] in metres", file=source,
                         field=fld)
    if np.any(np.abs(arr) > MAX_COORDINATE):
        raise InputError(f"coordinates must lie within +-{MAX_COORDINATE:g} m, got "
                         f"{arr.tolist()}", file=source, field=fld)
    return float(arr[0]), float(arr[1]), float(arr[2])


def _number(value: Any, source: str, fld: str, low: float = 0.0) -> float:
    """A finite number >= ``low``."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not (
            math.isfinite(value) and value >= low):
        raise InputError(f"must be a finite number >= {low:g}, got {value!r}", file=source,
                         field=fld)
    return float(value)


def _mapping(value: Any, source: str, fld: str | None, keys: set[str] | None = None
             ) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise InputError("must be a JSON object", file=source, field=fld)
    unknown = sorted(set(value) - keys) if keys is not None else []
    if unknown:
        raise InputError("unknown key", file=source,
                         field=f"{fld}.{unknown[0]}" if fld else unknown[0])
    return value


def _label(value: Any, known: list[str], source: str, fld: str, what: str) -> int:
    if value not in known:
        raise InputError(f"unknown {what} {value!r}", file=source, field=fld)
    return known.index(value)


def state_from_json(model: PlyModel, doc: Any, source: str) -> ContactState:
    """Inverse of ``state_to_json``; errors name ``source`` and the field."""
    ids, labels = model.grid.ids, cable_labels(model)
    doc = _mapping(doc, source, None, {"placed", "intervals", "frozen_lengths_m"})
    placed = _mapping(doc.get("placed", {}), source, "placed")
    pg = [_label(k, ids, source, f"placed.{k}", "gripper") for k in placed]
    pa = [_point(v, source, f"placed.{k}") for k, v in placed.items()]
    raw = doc.get("intervals", [])
    if not isinstance(raw, list):
        raise InputError("must be a JSON list", file=source, field="intervals")
    ivs = []
    for n, iv in enumerate(raw):
        f = f"intervals[{n}]"
        iv = _mapping(iv, source, f, {"cable", "s_m", "p0", "p1", "extent_m"})
        if not isinstance(iv.get("s_m"), list) or len(iv["s_m"]) != 2:
            raise InputError("must be [s0, s1] in metres", file=source, field=f"{f}.s_m")
        s0 = _number(iv["s_m"][0], source, f"{f}.s_m[0]")
        s1 = _number(iv["s_m"][1], source, f"{f}.s_m[1]", low=s0)
        ivs.append(ContactInterval(_label(iv.get("cable"), labels, source, f"{f}.cable",
                                          "cable"), s0, s1,
                                   _point(iv.get("p0"), source, f"{f}.p0"),
                                   _point(iv.get("p1"), source, f"{f}.p1")))
    frozen_doc = _mapping(doc.get("frozen_lengths_m", {}), source, "frozen_lengths_m")
    frozen = [(_label(k, labels, source, f"frozen_lengths_m.{k}", "cable"),
               _number(v, source, f"frozen_lengths_m.{k}", low=MIN_CABLE_SPAN))
              for k, v in frozen_doc.items()]
    return ContactState(placed=tuple(pg), placed_at=tuple(pa),
                        intervals=tuple(ivs), frozen_lengths=tuple(sorted(frozen)))


def positions_from_json(model: PlyModel, doc: Any, source: str, is_2d: bool, *,
                        check_stretch: bool = True) -> np.ndarray:
    """Gripper positions ``(N, 3)`` [m] from ``{id: [x, y, z]}``; with ``check_stretch``
    no edge cable's chord may exceed its fabric by more than ``STRETCH_TOL``."""
    if not isinstance(doc, dict):
        raise InputError("must be a JSON object {gripper id: [x, y, z]}", file=source)
    ids = model.grid.ids
    missing = [g for g in ids if g not in doc]
    if missing:
        raise InputError(f"missing gripper(s) {', '.join(missing)}", file=source,
                         field=missing[0])
    extra = [k for k in doc if k not in ids]
    if extra:
        raise InputError(f"unknown gripper id(s) {', '.join(map(str, extra))}", file=source,
                         field=str(extra[0]))
    P = np.array([_point(doc[g], source, g) for g in ids], dtype=float)
    if is_2d and np.any(P[:, 1] != 0.0):
        raise InputError("a 2D problem lies in the plane y = 0", file=source,
                         field=ids[int(np.argmax(P[:, 1] != 0.0))])
    for c in model.cables:
        if np.hypot(*(P[c.b, :2] - P[c.a, :2])) < MIN_CABLE_SPAN:
            raise InputError(f"grippers {ids[c.a]} and {ids[c.b]} are less than "
                             f"{MIN_CABLE_SPAN * 1e3:g} mm apart in plan view: the cable "
                             "model (Eq. 1) needs a horizontal span", file=source,
                             field=ids[c.b])
        chord = float(np.linalg.norm(P[c.b] - P[c.a]))
        if check_stretch and c.kind == "edge" and chord > c.length * (1 + STRETCH_TOL):
            raise InputError(f"grippers {ids[c.a]} and {ids[c.b]} are {chord * 1e3:.2f} mm "
                             f"apart, more than the {c.length * 1e3:.2f} mm of fabric between "
                             "them (woven prepreg does not stretch)", file=source,
                             field=ids[c.b])
    return P


def _resample(points: np.ndarray, n: int) -> np.ndarray:
    idx = np.linspace(0, len(points) - 1, n)
    return np.array([[np.interp(i, np.arange(len(points)), points[:, k]) for k in range(3)]
                     for i in idx])


def evaluation_document(model: PlyModel, state: ContactState, ev: PlyEvaluation,
                        con_tol: float, grp_tol: float) -> dict[str, Any]:
    """The ply state as JSON: cables, contact report, reactions, crossovers."""
    ids, labels = model.grid.ids, cable_labels(model)
    lay = ev.layout
    cables = []
    front_label = {}
    for n, f in enumerate(ev.fronts):
        front_label[(f.span, f.end)] = f"front{n + 1}"
    for i in range(len(lay.cable)):
        if ev.replaced[i]:
            continue
        c = model.cables[lay.cable[i]]
        ends = []
        for e in (0, 1):
            g = lay.grip[i, e]
            if g >= 0:
                ends.append(ids[g])
            elif (i, e) in front_label:
                ends.append(front_label[(i, e)])
            else:
                ends.append("crossover")
        cables.append({"kind": c.kind, "cable": labels[lay.cable[i]], "ends": ends,
                       "H": float(ev.H[i]) if not ev.taut[i] else None, "taut": bool(ev.taut[i]),
                       "fabric_m": float(ev.fabric[i]),
                       "s_m": [float(ev.s[i, 0]), float(ev.s[i, -1])],
                       "points": _resample(ev.points[i], OUTPUT_POINTS).tolist()})
    commit = commit_contact(model, state, ev, con_tol=con_tol, grp_tol=grp_tol)
    segments = [{"grippers": [ids[g] for g in seg.grippers],
                 "intervals": [{"cable": labels[iv.cable], "s_m": [iv.s0, iv.s1],
                                "p0": list(iv.p0), "p1": list(iv.p1),
                                "extent_m": float(iv.s1 - iv.s0)} for iv in seg.intervals],
                 "bounds_m": seg.bounds().tolist()} for seg in commit.segments]
    reactions = ev.reactions(model.grid.count)
    return {
        "cables": cables,
        "contact": {
            "segments": len(segments),
            "segment_details": segments,
            "fronts": [{"label": front_label[(f.span, f.end)], "point": f.point.tolist(),
                        "angle_deg": math.degrees(f.angle)} for f in ev.fronts],
            "penetration_sum_m": ev.penetration,
            "max_penetration_m": ev.max_penetration,
            "placed": [ids[g] for g in sorted(commit.state.placed)],
            "next_state": state_to_json(model, commit.state),
        },
        "reactions_N": {ids[g]: reactions[g].tolist() for g in range(model.grid.count)},
        "tilt_deg": {ids[g]: math.degrees(math.atan(float(np.linalg.norm(ev.tilt[g]))))
                     for g in range(model.grid.count)},
        "crossover_gap_m": [None if not np.isfinite(v) else float(v) for v in ev.crossover_gap],
        "max_gap_m": ev.max_gap,
        "contact_state": state_to_json(model, state),
    }


def simulate(problem: Problem, positions: Any, contact: Any | None, *,
             positions_source: str = "grippers", contact_source: str = "contact",
             check_stretch: bool = True) -> dict[str, Any]:
    """Evaluate the cable model for JSON gripper positions and an optional contact state.
    ``check_stretch=False`` (a plan's own waypoints, redrawn) accepts edge cables whose
    grippers are farther apart than their fabric: the planner's laid ply may be (README,
    Example 1's last millimetres), and a figure of such a plan must still be drawn."""
    model = PlyModel(problem.ply, problem.surface)
    P = positions_from_json(model, positions, positions_source, problem.surface.dim == 2,
                            check_stretch=check_stretch)
    state = state_from_json(model, contact, contact_source) if contact is not None else (
        ContactState())
    try:
        ev = model.evaluate(P, state)
    except InputError as exc:
        if exc.file is not None:
            raise
        raise InputError(f"the cable model cannot hang the ply from these positions ({exc})",
                         file=positions_source) from None
    s = problem.settings
    return evaluation_document(model, state, ev, s.con_tol, s.grp_tol)
