"""Through capture in MuJoCo (``ff_planner.sim.capture``, issue #25): the grip closes inside
its envelope only, the locked stack keeps its momentum, and the paper's method leaves the
stack (nearly) at rest where the naive approach leaves it the target's |L_t|."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.errors import ModelError, SettingsError
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.sim import NOISE_MODELS, SimSettings
from ff_planner.sim.capture import CaptureSettings
from ff_planner.sim.mujoco_plant import mujoco_model
from ff_planner.sim.study import ScenarioRig

SC = config_dir() / "scenarios" / "paper_sc_target.yaml"
L_T_SC = 579.28 * math.radians(5.0)  # |L_t| of the paper's S/C target, N m s


@pytest.fixture(scope="module")
def rig() -> ScenarioRig:
    return ScenarioRig(SC)


def _run(rig: ScenarioRig, **kw):
    settings = SimSettings(tracking_rate_hz=0.0, engine="mujoco", through_capture=True, **kw)
    return rig.run(NOISE_MODELS["none"], settings, seed=0)


@pytest.fixture(scope="module")
def method(rig):
    return _run(rig)


WHEEL_NM = 2.0
"""The tests' reaction wheels: ten times the default torque, so the naive stack stops in ~25 s."""


@pytest.fixture(scope="module")
def naive(rig):
    return _run(rig, approach="naive", capture=CaptureSettings(wheel_torque_nm=WHEEL_NM))


@pytest.mark.slow
def test_the_methods_locked_stack_is_at_rest_and_keeps_its_momentum(method) -> None:
    """S/C, no estimate error: the grip closes (tool within 0.1 mm of MuJoCo's own target's
    grasp point), the joints lock within 20 s, the stack turns at most 0.05 deg/s (measured
    1.3e-7), its momentum about the origin drifts less than 1e-6 of |L_t| (measured 7e-9) and
    the attitude control has almost nothing to absorb (measured 3e-5 N m s)."""
    c, p = method.capture, method.post_capture
    assert c is not None and c.success and c.position_error_m < 1e-4, c
    assert p is not None
    assert p.stack_rate_deg_s <= 0.05 and p.base_rate_deg_s <= 0.05  # as one body, and the base's own at the end
    assert p.momentum_drift <= 1e-6
    assert p.momentum_to_absorb_nms <= 1e-3 * L_T_SC
    assert p.joints_settled_s < p.duration_s  # settled before the end
    # locking sufficed: the wheels, if the base's own residual rate (1.9e-3 deg/s measured on one
    # plan, 2026-12-24) is over their 1e-3 deg/s rest bar, take at most 0.1 % of |L_t| (the naive
    # approach leaves them |L_t|) within a second
    ac = p.attitude_control
    assert ac is None or (ac.absorbed_nms <= 1e-3 * L_T_SC and ac.time_s <= 1.0), ac
    assert p.stabilisation_time_s == (p.joints_settled_s if ac is None else p.duration_s + ac.time_s)
    assert p.peak_joint_torque_nm <= 30.0 + 1e-9
    data = method.to_dict()
    assert set(data["capture"]) >= {"success", "time_s", "impulse_ns", "peak_force_n"}
    assert set(data["post_capture"]) >= {
        "stack_rate_deg_s",
        "peak_joint_torque_nm",
        "base_attitude_excursion_deg",
        "momentum_to_absorb_nms",
        "stabilisation_time_s",
        "joints_back_driven",
        "joints_settled_s",
        "attitude_control",
    }


@pytest.mark.slow
def test_the_naive_approach_leaves_the_stack_the_targets_momentum(method, naive) -> None:
    """No pre-load, the torques alone: the locked stack keeps |L_t| (within 1 %), and its base,
    once the joints have stopped, turns at |L_t| / I_stack (within 5 %; measured 0.2 %); the
    method's stack turns at most 10 % as fast."""
    p = naive.post_capture
    assert naive.capture is not None and naive.capture.success and p is not None
    assert p.momentum_to_absorb_nms == pytest.approx(L_T_SC, rel=0.01) and p.momentum_drift <= 1e-6
    assert method.post_capture is not None
    assert method.post_capture.stack_rate_deg_s <= 0.1 * p.stack_rate_deg_s
    assert p.joints_settled_s < p.duration_s
    assert p.base_rate_deg_s == pytest.approx(math.degrees(L_T_SC / p.stack_inertia_kgm2), rel=0.05)


