"""The planning service, the core's one door: warm-up, plans as typed objects that round-trip
through the plan file, warm starts, cancel, reconfigure, close, refusals."""

from __future__ import annotations

import dataclasses as dc
import json
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from ff_planner.errors import FFPlannerError, RequestError, ServiceClosed
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.plan import Plan
from ff_planner.scenario import load_scenario, request_from_scenario
from ff_planner.service import PlannerSettings, PlanningService
from ff_planner.status import PlanStatus

SCENARIO = config_dir() / "scenarios" / "paper_sc_target.yaml"


@pytest.fixture(scope="module")
def sc():
    return load_scenario(SCENARIO)


@pytest.fixture(scope="module")
def chaser(sc):
    return load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)


@pytest.fixture(scope="module")
def service(chaser):
    return PlanningService(chaser, PlannerSettings())


@pytest.fixture(scope="module")
def request_(sc, chaser):
    return request_from_scenario(sc, chaser)


@pytest.fixture(scope="module")
def cold_plan(service, request_):
    return service.plan(request_, name="cold")


@pytest.mark.slow
def test_warm_up_builds_once_and_reports_the_time(service) -> None:
    assert not service.ready and service.planner.built == ()
    first = service.warm_up()
    keys = service.settings.keys
    assert service.ready and set(service.planner.built) == set(keys)  # the settings' NLPs were built
    assert first > 0.0  # and the time it took reported
    nlps = [service.planner.nlp(k) for k in keys]
    service.warm_up()
    assert [service.planner.nlp(k) for k in keys] == nlps  # nothing left to build: the same NLPs


@pytest.mark.slow
def test_plan_is_typed_and_round_trips_through_the_plan_file(cold_plan, tmp_path: Path) -> None:
    assert cold_plan.status is PlanStatus.SOLVED and cold_plan.solved
    assert cold_plan.verification.passed and not cold_plan.diagnosis
    assert cold_plan.summary.tf_s == pytest.approx(cold_plan.tf)
    path = cold_plan.save(tmp_path / "plan.json")
    data = json.loads(path.read_text())
    assert data["schema"] == "ff_planner.plan/1" and data["status"] == "solved"
    assert "diagnosis" not in data  # only on failure
    loaded = Plan.load(path)
    assert loaded.status is PlanStatus.SOLVED
    assert json.dumps(loaded.to_dict(), sort_keys=True) == json.dumps(json.loads(path.read_text()), sort_keys=True)
    # the typed parts come back as objects: the target's motion still propagates
    p_tf, _, _ = loaded.target.grasp(loaded.tf)
    np.testing.assert_allclose(p_tf, data["target"]["grasp_position_tf"], atol=1e-12)


def test_the_plan_file_says_its_sample_period(cold_plan, request_, tmp_path: Path) -> None:
    data = json.loads(cold_plan.save(tmp_path / "plan.json").read_text())
    n = len(data["t"])
    assert data["requested_sample_period_s"] == request_.sample_period_s == 0.01
    assert data["sample_period_s"] == pytest.approx(data["t"][-1] / (n - 1), rel=1e-12)
    assert data["sample_period_s"] <= data["requested_sample_period_s"]
    np.testing.assert_allclose(np.diff(data["t"]), data["sample_period_s"], rtol=1e-9)
    # files written before these fields load: the spacing is that of ``t``, the request unknown
    del data["sample_period_s"], data["requested_sample_period_s"]
    older = Plan.from_dict(data)
    assert older.sample_period_s == pytest.approx(cold_plan.sample_period_s, rel=1e-12)
    assert np.isnan(older.requested_sample_period_s)


@pytest.mark.slow
def test_too_coarse_a_sample_period_is_densified_until_the_file_replays(service, request_) -> None:
    # 0.1 s requested: the 7.25 s plan gets its 201 samples (36 ms apart), at which the file
    # replays 2.7 mm off the solution (measured; test_verify_checks). The service halves the
    # period until every file-replay check passes, and the plan says so.
    from ff_planner.sampling import sample_count

    plan = service.plan(dc.replace(request_, sample_period_s=0.1))
    assert plan.solved, plan.status_text
    assert plan.requested_sample_period_s == 0.1
    assert plan.sample_period_s < plan.tf / 200  # denser than the request's 201 samples
    assert len(plan.t) in {sample_count(plan.tf, 0.1 / 2**k) for k in range(1, 7)}  # 0.1 s halved, >= 1 ms
    assert plan.sample_period_s == pytest.approx(plan.tf / (len(plan.t) - 1), rel=1e-12)
    v = plan.verification
    assert v.passed and all(v.check(name).passed for name in ("file replay path", "file replay position", "joint rate limit (file replay)"))
    assert v.check("file replay path").value < 1e-3


