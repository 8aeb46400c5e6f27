"""Property-based tests of the input layer and the stand-alone stages (issue 9).

Random valid molds (low-degree polynomials with bounded curvature on random domains) and
plies (2..4 x 1..3 grippers, 0.05-0.2 m pitch, random origin, placement and drape angle)
go through ``check``, ``targets`` and ``simulate``. Each run must end with a documented
result (exit 0, or exit 2 with one line ``flexplan: error: ...``; never 1 or a
traceback), and on success the outputs keep their invariants: fibre lengths of the net,
nodes and targets on the mold, finite numbers, cables that end at their ends and whose
drawn length matches their fabric (except the re-hung halves of a lower diagonal, a known
model issue: see ``test_rehung_half_diagonal_keeps_its_length``).

Two mutation fuzzers break one field of a shipped kit or of a real contact state at a
time (wrong types, NaN, inf, huge, zero, negative, deleted, unknown keys): ``check`` and
``simulate --contact`` must still end with exit 0 or a one-line exit 2.

The default profile is seeded (``derandomize=True``) and small; ``-m slow`` runs bigger
ones (about 2.5 min).
"""

from __future__ import annotations

import copy
import functools
import itertools
import json
import math
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, event, given, note, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from typer.testing import CliRunner

from flexplan.cli import app

#: Exit codes a run may end with on valid-looking input: ok or invalid input.
DOCUMENTED = {0, 2}
#: Net fibre edges keep their fabric length to this relative tolerance (the fishnet
#: solves each node to 1e-10 m, DESIGN.md §4).
EDGE_RTOL = 1e-6
#: Net nodes and targets lie on the mold to this [m].
ON_MOLD_TOL = 1e-9
#: A cable drawn with 21 points is at most its fabric long, and not shorter than this
#: fraction of it (a polyline through points of the curve is shorter than the curve).
ARC_MIN_FRACTION = 0.95

FAST = settings(max_examples=30, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=400, derandomize=True, deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow])

#: Monomials and the bound of their coefficients [m^(1-degree)]: slopes about 0.5 and
#: curvatures of a few 1/m over domains of about 1 m (the paper's molds: radii down to
#: 144 mm, i.e. 7 1/m).
MONOMIALS = {"x": (1, 0, 0.5), "y": (0, 1, 0.5), "x^2": (2, 0, 1.5), "x*y": (1, 1, 1.0),
             "y^2": (0, 2, 1.5), "x^3": (3, 0, 0.4), "x^2*y": (2, 1, 0.4),
             "x*y^2": (1, 2, 0.4), "y^3": (0, 3, 0.4)}


