"""The closed-loop simulation: noise models, estimator, plant, controller, re-planning joins,
and ``ff-planner simulate``'s result file."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.chaser_state import ChaserState, momentum_of
from ff_planner.cli import main as cli_main
from ff_planner.errors import FFPlannerError, ScenarioError
from ff_planner.momentum import preload_base_velocity
from ff_planner.paths import config_dir
from ff_planner.sim import NOISE_MODELS, NoiseModel, SimSettings, load_noise
from ff_planner.sim.noise import Estimator
from ff_planner.sim.plant import ControllerGains, JointTrackingController, Plant
from ff_planner.sim.study import ScenarioRig
from ff_planner.target import quat_to_matrix
from ff_planner.tracking import Executing, Schedule, TrackingSettings, join_request

SC = config_dir() / "scenarios" / "paper_sc_target.yaml"


@pytest.fixture(scope="module")
def rig() -> ScenarioRig:
    return ScenarioRig(SC)


def test_the_default_noise_model_is_the_issues() -> None:
    m = NOISE_MODELS["default"]
    assert (m.initial_spin_rate, m.initial_attitude_deg, m.initial_position_m, m.initial_grasp_point_m) == (0.03, 2.0, 0.02, 0.01)
    assert (m.decay_time_s, m.estimate_rate_hz) == (3.0, 10.0)
    assert (m.noise_position_m, m.noise_attitude_deg, m.noise_spin_rate_deg_s, m.base_inertia_error) == (0.005, 0.2, 0.05, 0.05)


def test_a_noise_file_keeps_the_defaults_it_does_not_set_and_refuses_what_is_wrong(tmp_path) -> None:
    good = tmp_path / "quiet.yaml"
    good.write_text("noise_position_m: 0.001\nbase_inertia_error: -0.1\n")
    m = load_noise(str(good))
    assert m.name == "quiet" and m.noise_position_m == 0.001 and m.base_inertia_error == -0.1
    assert m.initial_attitude_deg == NoiseModel().initial_attitude_deg
    for text, field in [("noise_postion_m: 1\n", "noise_postion_m"), ("decay_time_s: 0\n", "decay_time_s"),
                        ("noise_position_m: -1\n", "noise_position_m"), ("base_inertia_error: 3\n", "base_inertia_error"),
                        ("estimate_rate_hz: .nan\n", "estimate_rate_hz"), ("- 1\n", "<top level>")]:
        bad = tmp_path / "bad.yaml"
        bad.write_text(text)
        with pytest.raises(ScenarioError, match=field):
            load_noise(str(bad))
    with pytest.raises(ScenarioError, match="neither a built-in"):
        load_noise("no_such_model")


@pytest.mark.slow
def test_estimates_carry_the_models_errors_decaying_and_in_the_plane(rig) -> None:
    truth = rig.nominal.target
    biased = NoiseModel(noise_position_m=0.0, noise_attitude_deg=0.0, noise_spin_rate_deg_s=0.0)
    est = Estimator(truth, biased, np.random.default_rng(0), planar=True)
    w = np.linalg.norm(truth.state.angular_velocity)
    for t in (0.0, 3.0):
        e, err = est.estimate(t)
        decay = math.exp(-t / 3.0)
        st = truth.state_at(t)
        assert np.linalg.norm(e.com_position - st.com_position) == pytest.approx(0.02 * decay, rel=1e-9)
        assert err.attitude_deg == pytest.approx(2.0 * decay, rel=1e-9)
        assert np.linalg.norm(e.angular_velocity) == pytest.approx(w * (1 + 0.03 * decay), rel=1e-9)
        # planar: nothing leaves the plane (the spin axis stays z, the position's z is kept)
        assert e.com_position[2] == pytest.approx(st.com_position[2])
        np.testing.assert_allclose(e.angular_velocity[:2], 0.0, atol=1e-15)
        np.testing.assert_allclose(quat_to_matrix(e.orientation)[:, 2], [0, 0, 1], atol=1e-12)
    exact = Estimator(truth, NOISE_MODELS["none"], np.random.default_rng(0), planar=True)
    e, _ = exact.estimate(1.3)
    np.testing.assert_allclose(e.com_position, truth.state_at(1.3).com_position, atol=1e-12)
    np.testing.assert_allclose(e.angular_velocity, truth.state_at(1.3).angular_velocity, atol=1e-15)


def test_the_plant_conserves_momentum_and_has_the_inertia_error_on_the_base_only(rig) -> None:
    chaser = rig.service.chaser
    q0 = rig.request.q0
    v0 = np.zeros(chaser.model.nv)
    v0[2] = -0.05
    plant = Plant(chaser, 0.05, q0, v0)
    assert plant.model.inertias[1].mass == chaser.model.inertias[1].mass
    np.testing.assert_allclose(plant.model.inertias[1].inertia, 1.05 * chaser.model.inertias[1].inertia)
    for k in range(2, chaser.model.njoints):
        assert plant.model.inertias[k] == chaser.model.inertias[k]
    data = plant.model.createData()

    def h() -> np.ndarray:
        import pinocchio as pin

        Ag = pin.computeCentroidalMap(plant.model, data, plant.q)
        P = Ag[:3] @ plant.v
        return np.concatenate([P, Ag[3:] @ plant.v + np.cross(data.com[0], P)])

    before = h()
    for _ in range(500):
        plant.step(np.array([1.0, -2.0, 0.5, 0.3]), 0.002)
    np.testing.assert_allclose(h(), before, atol=1e-9)
    assert abs(h()[5]) > 1.0
    # the planner's model, without the error, sees another momentum for the same state
    assert abs(momentum_of(chaser, plant.q, plant.v)[5] - h()[5]) > 1e-3


def test_the_controller_is_a_critically_damped_loop_on_the_floating_arm(rig) -> None:
    """A 0.1 mrad step on every joint (small enough to stay below the torque limits), no
    feed-forward, on the true (error-free) plant: the
    error decays as a critically damped loop of the stated bandwidth would,
    e(t) = e0 (1 + w t) exp(-w t), in every joint (the inertia-weighted law decouples them)."""
    chaser = rig.service.chaser
    q0 = rig.request.q0
    gains = ControllerGains.critically_damped(chaser, q0, bandwidth_hz=2.0)
    c = JointTrackingController(chaser, gains, np.full(4, 30.0))
    plant = Plant(chaser, 0.0, q0, np.zeros(chaser.model.nv))
    q_ref = q0[chaser.nq_base :] + 1e-4
    hold = (q_ref, np.zeros(4), np.zeros(4))
    w = 2 * math.pi * 2.0
    for _ in range(100):  # 0.2 s at 500 Hz
        plant.step(c.torque(plant.q, plant.v, hold), 0.002)
    e = q_ref - plant.q[chaser.nq_base :]
    expected = 1e-4 * (1 + w * 0.2) * math.exp(-w * 0.2)  # 0.0285 mrad
    np.testing.assert_allclose(e, expected, rtol=0.02)  # the zero-order hold: about 1 %
    # and the torques are clipped at the limits
    far = (q_ref + 10.0, np.zeros(4), np.zeros(4))
    assert np.all(np.abs(c.torque(plant.q, plant.v, far)) == 30.0)


def test_a_reference_holds_before_and_after_its_plan_and_a_tail_is_the_plan_later(rig) -> None:
    plan = rig.nominal
    ref = Executing(plan, 1.0)
    q, v, tau = ref.at(0.5)
    np.testing.assert_array_equal(q, plan.q_arm[0])
    assert not v.any() and not tau.any()
    q, v, tau = ref.at(1.0 + plan.tf + 1)
    np.testing.assert_array_equal(q, plan.q_arm[-1])
    t0 = 2.345
    tail = plan.tail(t0)
    assert tail.t[0] == 0.0 and tail.tf == pytest.approx(plan.tf - t0)
    qa, va, _, _ = plan.arm_at(np.array([t0, t0 + 1.0]))
    qt, vt, _, _ = tail.arm_at(np.array([0.0, 1.0]))
    np.testing.assert_allclose(qt, qa, atol=1e-9)
    np.testing.assert_allclose(vt, va, atol=1e-9)
    np.testing.assert_allclose(tail.target.grasp(0.0)[0], plan.target.grasp(t0)[0], atol=1e-9)
    with pytest.raises(FFPlannerError, match="outside"):
        plan.tail(plan.tf + 1)


def test_a_join_starts_on_the_executing_arm_with_the_measured_momentum_and_refuses_late_joins(rig) -> None:
    """``join_request``: the arm at the join is the executing trajectory's, the momentum the
    measured one (a chaser 3 % off the plan's momentum), t_f stays in the band around the
    executing contact; a join too near contact or before the measurement is refused."""
    chaser, plan = rig.service.chaser, rig.nominal
    executing = Executing(plan, 10.0)
    t_meas, t_join = 11.0, 11.3
    q_r, v_r, _ = executing.at(t_meas)
    nb = chaser.nv_base
    q_full = chaser.configuration(q_r)
    v_base = 1.03 * preload_base_velocity(chaser, q_full, plan.momentum.L_t)[:nb]  # the arm moving, the base 3 % off
    measured = ChaserState.checked(chaser, t_meas, q_full, np.concatenate([v_base, v_r]), "test")
    settings = TrackingSettings(tf_band_s=0.5, min_horizon_s=1.0)
    join = join_request(chaser, rig.request, executing, measured, t_join, plan.target.retimed(t_join - 10.0).state, settings)
    q_j, v_j, _ = executing.at(t_join)
    np.testing.assert_allclose(join.start.q[chaser.nq_base :], q_j, atol=1e-12)
    np.testing.assert_allclose(join.start.v[nb:], v_j, atol=1e-12)
    np.testing.assert_allclose(momentum_of(chaser, join.start.q, join.start.v), momentum_of(chaser, measured.q, measured.v), atol=1e-8)
    remaining = executing.end_s - t_join
    assert join.request.tf_min_s == pytest.approx(remaining - 0.5) and join.request.tf_max_s == pytest.approx(remaining + 0.5)
    assert join.warm_start.tf == pytest.approx(remaining)
    np.testing.assert_allclose(join.warm_start.q_arm[0], q_j, atol=1e-9)
    with pytest.raises(FFPlannerError, match="minimum horizon"):
        join_request(chaser, rig.request, executing, measured, executing.end_s - 0.9, plan.target.state, settings)
    with pytest.raises(FFPlannerError, match="later than the join"):
        join_request(chaser, rig.request, executing, measured, t_meas - 0.1, plan.target.state, settings)
    with pytest.raises(FFPlannerError, match="band"):
        TrackingSettings(tf_band_s=-1).checked()
    # a band of 0 (allowed) fixes t_f: a request the service takes (CaptureRequest.checked
    # refused t_f_min == t_f_max when it came in, which would have refused every such re-plan)
    fixed = join_request(chaser, rig.request, executing, measured, t_join, plan.target.state, TrackingSettings(tf_band_s=0.0))
    assert fixed.request.tf_min_s == fixed.request.tf_max_s == pytest.approx(remaining)
    assert fixed.request.checked() is fixed.request


def test_a_schedule_follows_each_trajectory_from_its_start_and_forgets_the_ones_left(rig) -> None:
    """Two trajectories sent, the second taking over at t = 12 s: before then the arm is on
    the first (not held at the second's start), after it on the second; once the second has
    started, adding a third drops the first."""
    plan = rig.nominal
    first = Executing(plan, 10.0)
    second = Executing(plan.tail(2.0), 12.0)  # the same motion, re-timed: continuous at 12 s
    schedule = Schedule((first,)).then(second, now_s=11.0)
    assert schedule.entries == (first, second)
    for t in (10.5, 11.9, 12.0, 13.0):
        np.testing.assert_allclose(schedule.at(t)[0], first.at(t)[0], atol=1e-9)
    assert schedule.active(11.9) is first and schedule.active(12.0) is second
    assert schedule.end_s == pytest.approx(second.end_s) and schedule.latest is second
    third = Executing(plan.tail(3.0), 13.0)
    assert schedule.then(third, now_s=12.5).entries == (second, third)
    assert schedule.then(third, now_s=11.5).entries == (first, second, third)
    with pytest.raises(FFPlannerError, match="at least one"):
        Schedule(())


@pytest.mark.slow
def test_without_errors_the_loop_captures_where_the_plan_says(rig) -> None:
    """No estimate or model error: the controller follows a verified plan on the same model,
    so contact is as close as the plan's own re-simulation (a check of the loop itself)."""
    r = rig.run(NOISE_MODELS["none"], SimSettings(tracking_rate_hz=0.0), seed=0)
    assert r.contact is not None
    assert r.contact.position_error_m < 1e-3
    assert r.contact.velocity_error_mps < 1e-3
    assert r.contact.axis_error_deg < 0.1


@pytest.mark.slow
def test_tracking_joins_every_plan_without_a_jump_and_keeps_the_contact_time_in_its_band(rig) -> None:
    settings = SimSettings(tracking_rate_hz=2.0)
    r = rig.run(load_noise("default"), settings, seed=1)
    assert r.contact is not None
    used = [p for p in r.replans if p.used]
    assert len(used) >= 10
    contact = used[0].contact_time_s
    for p in used[1:]:
        assert p.join_jump_rad <= 1e-6 and p.join_jump_rad_s <= 1e-4
        assert abs(p.contact_time_s - contact) <= settings.tf_band_s + 1e-6  # IPOPT keeps bounds to ~1e-8 relative
        contact = p.contact_time_s
    assert r.contact.time_s == pytest.approx(contact, abs=1e-9)


@pytest.mark.slow
def test_mujoco_and_pinocchio_plants_agree_before_contact(rig) -> None:
    """Issue #25: the same run (default noise, its 5 % base inertia error, seed 2, one plan) on
    the Pinocchio plant and on MuJoCo (which reads the URDF itself): contact within 1 mm and
    1 mm/s of each other, and the tool-to-grasp distance alike all the way (measured through
    ``ff-planner simulate`` with tracking at 2 Hz, seed 0: 1.2e-10 m apart on S/C, 2.6e-10 m and
    2.3e-9 m/s on Vega). Each result says its engine."""
    runs = {e: rig.run(load_noise("default"), SimSettings(tracking_rate_hz=0.0, engine=e), seed=2) for e in ("pinocchio", "mujoco")}
    a, b = runs["pinocchio"], runs["mujoco"]
    assert a.contact is not None and b.contact is not None
    assert a.contact.position_error_m > 1e-3  # the noise is there: the engines agree on a miss
    assert abs(a.contact.position_error_m - b.contact.position_error_m) < 1e-3
    assert abs(a.contact.velocity_error_mps - b.contact.velocity_error_mps) < 1e-3
    gap = np.abs(np.array(a.series["tool_to_grasp_m"]) - np.array(b.series["tool_to_grasp_m"]))
    assert gap.size > 100 and float(np.max(gap)) < 1e-6
    assert (a.to_dict()["settings"]["engine"], b.to_dict()["settings"]["engine"]) == ("pinocchio", "mujoco")


def test_bad_simulation_settings_are_refused() -> None:
    with pytest.raises(FFPlannerError, match="latency"):
        SimSettings(tracking_rate_hz=5.0, latency_s=0.3).checked()
    with pytest.raises(FFPlannerError, match="tracking rate"):
        SimSettings(tracking_rate_hz=-1.0).checked()


@pytest.mark.slow
def test_ff_planner_simulate_writes_the_result_file(tmp_path: Path, capsys) -> None:
    out = tmp_path / "result.json"
    rc = cli_main(["simulate", "--scenario", str(SC), "--tracking-rate-hz", "0", "--seed", "4", "--output", str(out), "--quiet"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert data["schema"] == "ff_planner.sim/2"
    for key in ("position_error_m", "velocity_error_mps", "axis_error_deg", "time_s"):
        assert math.isfinite(data["contact"][key])
    assert data["noise"]["name"] == "default" and len(data["replans"]) == 1
    assert len(data["series"]["t"]) == len(data["series"]["predicted_miss_m"]) > 100
    assert "open loop" in capsys.readouterr().out
    assert cli_main(["simulate", "--scenario", str(SC), "--seed", "-1", "--output", str(out), "--quiet"]) == 2


@pytest.mark.slow
def test_gains_sized_on_the_floating_base_inertia_do_not_chatter(monkeypatch) -> None:
    """Vega, no errors, open loop: the feed-forward alone stays below the limits, so the
    feedback must too. Per-joint gains sized on the fixed-base inertia M_mm (up to 2x too
    stiff for the joints near the base) made 72 % of the control steps hit a torque limit
    here; the diagonal law chatters on noisy plans (``ff_planner.sim.plant``)."""
    import ff_planner.sim.plant as plant

    raw: list[float] = []
    original = plant.JointTrackingController.torque

    def spy(self, q, v, ref):
        raw.append(float(np.max(np.abs(ref[2] + self.feedback(q, v, ref)) / self.tau_limit)))
        return original(self, q, v, ref)

    monkeypatch.setattr(plant.JointTrackingController, "torque", spy)
    vega = ScenarioRig(config_dir() / "scenarios" / "paper_vega_rb.yaml")
    r = vega.run(NOISE_MODELS["none"], SimSettings(tracking_rate_hz=0.0), seed=0)
    assert r.contact is not None and r.contact.position_error_m < 1e-3
    assert max(raw) < 0.95  # never at a limit
    chaser = vega.service.chaser
    fixed_base = np.diag(pin.crba(chaser.model, chaser.model.createData(), vega.request.q0))[chaser.nv_base :]
    gains = ControllerGains.critically_damped(chaser, vega.request.q0)
    assert gains.kp[0] < 0.7 * fixed_base[0] * (2 * math.pi * 2.0) ** 2