def test_a_broken_plan_file_is_refused_naming_the_key(cold_plan, tmp_path: Path) -> None:
    data = cold_plan.to_dict()
    del data["momentum"]
    (tmp_path / "broken.json").write_text(json.dumps(data))
    with pytest.raises(FFPlannerError, match="momentum"):
        Plan.load(tmp_path / "broken.json")
    data["schema"] = "something/else"
    (tmp_path / "other.json").write_text(json.dumps(data))
    with pytest.raises(FFPlannerError, match="schema"):
        Plan.load(tmp_path / "other.json")


def test_a_warm_start_does_not_depend_on_the_sign_of_the_plans_quaternions(service, request_, cold_plan) -> None:
    """The same attitudes written as the negated quaternions (a plan file from another tool may)
    give the planar yaw 2 pi away; the warm start is measured from the request's start, so both
    plans start step 2 from the same point (same iterations, warm)."""
    flipped = dc.replace(cold_plan, base_orientation=-np.asarray(cold_plan.base_orientation))
    plain = service.plan(request_, warm_start=cold_plan)
    again = service.plan(request_, warm_start=flipped)
    assert plain.solve.warm_started and again.solve.warm_started, again.status_text
    assert again.solve.step2_iterations == plain.solve.step2_iterations
    assert again.tf == pytest.approx(plain.tf, abs=1e-9)


@pytest.mark.slow
def test_warm_start_from_a_previous_plan(service, request_, cold_plan) -> None:
    faster = dc.replace(
        request_,
        target_state=dc.replace(request_.target_state, angular_velocity=1.02 * request_.target_state.angular_velocity),
    )
    warm = service.plan(faster, warm_start=cold_plan)
    assert warm.status is PlanStatus.SOLVED, warm.status_text
    assert warm.solve.warm_started and warm.solve.step1_iterations == 0
    cold = service.plan(faster)
    assert not cold.solve.warm_started
    assert warm.solve.step2_iterations < cold.solve.step2_iterations
    # the S/C problem has several local optima close together: warm and cold may land on
    # neighbours (measured: 7.152 s warm, 7.197 s cold, from a 7.199 s plan), not far apart
    assert warm.tf == pytest.approx(cold.tf, rel=0.02)
    assert warm.tf == pytest.approx(cold_plan.tf, rel=0.05)  # a re-plan stays near the plan it starts from


@pytest.mark.slow
def test_a_warm_start_out_of_budget_is_solved_cold_from_its_t_f(service, request_, cold_plan, monkeypatch) -> None:
    """A warm step 2 that has not converged within ``WARM_MAX_ITER`` iterations gives way to
    the cold pipeline, whose first t_f guess is the warm start's (the request has none): seen
    on a stretched 55 s approach planned again warm, 475 iterations towards the t_f bound, then
    a cold step 1 from the default 7.7 s guess that was infeasible at every guess."""
    import ff_planner.planner as planner_module

    faster = dc.replace(
        request_,
        target_state=dc.replace(request_.target_state, angular_velocity=1.02 * request_.target_state.angular_velocity),
        tf_guess_s=None,
    )
    monkeypatch.setattr(planner_module, "WARM_MAX_ITER", 3)  # the warm start takes ~20-40 here
    plan = service.plan(faster, warm_start=cold_plan)
    assert plan.status is PlanStatus.SOLVED, plan.status_text
    assert not plan.solve.warm_started and plan.solve.step1_iterations > 0
    assert plan.solve.tf_guesses[0] == pytest.approx(cold_plan.tf, abs=1e-9)
    # without a warm start the guess is the default one (geometric mean of the bounds)
    cold = service.plan(faster)
    assert cold.solve.tf_guesses[0] == pytest.approx(math.sqrt(faster.tf_min_s * faster.tf_max_s), abs=1e-9)