@dataclass(frozen=True)
class Case:
    """One random kit: the mold and ply documents and the random simulate inputs."""

    mold: dict[str, Any]
    ply: dict[str, Any]
    terms: dict[tuple[int, int], float]
    shrink: float  #: contraction of the grippers towards their centroid [-]
    lift: float  #: common height of the grippers above their targets [m]
    jitter: list[list[float]]  #: per-gripper offsets in [-1, 1]^3, scaled in the test

    @property
    def is_2d(self) -> bool:
        return self.ply["grippers"]["ny"] == 1

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The mold polynomial, evaluated independently of flexplan [m]."""
        return sum(c * x**p * y**q for (p, q), c in self.terms.items())

    def slope_x(self, x: float) -> float:
        return sum(c * p * x ** (p - 1) for (p, q), c in self.terms.items() if p > 0 and q == 0)


def _unit(draw: st.DrawFn) -> float:
    return draw(st.floats(0.0, 1.0, allow_nan=False))


@st.composite
def cases(draw: st.DrawFn) -> Case:
    nx = draw(st.integers(2, 4))
    ny = draw(st.integers(1, 3))
    is_2d = ny == 1
    pitch_x = round(draw(st.floats(0.05, 0.2)), 4)
    pitch_y = round(draw(st.floats(0.05, 0.2)), 4)
    margin = round(draw(st.floats(0.0, 0.05)), 4)
    size_x = round((nx - 1) * pitch_x + 2 * margin, 6)
    size_y = 0.0 if is_2d else round((ny - 1) * pitch_y + 2 * margin, 6)
    # domain: from a bit smaller than the ply's diagonal (any drape angle) to a few times it
    diag = math.hypot(size_x, size_y)
    x0 = round(draw(st.floats(-0.3, 0.3)), 3)
    lx = round(diag * draw(st.floats(0.9, 2.5)), 3)
    y0 = round(draw(st.floats(-0.3, 0.3)), 3)
    ly = round(diag * draw(st.floats(0.9, 2.5)), 3)
    terms: dict[tuple[int, int], float] = {(0, 0): round(draw(st.floats(-0.2, 0.5)), 4)}
    names = {"1": terms[(0, 0)]}
    for name, (p, q, bound) in MONOMIALS.items():
        if is_2d and q > 0:
            continue
        if draw(st.booleans()):
            c = round(draw(st.floats(-bound, bound)), 4)
            terms[(p, q)] = terms.get((p, q), 0.0) + c
            names[name] = c
    domain: dict[str, Any] = {"x": [x0, round(x0 + lx, 3)]}
    if not is_2d:
        domain["y"] = [y0, round(y0 + ly, 3)]
    mold = {"name": "random-mold", "surface": {"kind": "polynomial", "terms": names,
                                               "domain": domain}}
    span = ((nx - 1) * pitch_x, (ny - 1) * pitch_y)
    if draw(st.booleans()):
        origin: Any = "centre"
    else:
        origin = [round(-margin + size_x * _unit(draw), 6),
                  0.0 if is_2d else round(-margin + size_y * _unit(draw), 6)]
        origin = [min(max(origin[0], -margin), span[0] + margin),
                  min(max(origin[1], -margin), span[1] + margin) if not is_2d else 0.0]
    angle = draw(st.sampled_from([0.0, 180.0])) if is_2d else round(
        draw(st.floats(-180.0, 180.0)), 2)
    # where the origin lands: so that the ply's centre falls near the domain's centre
    o = np.array([span[0] / 2, span[1] / 2]) if origin == "centre" else np.array(origin)
    rel = o - np.array([span[0] / 2, span[1] / 2])
    c, s = math.cos(math.radians(angle)), math.sin(math.radians(angle))
    slack = np.array([max(lx - diag, 0.0), max(ly - diag, 0.0)]) / 2
    at_xy = (np.array([x0 + lx / 2, y0 + ly / 2]) + [c * rel[0] - s * rel[1],
                                                      s * rel[0] + c * rel[1]]
             + slack * [draw(st.floats(-0.8, 0.8)), draw(st.floats(-0.8, 0.8))])
    at = [round(min(max(float(at_xy[0]), x0), x0 + lx), 4),
          0.0 if is_2d else round(min(max(float(at_xy[1]), y0), y0 + ly), 4)]
    grippers: dict[str, Any] = {"nx": nx, "ny": ny, "pitch_x": pitch_x}
    if not is_2d:
        grippers["pitch_y"] = pitch_y
    grippers["max_tilt_deg"] = 60.0
    ply = {
        "name": "random-ply",
        "dimensions": {"size_x": size_x, "size_y": size_y},
        "material": {"EI": float(f"{10 ** draw(st.floats(-5, -3.3)):.3g}"),
                     "mg": round(draw(st.floats(2.0, 20.0)), 2)},
        "grippers": grippers,
        "targets": {"method": "kinematic", "origin": origin, "at": at,
                    "drape_angle_deg": angle, "step": draw(st.sampled_from([0.005, 0.01]))},
    }
    n = nx * ny
    jitter = [[_unit(draw) * 2 - 1 for _ in range(3)] for _ in range(n)]
    return Case(mold=mold, ply=ply, terms=terms, shrink=draw(st.floats(0.85, 0.96)),
                lift=draw(st.floats(0.01, 0.08)), jitter=jitter)


# --------------------------------------------------------------------------- running


@contextmanager
def kit_files(case: Case) -> Iterator[Path]:
    with tempfile.TemporaryDirectory(prefix="flexplan-prop-") as tmp:
        d = Path(tmp)
        (d / "mold.yaml").write_text(yaml.safe_dump(case.mold, sort_keys=False))
        (d / "ply.yaml").write_text(yaml.safe_dump(case.ply, sort_keys=False))
        note(f"mold: {case.mold}")
        note(f"ply: {case.ply}")
        yield d


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(app, list(args))
    exc = result.exception
    assert exc is None or isinstance(exc, SystemExit), f"exception escaped: {exc!r}"
    return result.exit_code, result.stdout, result.stderr


def assert_documented(code: int, out: str, err: str, files: list[str]) -> None:
    """Exit 0, or exit 2 with exactly one line naming one of ``files``; never a traceback."""
    assert "Traceback" not in out + err
    assert code in DOCUMENTED, f"exit {code}: {err}"
    if code != 0:
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("flexplan: error: "), err
        assert any(f in lines[0] for f in files), lines[0]
        for tag in ("constrained-", "literal[", "function-", "list[", "Value error"):
            assert tag not in lines[0], lines[0]
        assert out == ""
        parts = lines[0].split(": ", 4)
        words = " ".join(w for w in parts[-1].split()[:5] if not any(c.isdigit() for c in w))
        event(f"exit 2: {Path(parts[2]).name}: {parts[3] if len(parts) > 4 else ''}: {words}")
    else:
        event("exit 0")


def _reject_constants(token: str) -> float:
    raise AssertionError(f"non-finite number {token} in JSON output")


def load_json(text: str) -> Any:
    return json.loads(text, parse_constant=_reject_constants)


def walk_numbers(doc: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """Every leaf of a JSON document with its path."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from walk_numbers(v, f"{path}.{k}")
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            yield from walk_numbers(v, f"{path}[{k}]")
    else:
        yield path, doc


