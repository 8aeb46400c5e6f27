"""Optimized drapes of shipped kits: the paper's Example 2 (Fig. 18, Table 4: every
gripper within 2 mm, one contact segment throughout, bridging at most 3 mm, all of which
status ``ok`` asserts with the default thresholds) and kits beyond the paper's (issue 4:
"at least two other shipped molds with a 3x2 and a 3x3 grid plan to status ok").

Each kit is planned once with its shipped settings and no wall-clock budget; the plan
must be ``ok`` (every gripper within ``max_target_error`` of its target, one contact
segment throughout, bridging and penetration within their thresholds) and must
time-parametrize into streams the independent verifier accepts; its waypoints are then
put to the independent check of constraints (a)-(d) and the move limit. About 10 min per
kit here: with FLEXPLAN_DEEP=1 only (tests/conftest.py).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from flexplan.pipeline import time_parametrize
from tests.drape.test_waypoint_constraints import check

ROOT = Path(__file__).resolve().parents[2]
pytestmark = [pytest.mark.slow, pytest.mark.deep]
KITS = [("gentle", "gentle-3x2"), ("krogh2019-3d", "krogh2019-ex2")]


@pytest.fixture(scope="module", params=KITS, ids=[p for _, p in KITS])
def planned(request):
    mold, ply = request.param
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, max_wall_time=1e5))
    return ply, problem, plan_drape(problem)


def test_kit_plans_ok(planned, capsys):
    ply, problem, plan = planned
    q = plan.quality
    err = np.linalg.norm(plan.waypoints[-1].positions - plan.targets, axis=1)
    with capsys.disabled():
        print(f"\n{ply}: status {plan.status}, {q.iterations} iterations, target errors "
              f"{np.round(err * 1e3, 2).tolist()} mm, max contact segments "
              f"{q.max_contact_segments}, bridging {q.max_bridging_gap * 1e3:.2f} mm, "
              f"penetration {q.max_penetration * 1e3:.2f} mm, {len(plan.events)} recovery "
              f"events, {plan.evaluations} evaluations, {plan.wall_time:.0f} s")
    assert plan.status == "ok", plan.reason
    assert len(plan.waypoints[-1].placed) == problem.ply.grid.count
    assert np.all(err <= plan.thresholds.max_target_error)
    assert q.max_contact_segments == 1
    _, doc = time_parametrize(problem, plan)
    assert doc["drape_duration_s"] >= doc["duration_lower_bound_s"] > 0.0


def start_violations(plan, problem) -> dict[str, float]:
    """What the start configuration itself violates: the checker on the start taken as
    its own successor (``{what: amount}``)."""
    w0 = plan.waypoints[0]
    return {what: amount for _, what, amount in
            check(SimpleNamespace(**{**vars(plan), "waypoints": [w0, w0]}), problem)}


def test_kit_waypoints_pass_the_independent_check(planned):
    """Every waypoint within (a)-(d) and the move limit, except where the start
    configuration itself violates a constraint: the move limit (Delta G per coordinate and
    iteration) lets a gripper climb out of such a violation only so fast, so the same
    violation, smaller than at the start, may remain for ceil(start / Delta G) waypoints.
    (Example 2's start, the paper's level grid with the seed gripper 50 mm above its
    target, puts (1,2) 9.0 mm below constraint (a); waypoint 1 is 1.9 mm below, 2 clear.)

    Session 5's plan of the gentle 3x2 kit missed the cone (b) by up to 0.79 mm and
    (c) by 0.08 mm at waypoints 31 and 36: an infeasible start (a contact commit, a
    gripper drawn out of L_tol) and an SLSQP point that traded one violation for another.
    With the elastic projection and the L_tol ball (``DrapeSettings.elastic_steps``,
    ``stay_near_target``) no waypoint violates anything."""
    _, problem, plan = planned
    at_start = start_violations(plan, problem)
    dg = problem.settings.move_limit
    unexplained = [(k, what, amount) for k, what, amount in check(plan, problem)
                   if not (what in at_start and amount < at_start[what]
                           and k <= math.ceil(at_start[what] / dg))]
    assert unexplained == []