@pytest.mark.slow
def test_a_same_start_warm_start_tries_the_low_barrier_then_the_usual_start(service, request_, cold_plan, monkeypatch) -> None:
    """A newer estimate of the same window (the spin x1.02, the same start) planned warm with
    ``warm_same_start``: from the low barrier it converges in fewer iterations than from the
    usual start, to the same plan; when the low barrier runs out of its ``NEAR_MAX_ITER``, the
    usual warm start follows (still warm, not cold)."""
    import ff_planner.planner as planner_module

    faster = dc.replace(
        request_, target_state=dc.replace(request_.target_state, angular_velocity=1.02 * request_.target_state.angular_velocity)
    )
    usual = service.plan(faster, warm_start=cold_plan)
    near = service.plan(faster, warm_start=cold_plan, warm_same_start=True)
    assert usual.status is PlanStatus.SOLVED and near.status is PlanStatus.SOLVED, (usual.status_text, near.status_text)
    assert near.solve.warm_started and near.solve.step1_iterations == 0
    assert near.solve.iterations < usual.solve.iterations, (near.solve.iterations, usual.solve.iterations)
    monkeypatch.setattr(planner_module, "NEAR_MAX_ITER", 2)  # the low barrier needs ~15-20 here
    heard: list[str] = []
    monkeypatch.setattr(service.planner, "_say", heard.append)
    fallback = service.plan(faster, warm_start=cold_plan, warm_same_start=True)
    assert fallback.status is PlanStatus.SOLVED and fallback.solve.warm_started
    assert any("did not converge from the low barrier: the usual start" in line for line in heard), heard
    assert fallback.tf == pytest.approx(usual.tf, rel=1e-3)


@pytest.mark.slow
def test_max_refined_nodes_at_the_settings_nodes_answers_a_failed_verification_unrefined(service, request_, cold_plan) -> None:
    """A solution that does not verify (a grasp tolerance of 1e-12 m, its error is ~1e-8 m) is
    refined on 1.5 x the nodes by default; with max_refined_nodes at the settings' nodes it is
    answered as it is. Warm-started from the cold plan, so only step 2 runs."""
    from ff_planner.verify import VerifyTolerances

    strict = dc.replace(service.tolerances, grasp_position_m=1e-12)
    assert isinstance(strict, VerifyTolerances)
    nodes = service.settings.nodes
    plan = service.plan(request_, warm_start=cold_plan, tolerances=strict, max_refined_nodes=nodes)
    assert plan.status is PlanStatus.VERIFICATION_FAILED and "grasp position" in plan.status_text
    assert plan.solve.nodes == nodes and plan.solve.refinements == ()
    # one round above the settings' nodes is taken when allowed (the knob is what stopped it)
    once = service.plan(request_, warm_start=cold_plan, tolerances=strict, max_refined_nodes=nodes + 1)
    assert once.solve.refinements == (nodes,) and once.solve.nodes == nodes + 1


@pytest.mark.slow
def test_a_refinement_round_starts_from_the_converged_solution_with_the_barrier_low(service, request_, cold_plan, monkeypatch) -> None:
    """The refined step 2 is warm from the last round's converged solution of the same request,
    so its barrier starts low (``Trajectory.same_start``): with ``NEAR_MAX_ITER`` at 1 that start
    runs out and says so before the usual warm start refines the plan (measured on a made-up
    capture: 18 iterations, 3.6 s on 45 nodes, where the usual start took 51, 13.5 s)."""
    import ff_planner.planner as planner_module
    from ff_planner.verify import VerifyTolerances

    strict = dc.replace(service.tolerances, grasp_position_m=1e-12)
    assert isinstance(strict, VerifyTolerances)
    monkeypatch.setattr(planner_module, "NEAR_MAX_ITER", 1)
    heard: list[str] = []
    monkeypatch.setattr(service.planner, "_say", heard.append)
    nodes = service.settings.nodes
    plan = service.plan(request_, tolerances=strict, max_refined_nodes=nodes + 1)
    assert plan.solve.refinements == (nodes,) and plan.solve.nodes == nodes + 1
    assert sum("did not converge from the low barrier: the usual start" in line for line in heard) == 1, heard


def test_warm_start_from_another_chaser_is_refused(service, request_, cold_plan) -> None:
    other = dc.replace(cold_plan, joint_names=["a", "b", "c", "d"])
    with pytest.raises(RequestError, match="warm_start"):
        service.plan(request_, warm_start=other)


def test_a_tumbling_target_is_refused_by_a_planar_chaser(service, request_) -> None:
    # spinning about z, which is not a principal axis of this inertia: the spin axis nutates
    # out of the plane (a free flyer plans it: test/ocp/test_target_model.py)
    inertia = np.array([[400.0, 0.0, 80.0], [0.0, 500.0, 0.0], [80.0, 0.0, 600.0]])
    body = dc.replace(request_.target_body, inertia=inertia)
    state = dc.replace(request_.target_state, angular_velocity=np.radians([0.0, 0.0, -5.0]))
    with pytest.raises(RequestError, match="target.angular_velocity: spin axis tilted .* the body tumbles"):
        service.plan(dc.replace(request_, target_body=body, target_state=state))


