"""Settings of the incremental draping optimizer (paper Tables 2-4) and of plan quality.

Defaults are the paper's common settings (Table 2) with the 3D settings of Table 4, except
where a comment says "beyond the paper" (c_min,seg among them); the 2D settings of Table 3
are the preset ``paper-2d``. Lengths [m], angles [rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace


@dataclass(frozen=True)
class DrapeSettings:
    """Optimizer settings. Names follow the paper's symbols (Eqs. 3-6, Tables 2-4)."""

    # Table 2: common settings
    con_tol: float = 0.3e-3  #: ConTol, ply-mold contact tolerance [m]
    grp_tol: float = 0.35e-3  #: GrpTol, gripper contact tolerance [m]
    c_sat_mold: float = 50e-3  #: c_sat,mold, saturation of d_min,mold (Eq. 4) [m]
    c_max_seg: float = 0.99  #: c_max,seg (Eq. 6) [-]
    gamma: float = math.radians(35.0)  #: gamma, max inclination between edge neighbours [rad]
    # Table 4: 3D examples (Table 3 values in the paper-2d preset)
    L_tol: float = 20e-3  #: L_tol, constraints vanish this close to a target [m]
    move_limit: float = 5e-3  #: Delta G, move limit per iteration and coordinate [m]
    c_dist_mold: float = 0.25  #: c_dist,mold (Eq. 4) [-]
    c_min_seg: float = 0.96  #: c_min,seg (Eq. 5) [-]
    #: c_min,seg of the spans from a contact front to a gripper [-]; beyond the paper (it
    #: has one c_min,seg, 0.96): with 4 % slack such a span sags onto the mold ahead of its
    #: gripper and the front outruns the gripper until the ply is taut and the gripper
    #: wedged (Example 1); 1.5 % keeps the wave behind it. Between two grippers the paper's
    #: value stays: a band of 0.75 mm on every edge would lock a 3x2 grid into a mechanism
    c_min_front: float = 0.985
    beta: float = math.radians(35.0)  #: beta, opening of the target cone (Eq. 3b) [rad]
    c_diag_sag: float = 15e-3  #: c_diag,sag, diagonal crossover clearance [m]
    # objective weights (the paper does not print them; chosen so each term is O(1))
    w_penetration: float = 1.0e3  #: weight of Phi, the penetration sum [1/m]
    w_alignment: float = 1.0e2  #: weight of the 3D alignment term [1/m]
    w_shear: float = 1.0  #: weight of the pre-contact shear penalty [1/rad]
    w_diag_sag: float = 1.0e2  #: weight of the diagonal-sag penalty [1/m]
    #: weight of the gripper-target distance in the drape phase [1/m]; beyond the paper:
    #: without it a ply lying tangent at its fronts (angles ~0) gives the grippers no
    #: reason to descend, and the fronts creep under them until the fabric runs out
    w_target: float = 5.0
    #: the same weight for grippers within L_tol of their targets [1/m]: the final approach,
    #: where the paper's constraints vanish and nothing else pulls a gripper onto its target
    w_target_near: float = 5.0
    #: weight of the ply clearance penalty [1/m]: beyond the paper, constraint (a)'s rule
    #: (stay min(c_dist,mold d_con, c_sat,mold) above the mold) applied to every sample of
    #: the ply, not only to the grippers, as a penalty on the shortfall; it keeps sagging
    #: fabric away from the mold far from the fronts (a second contact segment otherwise)
    w_clearance: float = 1.0e3
    #: the clearance rule's saturation on the edge spans from a contact front (or placed
    #: gripper) to a free gripper [m], in place of c_sat,mold; beyond the paper: the rule's
    #: slope from the front (c_dist,mold) held such a span's middle above a 14 deg cone,
    #: steeper than the span can leave a front it is tangent to, so its gripper could
    #: neither descend nor let the front advance (3x2 grids: the seed's neighbours stayed
    #: taut at c_max,seg 49 mm up; with the cap the gentle 3x2 kit plans ok and Example 1
    #: takes 65 iterations instead of 74). c_sat,mold or None: as on every other span
    c_sat_front: float | None = 1e-3
    #: weight of compression in the ply's edge spans [1/N]; beyond the paper: prepreg
    #: in compression buckles (wrinkles), and the pinned sub-cable at a front buckles first
    w_compression: float = 0.0
    #: keep constraint (a) within L_tol of the target (the paper lets it vanish there);
    #: beyond the paper: without it a gripper lands before the contact front reaches it
    #: and the fabric between them bridges (a second contact segment)
    keep_height_near_target: bool = True
    #: final approach radius [m]; beyond the paper: a free gripper this close to its
    #: target leaves the optimization and goes onto the mold normal through the target and
    #: down it, at most Delta G per coordinate and iteration and never below what
    #: constraint (a) asks, so that it lands where the kinematic mapping put it (nothing
    #: in the paper's objective does this; 0 turns the rule off)
    approach_radius: float = 8e-3
    #: a gripper's final-approach move leads its free neighbours, as the seed's descent
    #: does: it is shortened only against spans to grippers that cannot follow (placed, on
    #: their own approach, or a contact front), and constraint (c) to its new position
    #: makes the free ones follow; beyond the paper: shortened against every span, the
    #: move waited for a free neighbour to slacken the span, which the clearance term,
    #: favouring taut spans, never did (Example 2: (2,2) held 6 mm from its target for
    #: 220 iterations by its taut span to (3,2)). False: shortened against every span
    approach_leads: bool = True
    #: 3D seed phase: the seed gripper moves on the straight line to its target (within
    #: ``approach_radius``, down the mold normal as the final approach does), at most
    #: Delta G per coordinate and iteration, instead of being a design variable, and the
    #: drape phase starts when it is placed; beyond the paper: where the
    #: mold rises away from the seed (Example 1) the sagging ply touches first and the
    #: seed-distance objective then wedges above the target (the others still align)
    seed_descent: bool = True
    #: plan-view radius of the seed patch [m] (``flexplan.cable.advance.SeedPatch``): contact
    #: on the seed gripper's own cables this close to the seed point is one segment with
    #: the seed; beyond the paper (its cable net does not connect such contacts); one
    #: gripper diameter by default; 0 turns it off
    seed_patch_radius: float = 40e-3
    #: fabric distance [m] from a cell's crossover within which contact on one diagonal
    #: joins the other diagonal lying on the mold through the crossover (one contact
    #: segment: ``flexplan.cable.advance.contact_segments``); beyond the paper: Example 2's
    #: diagonal (1,1)-(2,2) touched 15 mm short of the laid crossover of (2,1)-(1,2), a
    #: second segment of the cable net that is one patch of the fabric (three recovery
    #: events and a stalled plan without the rule). 0: off
    crossover_patch_radius: float = 30e-3
    #: weight of the 3D drape-phase alignment term [1/m]: the plan-view distance of each
    #: free gripper to the line from the contact front on each of its edge cables to its
    #: own target; beyond the paper (its alignment term stops at seed contact): an edge
    #: cable hangs in the vertical plane through its ends, so where the gripper strays
    #: sideways the fabric is laid off the line to the target (Example 1: 2-12 mm, and the
    #: last gripper then cannot reach its target against the taut ply)
    w_front_alignment: float = 100.0
    #: 3D: a gripper whose own point of the ply the contact has reached (an edge interval
    #: within 2 mm of its fabric end) lands on its final approach with no floor from
    #: constraint (a), and contact around it (``seed_patch_radius``) is one segment with
    #: it; beyond the paper: otherwise it hovers above the ply's laid point, held by (a)
    #: at c_dist,mold times its distance to that point, and the fabric next to it,
    #: touching down, counts as a second contact segment
    land_when_reached: bool = True
    #: 3D, with ``land_when_reached``: a reached gripper lands where its fabric reaches
    #: (``_Drape.landing_point``: its target, or the mold point the remaining fabric
    #: reaches towards it when the model laid the ply off target), at any distance from
    #: the target, instead of down the normal through its target. Off by default: Example 1
    #: then ends 2.75 and 4.4 mm off (infeasible); with it off its last grippers land on
    #: their targets with the last millimetres of fabric before them stretched by that
    #: much (the laid ply is fixed for good in the model; constraint (c) is relaxed to the
    #: fabric within L_tol and a span already overstretched may stay so)
    land_on_fabric: bool = False
    #: 3D: how far from its target (plan view) a gripper may land [m] so that every whole
    #: edge span from it to a placed gripper has at least as much fabric as the mold
    #: section under the span is long (``_Drape.slack_aim``); beyond the paper: landing
    #: on the target put a taut edge over a concave section in Example 2, a 5.1 mm
    #: bridge (paper: 3 mm). 0: off
    landing_slack_shift: float = 1.0e-3
    #: keep a gripper within L_tol of its target at the start of an iteration within
    #: L_tol (``ConstraintSet._ball``); beyond the paper, whose constraints vanish there:
    #: a gripper drawn out again meets (b) and (c) at once, from a start that violates them
    stay_near_target: bool = True
    #: when an iteration ends infeasible, project onto the elastic set (each constraint
    #: relaxed to its value at the start where that violates it) rather than accept a point
    #: that breaks a constraint the start met (``_Drape._step``); beyond the paper
    elastic_steps: bool = True
    #: 3D landing guard [-]: a free gripper farther than ``land_radius`` from its target
    #: (plan view) stays c_land times that excess distance above the mold
    #: (``ConstraintSet._landing``); beyond the paper: within GrpTol of the mold a gripper
    #: is placed for good, and (a), measured from a front right under it, let Example 2's
    #: (2,2) come down 8-18 mm from its target; with 0.25 (c_dist,mold's value) Example 2
    #: plans ok and Example 1 takes 69 iterations instead of 88. 0: off
    c_land: float = 0.25
    #: plan-view distance from its target within which the landing guard lets a gripper
    #: come down [m]
    land_radius: float = 1.0e-3
    #: how an iteration finds its step: "slsqp" (SLSQP on the ply model, its gradient by
    #: forward differences), "linearized" (a trust region on the ply model linearized
    #: from that gradient's batch, ``_Drape._linear_step``: a third to a tenth of the
    #: evaluations, but less robust on 3x2 grids) or "auto" (a linearized plan; when it
    #: is not ok a second and a third one from smaller first trust radii, then a plan by
    #: SLSQP from the start, all within the same wall-clock budget: ``plan_drape``);
    #: beyond the paper
    step_method: str = "auto"
    #: trust-region rounds (trial points) at most in one linearized step
    #: (``_Drape._linear_step``); beyond the paper. Rounds 9-12 of a step mostly make
    #: moves of hundredths of the move limit, or shrink a region whose model predicts
    #: far more than the trials achieve; cutting them changes the path, measured over
    #: round-off starts (``benchmarks/bench_robustness.py``, session 25), 8 against 12:
    #: Example 2's first plans ok on 15 of 16 starts against 12 of 16, `auto` on Example 1,
    #: Example 2 and the gentle 3x2 kit 14 %, 47 % and 18 % fewer evaluations, all `ok`;
    #: the dome 3x3 kit's first plans fail on 7 of 8 starts (its second plans are ok:
    #: 6 % more evaluations in all), where 12 suits it; 10 does worse on the dome, 6 on
    #: Example 2, 4 on Example 1
    linear_rounds: int = 8
    #: step of the linear strategy [m]: the paper's Fig. 9 shows first contact at
    #: iteration 12 of a 44 mm descent, i.e. about 1 mm per iteration
    linear_step: float = 1e-3
    # budgets and recovery (beyond the paper, its Sec. 6)
    max_iterations: int = 400  #: iteration budget of one plan
    #: wall-clock budget of one plan [s]; Example 2 needs 690-760 s on a 2-core machine
    #: running other plans, so 900 s (the budget until session 6) was too tight
    max_wall_time: float = 1800.0
    max_backtracks: int = 8  #: recovery events allowed before the plan is declared infeasible
    backtrack_steps: int = 3  #: iterations stepped back on a recovery event

    def with_overrides(self, **changes: float) -> DrapeSettings:
        """A copy with some fields changed (names as above)."""
        return replace(self, **changes)


