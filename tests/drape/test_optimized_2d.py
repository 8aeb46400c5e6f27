"""The optimized drape of the paper's 2D example (Krogh et al. 2019, Sec. 5.1, Fig. 15,
Table 3): "only one contact segment exists throughout the draping and the grippers are
within half a millimeter of their respective target points", in 24 iterations.

flexplan reaches one contact segment throughout and every gripper within the paper's
0.5 mm, with the final approach (``DrapeSettings.approach_radius``: a gripper near its
target goes down the mold normal through it, no lower than constraint (a) allows); this
test holds that line and prints the figures. The drape is sensitive to round-off: a change
anywhere in the model or the optimizer can move these figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape
from flexplan.timing import parametrize, polyline_traversal_time, verify_stream
from tests.drape.test_waypoint_constraints import check

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_fig15_one_contact_segment_and_grippers_on_target(capsys):
    problem = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    plan = plan_drape(problem)
    q = plan.quality
    err = np.linalg.norm(plan.waypoints[-1].positions - plan.targets, axis=1)
    with capsys.disabled():
        print(f"\nFig. 15 (optimized 2D): status {plan.status}, {q.iterations} iterations "
              f"(paper 24), target errors {np.round(err * 1e3, 2).tolist()} mm (paper "
              f"< 0.5 mm), max contact segments {q.max_contact_segments}, "
              f"{len(plan.events)} recovery events, {plan.evaluations} cable evaluations, "
              f"{plan.wall_time:.1f} s")
    assert plan.status == "ok"
    assert q.max_contact_segments == 1
    assert np.all(err <= 0.5e-3)
    assert len(plan.waypoints[-1].placed) == 3
    assert check(plan, problem) == []
    # issue 5's trajectory-quality goal on this drape: blended within 1.5x of the
    # time-optimal v/a-limited exact traversal of the polyline (measured 1.36; straight
    # mode 1.61: it rests at every waypoint with the jerk limit)
    wps, tol = plan.path(), problem.trajectory.deviation_tol
    stream = parametrize(wps, problem.limits, mode="blended", deviation_tol=tol,
                         surface=problem.surface)
    assert verify_stream(stream, wps, problem.limits, surface=problem.surface,
                         deviation_tol=tol).ok
    ratio = stream.drape_duration / polyline_traversal_time(wps, problem.limits)
    with capsys.disabled():
        print(f"blended drape {stream.drape_duration:.2f} s, {ratio:.2f}x the exact "
              "polyline traversal")
    assert ratio <= 1.5