# --------------------------------------------------------------------------- invariants


def check_targets_doc(case: Case, doc: dict[str, Any]) -> None:
    for path, v in walk_numbers(doc):
        if isinstance(v, float):
            assert math.isfinite(v), path
        assert v is not None, f"{path} is null"
    g = case.ply["grippers"]
    pts = np.array([doc["targets"][f"g{i}_{j}"] for j in range(1, g["ny"] + 1)
                    for i in range(1, g["nx"] + 1)])
    dom = case.mold["surface"]["domain"]
    assert np.all(pts[:, 0] >= dom["x"][0] - 1e-9) and np.all(pts[:, 0] <= dom["x"][1] + 1e-9)
    if case.is_2d:
        assert np.all(pts[:, 1] == 0.0)
    else:
        assert np.all(pts[:, 1] >= dom["y"][0] - 1e-9)
        assert np.all(pts[:, 1] <= dom["y"][1] + 1e-9)
    np.testing.assert_allclose(pts[:, 2], case.height(pts[:, 0], pts[:, 1]), rtol=0,
                               atol=ON_MOLD_TOL)
    assert all(-90.0 < a < 90.0 for a in doc["cell_shear_deg"].values())
    net = doc["net"]
    u, v = np.array(net["u"]), np.array(net["v"])
    nodes = np.array(net["nodes"], dtype=float)
    assert nodes.shape == (len(u), len(v), 3)
    np.testing.assert_allclose(nodes[..., 2], case.height(nodes[..., 0], nodes[..., 1]),
                               rtol=0, atol=ON_MOLD_TOL)
    check_fibre_lengths(case, u, v, nodes)
    # every target is the net node at its gripper's fabric coordinates
    pitch_y = g.get("pitch_y", g["pitch_x"])
    for k, (i, j) in enumerate((i, j) for j in range(g["ny"]) for i in range(g["nx"])):
        iu = int(np.argmin(np.abs(u - i * g["pitch_x"])))
        jv = int(np.argmin(np.abs(v - j * pitch_y)))
        assert abs(u[iu] - i * g["pitch_x"]) < 1e-9 and abs(v[jv] - j * pitch_y) < 1e-9
        np.testing.assert_allclose(pts[k], nodes[iu, jv], rtol=0, atol=1e-12)