@pytest.mark.slow
def test_the_wheels_absorb_the_naive_stacks_momentum_in_the_time_their_torque_needs(naive) -> None:
    """The attitude control after the naive lock: the wheels take |L_t| (within 1 %), no faster
    than their torque allows (|L_t| / tau_max; measured 26.4 s against 25.3 s, the linear tail),
    and stack and wheels together keep their momentum (1e-6)."""
    p = naive.post_capture
    assert p is not None and p.attitude_control is not None
    a = p.attitude_control
    assert a.time_s is not None and not a.saturated and a.reason == "", a.reason
    assert a.absorbed_nms == pytest.approx(L_T_SC, rel=0.01)
    assert L_T_SC / WHEEL_NM <= a.time_s <= 1.2 * L_T_SC / WHEEL_NM
    assert a.final_rate_deg_s < 0.001 and a.momentum_drift <= 1e-6
    assert 0.0 < a.peak_lock_torque_nm <= 30.0 and a.lock_within_limits  # the locks pass the wheels' torque on
    assert p.stabilisation_time_s == pytest.approx(p.duration_s + a.time_s)
    # the wheels end with what the stack had (L_stack + R h_w is conserved)
    stack0 = sum(a.series[f"L_{part}_nms"][0] for part in ("base", "arm", "target"))
    assert a.series["L_wheels_nms"][-1] == pytest.approx(stack0, rel=0.02)


@pytest.mark.slow
def test_wheels_that_saturate_leave_the_stack_turning_and_say_so(rig) -> None:
    r = _run(rig, approach="naive", capture=CaptureSettings(lock_time_s=6.0, wheel_torque_nm=WHEEL_NM, wheel_momentum_nms=10.0))
    p = r.post_capture
    assert p is not None and p.attitude_control is not None
    a = p.attitude_control
    assert a.saturated and a.time_s is None and p.stabilisation_time_s is None
    assert "the wheels saturate at 10 N m s" in a.reason, a.reason
    assert a.peak_wheel_momentum_nms == pytest.approx(10.0)
    assert r.to_dict()["post_capture"]["stabilisation_time_s"] is None


@pytest.mark.slow
def test_a_drifting_targets_stack_is_at_rest_with_the_stack_preload(tmp_path) -> None:
    """Issue #25 item 6: the paper's S/C target drifting 3 cm/s towards the chaser (y). Pre-loaded
    against L_t about the stack's centre of mass (the default), the locked stack turns at most
    0.05 deg/s (measured 1e-7) and leaves the attitude control under 1e-3 of |L_t|; pre-loaded
    against L_t about the origin it keeps |c_s x m_t v_t| (measured 5.06 N m s, 0.021 deg/s)."""
    text = SC.read_text().replace("com_velocity: [0.0, 0.0, 0.0]", "com_velocity: [0.0, 0.03, 0.0]")
    assert "com_velocity: [0.0, 0.03, 0.0]" in text
    drifting = tmp_path / "sc_drifting.yaml"
    drifting.write_text(text)
    rig = ScenarioRig(drifting)
    lock = CaptureSettings(lock_time_s=8.0)
    stack = _run(rig, capture=lock)
    origin = _run(rig, capture=lock, preload_reference="origin")
    for r in (stack, origin):
        assert r.capture is not None and r.capture.success and r.post_capture is not None, r.capture
        assert r.post_capture.momentum_drift <= 1e-6
    target = rig.nominal.target
    chaser = rig.service.chaser
    c_c = np.array(pin.centerOfMass(chaser.model, chaser.model.createData(), np.asarray(rig.request.q0, dtype=float)))
    m_t, M_c = target.body.mass, chaser.total_mass
    c_s = (M_c * c_c + m_t * np.asarray(target.state.com_position)) / (M_c + m_t)
    leftover = abs(float(np.cross(c_s, m_t * np.asarray(target.state.com_velocity))[2]))
    assert leftover > 0.05 * L_T_SC  # the drift matters here
    assert stack.post_capture is not None and origin.post_capture is not None
    assert stack.post_capture.stack_rate_deg_s <= 0.05
    assert stack.post_capture.momentum_to_absorb_nms <= 1e-3 * L_T_SC
    assert origin.post_capture.momentum_to_absorb_nms == pytest.approx(leftover, rel=0.02)
    assert origin.post_capture.stack_rate_deg_s > 100 * stack.post_capture.stack_rate_deg_s


