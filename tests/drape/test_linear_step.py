"""The iteration step on the linearized ply model (``DrapeSettings.step_method``
"linearized": ``_Linear``, ``_Drape._linear_step``), on the first iterations of the paper's
2D case and Example 1."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexplan.cable.contact import ContactState
from flexplan.config import load_problem
from flexplan.drape import incremental as inc
from flexplan.pipeline import plan_document
from flexplan.targets import compute_targets

ROOT = Path(__file__).resolve().parents[2]
KITS = {"2d": ("krogh2019-2d", "krogh2019-2d"), "ex1": ("krogh2019-3d", "krogh2019-ex1")}


def drape(kit: str, **changes) -> inc._Drape:
    mold, ply = KITS[kit]
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    problem = replace(problem, settings=replace(problem.settings, **changes))
    return inc._Drape(problem, compute_targets(problem), None)


def first_objective(d: inc._Drape) -> tuple[inc._Objective, np.ndarray]:
    """The seed-phase objective of the first iteration and its start."""
    P, held = d.approach(d.start, ContactState(), "seed")
    cs = d.constraints(P, ContactState(), held, start=d.start)
    d._cs, d._fronts = cs, d.front_points(ContactState())
    return inc._Objective(d, cs, ContactState(), "seed"), cs.x0()


@pytest.mark.parametrize("kit", ["2d", "ex1"])
def test_the_linearization_passes_through_the_batch_it_was_made_from(kit):
    # first order around x0 from forward differences: at x0 and at each copy it is the
    # model's own evaluation, exactly (up to round-off of the product)
    d = drape(kit)
    obj, x0 = first_objective(d)
    obj.grad(x0)
    lin = inc._Linear.of(x0, obj.ev, obj.batch)
    assert lin is not None
    for x, ev in [(x0, obj.ev)] + [(x0 + inc.FD_STEP * e, b)
                                   for e, b in zip(np.eye(len(x0)), obj.batch, strict=True)]:
        at = lin.at(x)
        for name in ("gap", "points", "crossover_gap"):
            np.testing.assert_allclose(getattr(at, name), getattr(ev, name), rtol=0,
                                       atol=1e-12)
        slack = ~ev.taut
        np.testing.assert_allclose(at.H[slack], ev.H[slack], rtol=1e-9)
        np.testing.assert_allclose([f.angle for f in at.fronts], [f.angle for f in ev.fronts],
                                   rtol=0, atol=1e-12)
        P = obj.cs.positions(x)
        assert d.objective(P, at, "seed") == pytest.approx(d.objective(P, ev, "seed"),
                                                           abs=1e-10)


def test_a_copy_of_another_structure_gives_no_linearization():
    d = drape("ex1")
    obj, x0 = first_objective(d)
    obj.grad(x0)
    other = list(obj.batch)
    other[1] = replace(other[1], fronts=other[1].fronts[:-1]) if other[1].fronts else \
        replace(other[1], converged=False)
    assert inc._Linear.of(x0, obj.ev, other) is None
    assert inc._Linear.of(x0, replace(obj.ev, converged=False), obj.batch) is None


@pytest.mark.parametrize("kit", ["2d", "ex1"])
def test_the_linearized_step_decreases_the_objective_feasibly_with_fewer_evaluations(kit):
    # the same first iteration by SLSQP on the model and by the linearized trust region:
    # each ends feasible (the start is), lower than the start; the linearized one needs
    # fewer ply evaluations and ends at least nearly as low
    out = {}
    for method in ("slsqp", "linearized"):
        d = drape(kit, step_method=method)
        obj, x0 = first_objective(d)
        f0 = obj.value(x0)
        before = d.model.evaluations
        _, res, f, viol, viol0 = d._step(d.start, ContactState(), "seed")
        out[method] = (f, d.model.evaluations - before, res.message)
        assert viol0 <= inc.FEASIBILITY_TOL
        assert viol <= inc.FEASIBILITY_TOL
        assert f < f0
    (f_s, n_s, _), (f_l, n_l, msg) = out["slsqp"], out["linearized"]
    assert not msg.startswith(("Optimization", "Iteration", "Positive")), msg
    assert n_l < n_s
    assert f_l <= f_s + 1e-3 * abs(f_s)


def test_a_linearized_step_takes_at_most_linear_rounds_trial_points():
    # the setting caps the rounds; each kept round lowers the objective from a feasible
    # start, so a step cut short ends no lower, and with fewer ply evaluations
    out = {}
    for limit in (1, 2, 100):
        d = drape("ex1", step_method="linearized", linear_rounds=limit)
        before = d.model.evaluations
        _, res, f, viol, _ = d._step(d.start, ContactState(), "seed")
        out[limit] = (res.nit, f, d.model.evaluations - before)
        assert res.nit <= limit
        assert viol <= inc.FEASIBILITY_TOL
    assert out[100][0] > 2  # the step, left alone, takes more rounds than the limits
    assert out[1][0] == 1 and out[2][0] == 2
    assert out[1][1] >= out[2][1] >= out[100][1]
    assert out[1][2] < out[2][2] < out[100][2]


def test_a_linearized_step_takes_no_gradient_at_a_kept_unconverged_point(monkeypatch):
    # a round kept for lowering the violation may land where the balance does not
    # converge; there is no linearization there (_Linear.of), so the step ends without
    # the gradient batch it would waste (the 2D plan: one such step, 6 evaluations; its
    # waypoints are the same as with the batch)
    inside, grads = [False], []
    linear_step, batch = inc._Drape._linear_step, inc._Objective.evaluate_batch

    def spy_step(self, cs, obj, x0):
        inside[0] = True
        grads.append([])
        try:
            return linear_step(self, cs, obj, x0)
        finally:
            inside[0] = False

    def spy_batch(self, x):
        if inside[0]:
            self.value(x)
            grads[-1].append(self.ev.converged)
        return batch(self, x)

    monkeypatch.setattr(inc._Drape, "_linear_step", spy_step)
    monkeypatch.setattr(inc._Objective, "evaluate_batch", spy_batch)
    plan = inc.plan_drape(kit_problem("2d", step_method="linearized"))
    assert plan.ok, plan.reason
    assert sum(map(len, grads)) > 20  # the batches were seen
    assert all(all(step[1:]) for step in grads)  # after the first, only converged points
    ended = [i for i in plan.iterations if i.message == "the model cannot be linearized here"]
    assert ended  # the case occurs in this plan


KITS["ex2"] = ("krogh2019-3d", "krogh2019-ex2")


def contact_objective(d: inc._Drape) -> tuple[inc._Objective, np.ndarray]:
    """A drape-phase objective at a contact waypoint of the straight-line drape (fronts,
    clearance and front alignment terms active): the first from the middle on whose
    batch gives a linearization (a copy unconverged or of another structure gives none)."""
    plan = inc.plan_drape(d.problem, strategy="linear")
    touching = [w for w in plan.waypoints if not w.state.empty]
    for w in touching[len(touching) // 2:]:
        cs = d.constraints(w.positions, w.state, start=w.positions)
        d._cs, d._fronts = cs, d.front_points(w.state)
        obj = inc._Objective(d, cs, w.state, "drape")
        obj.grad(cs.x0())
        if inc._Linear.of(cs.x0(), obj.ev, obj.batch) is not None:
            return obj, cs.x0()
    raise AssertionError("no contact waypoint to linearize")


@pytest.mark.parametrize(("kit", "phase", "where"), [
    ("2d", "seed", "start"), ("ex1", "seed", "start"), ("ex1", "drape", "start"),
    ("2d", "drape", "contact"), ("ex2", "drape", "contact")])
def test_the_linearized_objective_gradient_matches_central_differences(kit, phase, where):
    # the analytic gradient the linearized step gives SLSQP, through the linear model's
    # Jacobian, against central differences of the linearized objective itself; the
    # compression and crossover terms are switched on (w_compression, a crossover height
    # asked above every diagonal) so that every term of the objective takes part
    d = drape(kit, w_compression=1.0, c_diag_sag=1.0)
    obj, x0 = first_objective(d) if where == "start" else contact_objective(d)
    obj.phase = phase
    obj.grad(x0)
    lin = inc._Linear.of(x0, obj.ev, obj.batch)
    assert lin is not None
    if where == "contact":
        assert obj.ev.fronts
    x = x0 + 1e-4 * np.random.default_rng(0).normal(size=len(x0))
    cs = obj.cs

    def f(v):
        return d.objective(cs.positions(v), lin.at(v), phase)

    gP, g = d.objective_gradient(cs.positions(x), lin.at(x), phase)
    analytic = lin.pullback(g) + gP[np.ix_(cs.free, cs.axes)].ravel()
    h = 1e-7
    central = np.array([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in np.eye(len(x))])
    assert np.max(np.abs(central)) > 0.0
    np.testing.assert_allclose(analytic, central, rtol=0,
                               atol=1e-6 * np.max(np.abs(central)) + 1e-6)


def kit_problem(kit: str, **changes):
    mold, ply = KITS[kit]
    problem = load_problem(ROOT / f"molds/{mold}.yaml", ROOT / f"plies/{ply}.yaml")
    return replace(problem, settings=replace(problem.settings, **changes))


def test_auto_is_the_default_and_keeps_a_linearized_plan_that_is_ok():
    problem = kit_problem("2d")
    assert problem.settings.step_method == "auto"
    plan = inc.plan_drape(problem)
    assert plan.ok, plan.reason
    assert plan.settings.step_method == "linearized"
    assert plan.earlier_attempts == ()


def test_auto_plans_again_by_slsqp_when_the_linearized_plans_are_not_ok(monkeypatch):
    # every linearized plan is made to fail at its start (an infeasible plan that never
    # started, as a refused input gives); the SLSQP plan that follows is the one
    # returned, the three before it recorded, the evaluations of all counted
    run = inc._Drape.run
    methods = []

    def fail_linearized(self, t0):
        methods.append((self.settings.step_method, self.linear_radius))
        if self.settings.step_method == "linearized":
            return self.refuse(["forced to fail"], "optimized", t0)
        return run(self, t0)

    monkeypatch.setattr(inc._Drape, "run", fail_linearized)
    seen = []
    # in this process, one after another: the spy's record is this process's
    plan = inc.plan_drape(kit_problem("2d"), progress=seen.append, workers=1)
    assert [m for m, _ in methods] == ["linearized", "linearized", "linearized", "slsqp"]
    assert [r for _, r in methods[:3]] == [inc.LINEAR_RADIUS, *inc.RETRY_LINEAR_RADII]
    assert inc.LINEAR_RADIUS > inc.RETRY_LINEAR_RADII[0] > inc.RETRY_LINEAR_RADII[1]
    # the progress stream says so before each further plan's iterations
    notice = [i for i, info in enumerate(seen) if "attempt" in info]
    assert [seen[i]["attempt"] for i in notice] == ["linearized", "linearized", "slsqp"]
    assert [seen[i]["trust_radius"] for i in notice[:2]] == list(inc.RETRY_LINEAR_RADII)
    assert "trust_radius" not in seen[notice[2]]
    assert all("forced to fail" in seen[i]["reason"] for i in notice)
    assert any("iteration" in info for info in seen[notice[-1] + 1:])
    assert plan.ok, plan.reason
    assert plan.settings.step_method == "slsqp"
    first, second, third = plan.earlier_attempts
    assert {a["step_method"] for a in plan.earlier_attempts} == {"linearized"}
    assert [a["trust_radius"] for a in plan.earlier_attempts] == [inc.LINEAR_RADIUS,
                                                                  *inc.RETRY_LINEAR_RADII]
    assert {a["status"] for a in plan.earlier_attempts} == {"infeasible"}
    assert "forced to fail" in first["reason"]
    alone = run(inc._Drape(kit_problem("2d", step_method="slsqp"), plan_targets(), None),
                inc.time.perf_counter())
    assert first["cable_evaluations"] >= 1
    assert plan.evaluations == (sum(a["cable_evaluations"] for a in plan.earlier_attempts)
                                + alone.evaluations)
    assert plan.quality.iterations == alone.quality.iterations
    assert plan.wall_time >= sum(a["wall_time_s"] for a in plan.earlier_attempts)
    # plan.json records the attempts without their wall time (that goes to "timing")
    doc = plan_document(kit_problem("2d"), plan, None, {})
    assert doc["diagnostics"]["earlier_attempts"] == [
        {k: v for k, v in a.items() if k != "wall_time_s"} for a in (first, second, third)]


def test_auto_keeps_the_second_linearized_plan_when_it_is_ok(monkeypatch):
    # the first linearized plan fails; the second, its steps from the smaller first
    # trust region, is the plan of the linearized method run so (no SLSQP plan). With 12
    # rounds a step (the default until session 25) the 2D plan from radius 0.125 is ok;
    # with 8 it is not (76 iterations, a gripper 9.6 mm off), and auto would go on
    run = inc._Drape.run
    radii = []
    used = []
    linear_step = inc._Drape._linear_step

    def fail_first(self, t0):
        radii.append(self.linear_radius)
        if len(radii) == 1:
            return self.refuse(["forced to fail"], "optimized", t0)
        return run(self, t0)

    def spy(self, cs, obj, x0):
        used.append(self.linear_radius)
        return linear_step(self, cs, obj, x0)

    monkeypatch.setattr(inc._Drape, "run", fail_first)
    monkeypatch.setattr(inc._Drape, "_linear_step", spy)
    plan = inc.plan_drape(kit_problem("2d", linear_rounds=12), workers=1)
    assert radii == [inc.LINEAR_RADIUS, inc.RETRY_LINEAR_RADII[0]]
    assert used and set(used) == {inc.RETRY_LINEAR_RADII[0]}
    assert plan.ok, plan.reason
    assert plan.settings.step_method == "linearized"
    (first,) = plan.earlier_attempts
    assert first["trust_radius"] == inc.LINEAR_RADIUS and first["status"] == "infeasible"
    linearized = kit_problem("2d", step_method="linearized", linear_rounds=12)
    alone = run(inc._Drape(linearized, plan_targets(), None,
                           linear_radius=inc.RETRY_LINEAR_RADII[0]), inc.time.perf_counter())
    assert plan.evaluations == first["cable_evaluations"] + alone.evaluations
    assert plan.quality.iterations == alone.quality.iterations
    # the radius reaches the steps: the default one takes another path (2D: 25
    # iterations and 684 evaluations against 26 and 808)
    default = run(inc._Drape(linearized, plan_targets(), None), inc.time.perf_counter())
    assert (default.quality.iterations, default.evaluations) != (
        alone.quality.iterations, alone.evaluations)


def plan_targets():
    return compute_targets(kit_problem("2d"))


def test_auto_tries_no_second_plan_once_the_wall_clock_budget_is_spent():
    plan = inc.plan_drape(kit_problem("2d", max_wall_time=1e-3))
    assert not plan.ok and "wall-clock budget" in plan.reason
    assert plan.settings.step_method == "linearized"
    assert plan.earlier_attempts == ()


def test_the_progress_printer_announces_a_second_plan(capsys):
    from flexplan.cli import _progress_printer

    show = _progress_printer(True)
    show({"attempt": "slsqp", "after": "linearized", "reason": "max target error 19 mm"})
    err = capsys.readouterr().err
    assert "the linearized plan is not ok (max target error 19 mm)" in err
    assert "planning again with slsqp" in err
    show({"attempt": "linearized", "after": "linearized", "reason": "a stall",
          "trust_radius": 0.125})
    err = capsys.readouterr().err
    assert ("planning again with linearized from a first trust radius of 0.125 move "
            "limits") in err


@pytest.mark.parametrize("kit", ["2d", "ex2"])
def test_the_objective_reusing_kept_rows_and_lines_is_that_of_a_fresh_start(kit):
    # the clearance rows and front lines are kept from the last evaluation of the same
    # layout and fronts (the linearized model's points share them); interleaving the
    # linearized points with the batch's own evaluations (new objects) must give, bit for
    # bit, what each gives with nothing kept; rule (a)'s clearance is asked far above the
    # ply (c_dist,mold, c_sat,mold) so that every sample counts
    d = drape(kit, c_dist_mold=10.0, c_sat_mold=1.0)
    obj, x0 = contact_objective(d)
    lin = inc._Linear.of(x0, obj.ev, obj.batch)
    rng = np.random.default_rng(1)
    points = []
    for e, b in zip(np.eye(len(x0))[:4], obj.batch[:4], strict=True):
        x = x0 + 1e-4 * rng.normal(size=len(x0))
        points += [(x, lin.at(x)), (x0 + inc.FD_STEP * e, b)]
    # the same layout with another span re-hung, and with the fronts moved: what the
    # kept values are keyed on
    b = obj.batch[0]
    flipped = b.replaced.copy()
    flipped[0] = not flipped[0]
    moved = tuple(inc.Front(fr.span, fr.end, tuple(np.add(fr.point, 1e-3)), fr.angle)
                  for fr in b.fronts)
    points += [(x0, replace(b, replaced=flipped)), (x0, replace(b, fronts=moved)),
               (x0, b)]
    P_of = obj.cs.positions
    kept = [d.objective(P_of(x), ev, "drape") for x, ev in points]
    kept_g = [d.objective_gradient(P_of(x), ev, "drape") for x, ev in points]
    for (x, ev), f, (gP, g) in zip(points, kept, kept_g, strict=True):
        d._clearance_kept = d._rows_kept = d._lines_kept = None
        assert d.objective(P_of(x), ev, "drape") == f
        d._clearance_kept = d._rows_kept = d._lines_kept = None
        gP0, g0 = d.objective_gradient(P_of(x), ev, "drape")
        np.testing.assert_array_equal(gP, gP0)
        for name in g0:
            np.testing.assert_array_equal(g[name], g0[name])
    assert d.clearance_shortfall(obj.ev) > 0.0
    assert d.front_alignment(P_of(x0), obj.ev, obj.cs.free) > 0.0 or kit == "2d"


def differences_of_copy_1():
    """Example 1's first objective: the forward-difference gradient of a clean run, the
    backward difference of coordinate 1 (single evaluations), and a fresh drape, its
    objective and start (for a run whose batches a test tampers with)."""
    clean = drape("ex1")
    obj0, x0 = first_objective(clean)
    g_fwd = obj0.grad(x0).copy()
    e1 = np.eye(len(x0))[1]
    g_back = (obj0.value(x0) - obj0.value(x0 - inc.FD_STEP * e1)) / inc.FD_STEP
    d = drape("ex1")
    obj, x0 = first_objective(d)
    return g_fwd, g_back, e1, d, obj, x0


def tamper(monkeypatch, model, change) -> list[tuple[int, bool, bool]]:
    """``model.evaluate_batch`` with ``change(k, evs, nested)`` applied to the answers of
    its k-th call (from 1); returns the list of calls, (copies, predict, nested)."""
    real = model.evaluate_batch
    calls: list[tuple[int, bool, bool]] = []

    def batch(Ps, state=None, predict=True, nested=True):
        evs = real(Ps, state, predict, nested)
        calls.append((len(Ps), predict, nested))
        change(len(calls), evs, nested)
        return evs

    monkeypatch.setattr(model, "evaluate_batch", batch)
    return calls


def test_a_forward_copy_that_does_not_converge_is_taken_backward(monkeypatch):
    # the first batch's copy 1 comes back unconverged (as one in the branch-switch band
    # of the ply model does): the gradient takes that coordinate a step backward (the
    # backward difference of single evaluations, the other coordinates as in a clean
    # run), and the linearization, made with the signed steps, passes through that copy
    g_fwd, g_back, e1, d, obj, x0 = differences_of_copy_1()
    def unconverged(k, evs, nested):
        if k == 1:
            evs[1] = replace(evs[1], converged=False)

    calls = tamper(monkeypatch, d.model, unconverged)
    g = obj.grad(x0)
    assert [predict for _, predict, _ in calls] == [True, False]
    steps = np.full(len(x0), inc.FD_STEP)
    steps[1] = -inc.FD_STEP
    np.testing.assert_array_equal(obj.steps, steps)
    assert all(ev.converged for ev in obj.batch)
    np.testing.assert_array_equal(np.delete(g, 1), np.delete(g_fwd, 1))
    assert g[1] == pytest.approx(g_back, rel=1e-6)
    assert abs(g_back - g_fwd[1]) > 1e-3 * abs(g_fwd[1])  # (the test can tell them apart)
    lin = inc._Linear.of(x0, obj.ev, obj.batch, obj.steps)
    assert lin is not None
    back = lin.at(x0 - inc.FD_STEP * e1)
    for name in ("gap", "points", "crossover_gap"):
        np.testing.assert_allclose(getattr(back, name), getattr(obj.batch[1], name),
                                   rtol=0, atol=1e-12)


@pytest.mark.parametrize("backward_finishes", [True, False])
def test_a_forward_copy_the_joint_newton_does_not_finish_is_tried_backward(
        monkeypatch, backward_finishes):
    # the first batch (without the nested solve) leaves copy 1 out, as it does a copy
    # beyond a jump of the model: the backward copy by the joint Newton is taken when it
    # finishes (the backward difference), else the forward copy by the nested solve (the
    # forward difference of a clean run, to the solvers' tolerances)
    g_fwd, g_back, _, d, obj, x0 = differences_of_copy_1()
    def left_out(k, evs, nested):
        if not nested and (k == 1 or not backward_finishes):
            evs[1 if k == 1 else 0] = None

    calls = tamper(monkeypatch, d.model, left_out)
    g = obj.grad(x0)
    n = len(x0)
    steps = np.full(n, inc.FD_STEP)
    if backward_finishes:
        assert calls == [(n, True, False), (1, False, False)]
        steps[1] = -inc.FD_STEP
        assert g[1] == pytest.approx(g_back, rel=1e-6)
    else:
        assert calls == [(n, True, False), (1, False, False), (1, False, True)]
        assert g[1] == pytest.approx(g_fwd[1], rel=1e-4)
    assert abs(g_back - g_fwd[1]) > 1e-3 * abs(g_fwd[1])  # (the test can tell them apart)
    np.testing.assert_array_equal(obj.steps, steps)
    assert all(ev is not None and ev.converged for ev in obj.batch)
    np.testing.assert_array_equal(np.delete(g, 1), np.delete(g_fwd, 1))


def test_a_forward_copy_of_another_structure_is_taken_backward(monkeypatch):
    # copy 1 of the first batch re-hangs another diagonal than the point itself (as a
    # nearly level cell's two diagonals may, 1 um apart: the gentle 6x4 kit, where three
    # of its first linearizations failed so and fell to SLSQP on the model, ~3 s each):
    # the copy is taken a step backward, and the linearization is made
    g_fwd, g_back, _, d, obj, x0 = differences_of_copy_1()
    def rehung(k, evs, nested):
        if k == 1:
            flip = evs[1].replaced.copy()
            flip[0] = not flip[0]
            evs[1] = replace(evs[1], replaced=flip)

    calls = tamper(monkeypatch, d.model, rehung)
    g = obj.grad(x0)
    assert [size for size, _, _ in calls] == [len(x0), 1]
    assert obj.steps[1] == -inc.FD_STEP and np.all(np.delete(obj.steps, 1) == inc.FD_STEP)
    assert g[1] == pytest.approx(g_back, rel=1e-6)
    np.testing.assert_array_equal(np.delete(g, 1), np.delete(g_fwd, 1))
    assert inc._Linear.of(x0, obj.ev, obj.batch, obj.steps) is not None


def test_the_linearized_step_reads_the_batch_not_the_objectives_quotients(monkeypatch):
    """A linearized plan takes its gradient batches (``evaluate_batch``) but never the
    objective's forward-difference quotients (``grad``: an objective per copy, read only
    by SLSQP on the model); and those quotients, where asked for after the batch, are
    the ones a fresh objective gives."""
    calls = {"grad": 0, "batch": 0}
    grad, batch = inc._Objective.grad, inc._Objective.evaluate_batch

    def spy_grad(self, x):
        calls["grad"] += 1
        return grad(self, x)

    def spy_batch(self, x):
        calls["batch"] += 1
        return batch(self, x)

    monkeypatch.setattr(inc._Objective, "grad", spy_grad)
    monkeypatch.setattr(inc._Objective, "evaluate_batch", spy_batch)
    plan = inc.plan_drape(kit_problem("2d", step_method="linearized", max_iterations=10))
    assert calls["batch"] > 10 and calls["grad"] == 0, calls
    monkeypatch.undo()
    d = drape("ex1")
    obj, x0 = first_objective(d)
    obj.evaluate_batch(x0)
    n_batch = len(obj.batch)
    late = obj.grad(x0)
    assert len(obj.batch) == n_batch == len(x0)
    fresh, _ = first_objective(d)
    assert np.array_equal(late, fresh.grad(x0))
    assert plan.iterations


def test_the_objectives_output_selection_reads_and_writes_as_its_index():
    """``_as_slice``: a run of indices becomes the slice that reads the same elements (a
    view) and accumulates into the same ones; any other index stays as it is (spans
    replaced by re-hung halves leave gaps in the run: no shipped plan meets one)."""
    y = np.arange(20.0) * 1.5
    for idx in (np.arange(4, 13), np.array([1, 2, 3, 7, 8]), np.zeros(0, dtype=int)):
        sel = inc._as_slice(idx)
        assert isinstance(sel, slice) == (len(idx) > 0 and bool(np.all(np.diff(idx) == 1)))
        np.testing.assert_array_equal(y[sel], y[idx])
        a, b = y.copy(), y.copy()
        a[sel] += np.linspace(-1.0, 1.0, len(idx))
        b[idx] += np.linspace(-1.0, 1.0, len(idx))
        np.testing.assert_array_equal(a, b)