def check_fibre_lengths(case: Case, u: np.ndarray, v: np.ndarray, nodes: np.ndarray) -> None:
    """Fibre edges keep their fabric length: chords in 3D, the mold arc in 2D."""
    du = np.diff(u)
    if case.is_2d:
        x = nodes[:, 0, 0]
        arcs = np.array([quad(lambda s: math.hypot(1.0, case.slope_x(s)), a, b,
                              epsabs=1e-13, epsrel=1e-12)[0] for a, b in itertools.pairwise(x)])
        np.testing.assert_allclose(np.abs(arcs), du, rtol=EDGE_RTOL)
        return
    lu = np.linalg.norm(np.diff(nodes, axis=0), axis=-1)
    lv = np.linalg.norm(np.diff(nodes, axis=1), axis=-1)
    np.testing.assert_allclose(lu, np.broadcast_to(du[:, None], lu.shape), rtol=EDGE_RTOL)
    np.testing.assert_allclose(lv, np.broadcast_to(np.diff(v)[None, :], lv.shape),
                               rtol=EDGE_RTOL)


def gripper_positions(case: Case, targets: dict[str, list[float]]) -> dict[str, list[float]]:
    """Targets drawn towards their centroid, lifted, and jittered by up to 1 % of the pitch.

    A target chord is at most its fabric (the fabric follows the mold), so the shrink
    (<= 0.96) and the jitter (<= 2 sqrt(3) % of the pitch) keep every edge slack.
    """
    ids = list(targets)
    pts = np.array([targets[g] for g in ids])
    centre = pts.mean(axis=0)
    g = case.ply["grippers"]
    jitter = 0.01 * min(g["pitch_x"], g.get("pitch_y", g["pitch_x"]))
    out = {}
    for k, gid in enumerate(ids):
        q = centre + case.shrink * (pts[k] - centre) + [0.0, 0.0, case.lift]
        q += jitter * np.array(case.jitter[k])
        if case.is_2d:
            q[1] = 0.0
        out[gid] = [float(c) for c in q]
    return out


#: Fields of the simulate document that may be null: the tension of a taut (straight)
#: cable has no value, and a cell whose diagonals do not cross has no crossover gap.
NULLABLE = ("H", "crossover_gap_m")


def check_simulate_doc(doc: dict[str, Any], pos: dict[str, list[float]], *,
                       strict_half_diagonals: bool = False) -> None:
    for path, v in walk_numbers(doc):
        if isinstance(v, float):
            assert math.isfinite(v), path
        if v is None:
            assert any(f".{n}" in path for n in NULLABLE), f"{path} is null"
    fronts = {f["label"]: f["point"] for f in doc["contact"]["fronts"]}
    crossings: dict[str, list[list[float]]] = {}
    for c in doc["cables"]:
        pts = np.array(c["points"], dtype=float)
        assert pts.shape == (21, 3)
        if c["H"] is None:
            assert c["taut"]
        for end, p in zip(c["ends"], (pts[0], pts[-1]), strict=True):
            if end in pos:
                np.testing.assert_allclose(p, pos[end], rtol=0, atol=1e-9)
            elif end in fronts:
                np.testing.assert_allclose(p, fronts[end], rtol=0, atol=1e-9)
            else:
                assert end == "crossover", end
                crossings.setdefault(c["cable"], []).append(p.tolist())
        drawn = float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))
        fabric = c["fabric_m"]
        assert drawn >= ARC_MIN_FRACTION * fabric, (c["cable"], c["ends"], drawn, fabric)
        if "crossover" in c["ends"] and not strict_half_diagonals:
            # see test_rehung_half_diagonal_keeps_its_length: known to stretch
            if drawn > fabric * (1 + 1e-9):
                event("re-hung half diagonal longer than its fabric")
            continue
        assert drawn <= fabric * (1 + 1e-9) + 1e-12, (c["cable"], c["ends"], drawn, fabric)
    for cable, ends in crossings.items():  # the two halves of a re-hung diagonal meet
        assert len(ends) == 2, cable
        np.testing.assert_allclose(ends[0], ends[1], rtol=0, atol=1e-9)


# --------------------------------------------------------------------------- the property