@pytest.mark.slow
def test_a_tool_outside_the_envelope_is_not_gripped(rig) -> None:
    r = _run(rig, capture=CaptureSettings(position_tolerance_m=1e-7, lock_time_s=1.0))
    assert r.capture is not None and not r.capture.success and r.post_capture is None
    assert "from the grasp point at contact (envelope 0.0001 mm" in r.capture.reason, r.capture.reason


@pytest.mark.slow
def test_a_simulation_that_diverges_stops_with_the_reason(rig, monkeypatch) -> None:
    """Item 7: a state that turns non-finite after the grip stops the run naming when (no NaN
    reaches a result)."""
    from ff_planner.sim.mujoco_plant import MujocoPlant, SimulationDiverged

    close = MujocoPlant.close_grip

    def close_and_break(self: MujocoPlant) -> None:
        close(self)
        self.data.qvel[0] = math.nan

    monkeypatch.setattr(MujocoPlant, "close_grip", close_and_break)
    with pytest.raises(SimulationDiverged, match=r"capture: 0\.000 s after contact \(step 0\): MuJoCo: the simulation diverged between"):
        _run(rig, capture=CaptureSettings(lock_time_s=1.0))


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"through_capture": True}, "through_capture needs engine 'mujoco'"),
        ({"approach": "sideways"}, "approach must be one of"),
        ({"engine": "mujoco", "capture": CaptureSettings(position_tolerance_m=0.0)}, "position_tolerance_m"),
        ({"engine": "mujoco", "capture": CaptureSettings(lock_time_s=0.1)}, "lock_time_s"),
        ({"engine": "mujoco", "capture": CaptureSettings(wheel_torque_nm=0.0)}, "wheel_torque_nm"),
        ({"engine": "mujoco", "capture": CaptureSettings(wheel_momentum_nms=-1.0)}, "wheel_momentum_nms"),
        ({"engine": "mujoco", "capture": CaptureSettings(rest_rate_deg_s=math.nan)}, "rest_rate_deg_s"),
        ({"engine": "mujoco", "capture": CaptureSettings(acs_max_s=1e5)}, "acs_max_s"),
        ({"engine": "mujoco", "capture": CaptureSettings(attitude_control="yes")}, "attitude_control"),  # type: ignore[arg-type]
        ({"preload_reference": "centre"}, "preload_reference must be one of"),
    ],
)
def test_bad_capture_settings_are_refused_naming_them(kw, match) -> None:
    with pytest.raises(SettingsError, match=match):
        SimSettings(**kw).checked()


def test_a_target_with_products_of_inertia_is_refused_by_the_mujoco_plant() -> None:
    from ff_planner.scenario import load_scenario, request_from_scenario

    sc = load_scenario(SC)
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    body = request_from_scenario(sc, chaser).target_body
    tilted = dataclasses.replace(body, inertia=np.array([[579.28, 10.0, 0.0], [10.0, 579.28, 0.0], [0.0, 0.0, 579.28]]))
    with pytest.raises(ModelError, match="must be diagonal"):
        mujoco_model(chaser, target=tilted)