#: Named presets: the paper's Table 3 (2D, Fig. 15) and Table 4 (3D, Figs. 17, 18).
PRESETS: dict[str, dict[str, float]] = {
    "paper-3d": {},
    "paper-2d": {
        "L_tol": 10e-3,
        "move_limit": 4e-3,
        "c_dist_mold": 0.2,
        "c_min_seg": 0.93,
        "c_min_front": 0.93,
        "beta": math.radians(70.0),
        # beyond Table 3, tuned on the paper's 2D case (see the weights above): the strip
        # has no sag next to its seed to keep off the mold, and a firmer final approach
        "w_clearance": 0.0,
        "w_target_near": 20.0,
    },
}


def preset(name: str) -> DrapeSettings:
    """The settings of preset ``name`` (``paper-2d`` or ``paper-3d``)."""
    return DrapeSettings(**PRESETS[name])


@dataclass(frozen=True)
class QualityThresholds:
    """What a plan must meet to be ``ok`` (industry tolerances of a few mm, paper Sec. 2)."""

    max_target_error: float = 2.0e-3  #: gripper-target distance at the end [m]
    max_contact_segments: int = 1  #: contact segments at any time [-]
    max_bridging_gap: float = 3.0e-3  #: ply-mold gap at the end [m] (paper Fig. 18: 3 mm)
    max_penetration: float = 1.0e-3  #: ply below the mold at any waypoint [m]
    max_tilt: float = math.radians(40.0)  #: gripper tilt at any waypoint [rad]


def settings_dict(obj: DrapeSettings | QualityThresholds) -> dict[str, float]:
    """Plain mapping of a settings object, for plan.json."""
    return {f.name: getattr(obj, f.name) for f in fields(obj)}