def check_case(case: Case) -> None:
    with kit_files(case) as d:
        mold, ply = str(d / "mold.yaml"), str(d / "ply.yaml")
        files = ["mold.yaml", "ply.yaml"]
        code_t, out_t, err_t = run("targets", mold, "--ply", ply)
        assert_documented(code_t, out_t, err_t, files)
        code_c, out_c, err_c = run("check", mold, "--ply", ply)
        assert_documented(code_c, out_c, err_c, files)
        if code_t != 0:
            assert (code_c, err_c) == (code_t, err_t)  # check fails where targets does
            return
        if code_c == 0:
            assert out_c.splitlines()[-1] == "ok"
        doc = load_json(out_t)
        check_targets_doc(case, doc)
        pos = gripper_positions(case, doc["targets"])
        (d / "pos.json").write_text(json.dumps(pos))
        note(f"positions: {pos}")
        code_s, out_s, err_s = run("simulate", mold, "--ply", ply, "--grippers",
                                   str(d / "pos.json"))
        assert_documented(code_s, out_s, err_s, [*files, "pos.json"])
        if code_s == 0:
            check_simulate_doc(load_json(out_s), pos)


@FAST
@given(cases())
def test_random_kits(case: Case) -> None:
    check_case(case)


@pytest.mark.deep
@SLOW
@given(cases())
def test_random_kits_many(case: Case) -> None:
    check_case(case)


# --------------------------------------------------------------------------- mutated files

ROOT = Path(__file__).resolve().parent.parent
#: Shipped kits whose files the mutation fuzzer breaks, one field at a time.
MUTATED_KITS = [("krogh2019-3d", "krogh2019-ex1"), ("krogh2019-2d", "krogh2019-2d"),
                ("flat-parallelogram", "krogh2019-validation"), ("saddle", "saddle-3x2")]
#: Values a broken field may take: wrong types, NaN and inf, huge, zero and negative.
JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-10**12, 10**12),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([0, -1, 0.0, -1e-9, 1e300]),
    st.text(max_size=6), st.sampled_from(["x^", "2x", "z^2", "x*q", "g9_9", "centre", ""]),
    st.lists(st.floats(-1.0, 1.0), max_size=4), st.just({}), st.just({"extra": 1}))


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for k, v in enumerate(doc):
            out += _paths(v, (*prefix, k))
    return out


def _mutate(doc: Any, path: tuple[Any, ...], how: str, value: Any) -> None:
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    if how == "delete" and isinstance(parent, dict):
        del parent[last]
    elif how == "add" and isinstance(parent, dict):
        parent["unexpected_key"] = value
    else:
        parent[last] = value


def check_mutated_kit(kit: tuple[str, str], which: str, data: st.DataObject) -> None:
    """A shipped kit with one field replaced, deleted or added: exit 0 or 2, one line."""
    mold_doc = yaml.safe_load((ROOT / "molds" / f"{kit[0]}.yaml").read_text())
    ply_doc = yaml.safe_load((ROOT / "plies" / f"{kit[1]}.yaml").read_text())
    doc = mold_doc if which == "mold" else ply_doc
    path = data.draw(st.sampled_from(_paths(doc)), label="path")
    how = data.draw(st.sampled_from(["replace", "replace", "delete", "add"]), label="how")
    _mutate(doc, path, how, data.draw(JUNK, label="value"))
    with tempfile.TemporaryDirectory(prefix="flexplan-mut-") as tmp:
        d = Path(tmp)
        (d / "mold.yaml").write_text(yaml.safe_dump(mold_doc, sort_keys=False))
        (d / "ply.yaml").write_text(yaml.safe_dump(ply_doc, sort_keys=False))
        code, out, err = run("check", str(d / "mold.yaml"), "--ply", str(d / "ply.yaml"))
        assert_documented(code, out, err, ["mold.yaml", "ply.yaml"])


MUTATION_ARGS = {"kit": st.sampled_from(MUTATED_KITS), "which": st.sampled_from(["mold", "ply"]),
                 "data": st.data()}


@FAST
@given(**MUTATION_ARGS)
def test_mutated_shipped_files(kit: tuple[str, str], which: str, data: st.DataObject) -> None:
    check_mutated_kit(kit, which, data)


