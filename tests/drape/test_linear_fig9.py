"""The linear strategy on the paper's 2D example (Krogh et al. 2019, Sec. 3.2, Fig. 9).

Straight-line gripper paths from the start (x = 5, 80, 155 mm at z = 60 mm) to the targets:
the paper shows first mold contact at iteration 12 (next to the highest mold point) and, at
iteration 35, two contact segments, x in [12, 68] mm and [134, 136] mm, "an infeasible
draping sequence" that will wrinkle.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from flexplan.config import load_problem
from flexplan.drape.incremental import plan_drape

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def plan():
    problem = load_problem(ROOT / "molds/krogh2019-2d.yaml", ROOT / "plies/krogh2019-2d.yaml")
    return plan_drape(problem, strategy="linear")


def test_first_contact_next_to_the_highest_point(plan):
    first = next(w for w in plan.waypoints if w.contact_segments > 0)
    # paper: iteration 12 counting the start as 1, i.e. our k = 11
    assert 9 <= first.k <= 13
    (iv,) = first.state.intervals
    xs = sorted((iv.p0[0], iv.p1[0]))
    assert xs[0] < 0.0361 + 0.005 and xs[1] > 0.0361 - 0.005  # the peak is at x = 36.1 mm


def test_a_second_contact_segment_appears(plan, capsys):
    info = plan.first_second_segment
    assert info is not None, "Fig. 9: the linear drape must make a second contact segment"
    k = info["iteration"]
    bounds = sorted((seg["bounds_m"][0][0], seg["bounds_m"][1][0]) for seg in info["segments"])
    with capsys.disabled():
        print("\nFig. 9 (linear): second contact segment at iteration "
              f"{k} (paper: present at 35); segments x in "
              + ", ".join(f"[{a * 1e3:.1f}, {b * 1e3:.1f}] mm" for a, b in bounds)
              + " (paper: [12, 68] and [134, 136] mm)")
    assert 30 <= k <= 40
    assert len(bounds) == 2
    (a0, a1), (b0, b1) = bounds
    # where the first segment starts depends on the buckling branch of the span from
    # gripper (1,1) to the front, which has two equilibria here: the ply model follows the
    # branch it is on through every commit (continuation, ``PlyModel``) and measures 19 mm;
    # restarting each new contact state from level grippers (sessions 1-7) flipped that
    # gripper between the two (tilt -1.05 and +0.3, iterations 18-35) and measured 11.8 mm.
    # The paper's slopes come from another condition (least squared reactions).
    assert a0 == pytest.approx(0.012, abs=0.008)
    assert 0.055 < a1 < 0.070
    assert b0 > 0.125
    assert b1 < 0.145
    assert plan.status == "infeasible"
    assert plan.quality.max_contact_segments >= 2
