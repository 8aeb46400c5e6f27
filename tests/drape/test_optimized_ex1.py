"""The optimized drape of the paper's 3D Example 1 (Krogh et al. 2019, Sec. 5.3, Fig. 17,
Table 4): a 2x2 grid, 150 mm cables, the seed gripper (1,1) starting 50 mm above its
target; the paper reports every gripper within 1.8 mm of its target after 56 iterations.

flexplan's default settings differ from Table 4 where ``DrapeSettings`` says "beyond the
paper" (c_min,seg, the drape-phase alignment, landing where the contact has reached a
gripper, the seed descent). The plan is planned once; the tests hold the paper's line,
check every waypoint with the independent checker and time-parametrize the plan into
verified streams, and print the figures. The drape is sensitive to round-off: a change
anywhere in the model or the optimizer can move them.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from flexplan.pipeline import time_parametrize
from tests.drape.test_waypoint_constraints import check

ROOT = Path(__file__).resolve().parents[2]
#: The paper's result (Table 4, Fig. 17): every gripper within 1.8 mm of its target [m].
PAPER_ERROR = 1.8e-3
#: ~3 min on a fast 2-core machine: with FLEXPLAN_DEEP=1 only (tests/conftest.py)
pytestmark = [pytest.mark.slow, pytest.mark.deep]


@pytest.fixture(scope="module")
def example_1():
    problem = load_problem(ROOT / "molds/krogh2019-3d.yaml", ROOT / "plies/krogh2019-ex1.yaml")
    # no wall-clock budget: on a loaded or slow machine the default one would end the plan
    # early, and what is tested here is the drape, not the machine
    problem = replace(problem, settings=replace(problem.settings, max_wall_time=1e5))
    return problem, plan_drape(problem)


def test_fig17_one_contact_segment_and_grippers_on_target(example_1, capsys):
    problem, plan = example_1
    q = plan.quality
    err = np.linalg.norm(plan.waypoints[-1].positions - plan.targets, axis=1)
    with capsys.disabled():
        print(f"\nFig. 17 (Example 1): status {plan.status}, {q.iterations} iterations "
              f"(paper 56), target errors {np.round(err * 1e3, 2).tolist()} mm (paper "
              f"< 1.8 mm), max contact segments {q.max_contact_segments}, bridging gap "
              f"{q.max_bridging_gap * 1e3:.2f} mm, {len(plan.events)} recovery events "
              f"{[(e.k, e.kind) for e in plan.events]}, {plan.evaluations} cable "
              f"evaluations, {plan.wall_time:.1f} s")
    assert plan.status == "ok", plan.reason
    assert q.max_contact_segments == 1
    assert max(w.contact_segments for w in plan.waypoints) == 1
    assert np.all(err <= PAPER_ERROR)
    assert len(plan.waypoints[-1].placed) == problem.ply.grid.count


def test_fig17_waypoints_satisfy_constraints(example_1):
    problem, plan = example_1
    assert check(plan, problem) == []


def test_fig17_plan_becomes_verified_streams(example_1):
    """The robot program of the 3D plan: time_parametrize runs the independent verifier
    and raises on any failure; every gripper ends on its final waypoint at rest."""
    problem, plan = example_1
    stream, doc = time_parametrize(problem, plan)
    final = plan.waypoints[-1].positions
    assert np.allclose(stream.position[-1], final, atol=1e-9)
    assert np.allclose(stream.velocity[-1], 0.0, atol=1e-9)
    assert doc["drape_duration_s"] >= doc["duration_lower_bound_s"] > 0.0