@pytest.mark.deep
@settings(SLOW, max_examples=2000)
@given(**MUTATION_ARGS)
def test_mutated_shipped_files_many(kit: tuple[str, str], which: str,
                                    data: st.DataObject) -> None:
    check_mutated_kit(kit, which, data)


@functools.cache
def _contact_kit() -> tuple[dict[str, list[float]], dict[str, Any]]:
    """Example 1 lowered onto its mold (g1_1 placed): positions and the next contact state."""
    mold, ply = str(ROOT / "molds" / "krogh2019-3d.yaml"), str(ROOT / "plies" /
                                                                "krogh2019-ex1.yaml")
    targets = load_json(run("targets", mold, "--ply", ply)[1])["targets"]
    pts = np.array(list(targets.values()))
    centre = pts.mean(axis=0)
    pos = {g: (centre + 0.97 * (q - centre) + [0.0, 0.0, 0.004]).tolist()
           for g, q in zip(targets, pts, strict=True)}
    pos["g1_1"] = [targets["g1_1"][0], targets["g1_1"][1], targets["g1_1"][2] + 1e-4]
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "pos.json").write_text(json.dumps(pos))
        code, out, err = run("simulate", mold, "--ply", ply, "--grippers",
                             str(Path(tmp) / "pos.json"))
    assert code == 0, err
    state = load_json(out)["contact"]["next_state"]
    assert state["placed"] and state["intervals"]
    return pos, state


@settings(FAST, max_examples=20)
@given(data=st.data())
def test_mutated_contact_state(data: st.DataObject) -> None:
    """A real contact state with one field broken: simulate --contact ends with 0 or 2."""
    pos, base = _contact_kit()
    state = copy.deepcopy(base)
    path = data.draw(st.sampled_from(_paths(state)), label="path")
    how = data.draw(st.sampled_from(["replace", "replace", "delete", "add"]), label="how")
    _mutate(state, path, how, data.draw(st.one_of(JUNK, st.floats(-0.5, 0.5)), label="value"))
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "pos.json").write_text(json.dumps(pos))
        (d / "state.json").write_text(json.dumps(state))
        code, out, err = run("simulate", str(ROOT / "molds" / "krogh2019-3d.yaml"), "--ply",
                             str(ROOT / "plies" / "krogh2019-ex1.yaml"), "--grippers",
                             str(d / "pos.json"), "--contact", str(d / "state.json"))
    assert_documented(code, out, err, ["state.json", "pos.json"])


@pytest.mark.xfail(reason="the Fig. 11 re-hang ties both halves of the lower diagonal to the "
                   "higher one's midpoint, which can lie farther than half the fabric from a "
                   "gripper: that half is drawn taut and longer than its fabric "
                   "(flexplan/cable/ply_model.py, _postprocess_diagonals)", strict=False)
def test_rehung_half_diagonal_keeps_its_length() -> None:
    """Paper Example 1 kit, grippers 40 mm above their targets, plan view drawn in by 1 %:
    the half cable from g1_1 to the crossover comes out taut and 1.7 % longer than its
    fabric (DESIGN.md §5: re-hang the lower diagonal as two half cables)."""
    root = Path(__file__).resolve().parent.parent
    mold, ply = str(root / "molds" / "krogh2019-3d.yaml"), str(root / "plies" /
                                                                "krogh2019-ex1.yaml")
    code, out, _ = run("targets", mold, "--ply", ply)
    assert code == 0
    targets = load_json(out)["targets"]
    pts = np.array(list(targets.values()))
    centre = pts.mean(axis=0)
    pos = {g: (centre + 0.99 * (p - centre) + [0.0, 0.0, 0.04]).tolist()
           for g, p in zip(targets, pts, strict=True)}
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "pos.json").write_text(json.dumps(pos))
        code, out, err = run("simulate", mold, "--ply", ply, "--grippers",
                             str(Path(tmp) / "pos.json"))
    assert code == 0, err
    check_simulate_doc(load_json(out), pos, strict_half_diagonals=True)