@pytest.mark.slow
def test_cancel_stops_the_running_plan(service, request_) -> None:
    service.warm_up()
    service.cancel()  # nothing runs: no effect on the next plan
    out: dict[str, Plan] = {}
    iterating = threading.Event()

    def progress(p) -> None:  # cancelled once step 1 iterates (not after a fixed sleep)
        if p.stage == "step 1" and p.iteration >= 1:
            iterating.set()

    worker = threading.Thread(target=lambda: out.setdefault("plan", service.plan(request_, progress=progress)))
    worker.start()
    assert iterating.wait(60)
    service.cancel()
    worker.join(timeout=30)
    assert not worker.is_alive()
    plan = out["plan"]
    assert plan.status is PlanStatus.CANCELLED, plan.status_text
    assert "cancelled" in plan.status_text and plan.diagnosis
    full = service.plan(request_)
    assert full.status is PlanStatus.SOLVED  # the next one runs as usual
    # stopped early: fewer iterations than the whole plan (no wall-clock bound: times are
    # the bench's), and answered at once: the stopped solution is neither sampled nor verified
    assert 0 < plan.solve.iterations < full.solve.iterations
    assert len(plan.t) == 1 and not plan.verification.passed


@pytest.mark.slow
def test_should_stop_cancels_and_progress_reports_each_stage(service, request_) -> None:
    service.warm_up()
    seen: list = []
    plan = service.plan(request_, progress=seen.append)
    assert plan.status is PlanStatus.SOLVED
    stages = [p.stage for p in seen if p.iteration == 0]
    assert stages == ["prechecks", "step 1", "step 2", "verifying"]
    step2 = [p for p in seen if p.stage == "step 2" and p.iteration > 0]
    # one report per IPOPT iteration, numbered from 1
    assert [p.iteration for p in step2] == list(range(1, len(step2) + 1))
    assert len(step2) == plan.solve.step2_iterations + 1  # IPOPT calls back at iteration 0 too
    assert all(b.elapsed_s >= a.elapsed_s for a, b in zip(seen, seen[1:], strict=False))
    # the caller's own stop flag: stops at the 5th step-2 iteration
    count = {"n": 0}

    def stop() -> bool:
        return count["n"] >= 5

    def tick(p) -> None:
        if p.stage == "step 2" and p.iteration > 0:
            count["n"] += 1

    stopped = service.plan(request_, should_stop=stop, progress=tick)
    assert stopped.status is PlanStatus.CANCELLED and "step" in stopped.status_text
    assert stopped.solve.step2_iterations <= 5
    assert service.plan(request_).status is PlanStatus.SOLVED  # the flag was this plan's only


@pytest.mark.slow
def test_reconfigure_rebuilds_only_what_is_structural(chaser, request_) -> None:
    svc = PlanningService(chaser, PlannerSettings(method="trapezoidal", nodes=20, step1_nodes=20))
    svc.warm_up()
    same = svc.reconfigure(svc.settings)
    assert same.changed == () and same.rebuilt == () and not same.structural
    step1_nlp = svc.planner.nlp(svc.settings.step1_key)
    change = svc.reconfigure(PlannerSettings(method="trapezoidal", nodes=40, step1_nodes=20))
    assert change.changed == ("nodes",)
    assert [k.nodes for k in change.rebuilt] == [40]  # step 1's NLP is kept
    assert svc.planner.nlp(svc.settings.step1_key) is step1_nlp
    assert {k.nodes for k in svc.planner.built} == {20, 40} and len(svc.planner.built) == 2
    assert "nodes" in str(change)
    frame = svc.reconfigure(grasp_frame="link_4")
    assert frame.changed == ("grasp_frame",) and len(frame.rebuilt) == 2
    assert svc.chaser.grasp_frame == "link_4"
    svc.close()
    with pytest.raises(ServiceClosed):
        svc.plan(request_)


@pytest.mark.slow
def test_a_second_plan_starts_sampling_where_the_last_file_replayed(chaser, request_) -> None:
    # The S/C plan's file replays only at 2.5 ms of the requested 10 ms (two failed rounds,
    # each said in the progress). The next plan of the same transcription and period starts
    # there: no failed round, the same spacing. A request of another period starts at its own.
    said: list[str] = []
    svc = PlanningService(chaser, PlannerSettings(), progress=said.append)
    first = svc.plan(request_)
    rounds = [m for m in said if "does not replay at this spacing" in m]
    assert first.solved and rounds, said  # the premise: the first plan was densified
    assert first.sample_period_s < request_.sample_period_s
    said.clear()
    second = svc.plan(request_)
    assert second.solved and not [m for m in said if "does not replay at this spacing" in m], said
    assert second.sample_period_s == pytest.approx(first.sample_period_s, rel=1e-12)
    assert second.requested_sample_period_s == request_.sample_period_s
    said.clear()
    other = svc.plan(dc.replace(request_, sample_period_s=0.008))
    assert other.solved and [m for m in said if "does not replay at this spacing" in m], said


def test_replay_halvings_jump_to_the_spacing_the_failed_checks_call_for() -> None:
    # the file replay's deviation shrinks as h^2: a check r times over its bound needs
    # log_4(1.5 r) halvings (1 to 3); a limit check counts its excess over the solution's own
    # margin to the limit (measured numbers of a short S/C plan at 10 ms: 2 halvings)
    from ff_planner.refinement import MAX_REPLAY_HALVINGS, replay_halvings
    from ff_planner.verify import Check, Verification

    def v(*checks: tuple[str, float, float]) -> Verification:
        return Verification(passed=False, checks=[Check(n, x, tol, "", x <= tol) for n, x, tol in checks])

    path = "file replay path"
    assert replay_halvings(v((path, 0.0069, 0.001)), {path}) == 2
    assert replay_halvings(v((path, 0.0012, 0.001)), {path}) == 1
    assert replay_halvings(v((path, 0.0026, 0.001)), {path}) == 1  # 1.5 x 2.6 = 3.9 <= 4: one halving, 0.65 of the bound
    assert replay_halvings(v((path, 0.0028, 0.001)), {path}) == 2  # 4.2 > 4
    assert replay_halvings(v((path, 1.0, 0.001)), {path}) == MAX_REPLAY_HALVINGS
    rate = "joint rate limit (file replay)"
    inside = ("joint rate limit (re-simulated)", -0.004, 1e-6)
    assert replay_halvings(v((rate, 0.0253, 1e-6), inside), {rate}) == 2
    assert replay_halvings(v((rate, 0.0005, 1e-6), inside), {rate}) == 1
    assert replay_halvings(v((rate, 0.0253, 1e-6)), {rate}) == 2  # no re-simulated check: one more than halving once
    # the worst failed check decides
    assert replay_halvings(v((path, 0.0012, 0.001), (rate, 0.0253, 1e-6), inside), {path, rate}) == 2


def test_the_stretched_step_2_has_smooth_minimum_rows_and_survives_a_reconfigure(chaser) -> None:
    """``stretch_key``: step 2 with ``STRETCH_CLEARANCE_ROWS`` on ``STRETCH_NODES``, the between-node
    bounds deferred; the shooting
    method keeps its own rows and knots. ``warm_up(stretch=True)`` builds it with the others, and a reconfigure keeps it."""
    from ff_planner.settings import STRETCH_CLEARANCE_ROWS

    settings = PlannerSettings()
    stretched = dict(clearance_rows=STRETCH_CLEARANCE_ROWS, deferred_rows=True, mu_strategy="monotone")
    assert settings.stretch_key == settings.step2_key._replace(nodes=24, **stretched)  # settings.STRETCH_NODES
    assert settings.stretch_key == settings.step2_key_for(nodes=settings.stretch_nodes, stretched=True)
    assert settings.step2_key_for(nodes=45, stretched=True) == settings.stretch_key._replace(nodes=45)  # a refinement round stays stretched
    plain = settings.step2_key_for(nodes=45)
    assert plain.nodes == 45 and plain.clearance_rows == "pairs" and not plain.deferred_rows
    shooting = PlannerSettings(method="shooting")
    assert shooting.stretch_key == shooting.step2_key
    svc = PlanningService(chaser, settings)
    svc.warm_up()
    assert settings.stretch_key not in svc.planner.built  # not unless asked
    svc.warm_up(stretch=True)
    assert set(svc.planner.built) == {settings.step1_key, settings.step2_key, settings.stretch_key}
    same = svc.reconfigure(settings)
    assert same.rebuilt == () and settings.stretch_key in svc.planner.built
    svc.close()

