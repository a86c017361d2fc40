"""The MuJoCo plant (``ff_planner.sim.mujoco_plant``, issue #25): an independent engine that
reads the chaser's URDF itself. It must move as the Pinocchio plant does (same state, same
torques), keep Pinocchio's state conventions both ways, compute the same momentum, and
refuse bad settings."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.errors import ModelError, SettingsError
from ff_planner.model import load_chaser
from ff_planner.paths import config_dir
from ff_planner.sim import SimSettings
from ff_planner.sim.mujoco_plant import MujocoPlant, mujoco_model
from ff_planner.sim.plant import Plant, floating_arm_inertia

CHASERS = {"planar": "chaser_planar.urdf", "free_flyer": "chaser_3d.urdf"}


@pytest.fixture(scope="module", params=sorted(CHASERS))
def chaser(request):
    return load_chaser(config_dir() / "urdf" / CHASERS[request.param], request.param, "grasp_tool")


def _state(chaser, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A state away from every special pose: the base turned (planar yaw 0.4 rad, or a random
    attitude), the arm within +-0.5 rad, every velocity up to 0.02 (m or rad)/s."""
    m = chaser.model
    rng = np.random.default_rng(seed)
    q = pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq))
    if chaser.planar:
        q[2:4] = np.cos(0.4), np.sin(0.4)
    q[chaser.nq_base :] = rng.uniform(-0.5, 0.5, m.nq - chaser.nq_base)
    return q, rng.uniform(-0.02, 0.02, m.nv)


def _drive(plants, chaser, q, seconds: float = 2.0, dt: float = 0.002) -> None:
    """The same torques into every plant: each joint a sine of amplitude 5 % of its
    floating-base inertia (rad/s^2 of about 0.05: the arm stays inside its ranges)."""
    amplitude = 0.05 * np.diag(floating_arm_inertia(chaser, q))
    n = len(chaser.arm_joint_names)
    for k in range(round(seconds / dt)):
        tau = amplitude * np.sin(0.5 * k * dt + np.arange(n))
        for p in plants:
            p.step(tau, dt)


def _momentum_about_origin(chaser, q, v) -> np.ndarray:
    m = chaser.model
    d = m.createData()
    pin.computeCentroidalMomentum(m, d, q, v)
    h = np.array(d.hg.vector)
    c = pin.centerOfMass(m, d, q)
    return np.concatenate([h[:3], h[3:] + np.cross(c, h[:3])])


def test_the_state_goes_in_and_out_in_pinocchios_conventions(chaser) -> None:
    q, v = _state(chaser, 3)
    plant = MujocoPlant(chaser, 0.0, q, v)
    np.testing.assert_allclose(plant.q, q, atol=1e-12)
    np.testing.assert_allclose(plant.v, v, atol=1e-12)
    placement = plant.tool()[0]
    d = chaser.model.createData()
    pin.framesForwardKinematics(chaser.model, d, q)
    expected = d.oMf[chaser.grasp_frame_id()]
    np.testing.assert_allclose(placement.translation, expected.translation, atol=1e-9)
    np.testing.assert_allclose(placement.rotation, expected.rotation, atol=1e-9)


def test_mujoco_moves_the_chaser_as_pinocchio_does(chaser) -> None:
    """2 s of torques from a turned, moving state, both engines at their own RK4 (MuJoCo 1 ms,
    Pinocchio one 2 ms step): the grasp frame within 1 micrometre and 1 micrometre/s, the
    base's model error applied alike. Measured: 1.6e-10 m (planar) and 5.3e-10 m (3D) after 5 s."""
    q, v = _state(chaser, 1)
    pinocchio_plant, mujoco_plant = Plant(chaser, 0.1, q, v), MujocoPlant(chaser, 0.1, q, v)
    _drive([pinocchio_plant, mujoco_plant], chaser, q)
    (pa, va), (pb, vb) = pinocchio_plant.tool(), mujoco_plant.tool()
    assert np.linalg.norm(pa.translation - pb.translation) < 1e-6
    assert np.linalg.norm(va.linear - vb.linear) < 1e-6 and np.linalg.norm(va.angular - vb.angular) < 1e-6
    assert np.max(np.abs(pin.difference(chaser.model, pinocchio_plant.q, mujoco_plant.q))) < 1e-8
    assert np.max(np.abs(pinocchio_plant.v - mujoco_plant.v)) < 1e-8
    assert mujoco_plant.t == pytest.approx(2.0)


def test_a_model_error_shows_in_the_comparison(chaser) -> None:
    """The comparison can fail: MuJoCo with the base 10 % stiffer to turn than Pinocchio's moves
    the grasp frame measurably apart (the base turns less under the arm's reaction)."""
    q, v = _state(chaser, 1)
    pinocchio_plant, mujoco_plant = Plant(chaser, 0.0, q, v), MujocoPlant(chaser, 0.1, q, v)
    _drive([pinocchio_plant, mujoco_plant], chaser, q)
    assert np.linalg.norm(pinocchio_plant.tool()[0].translation - mujoco_plant.tool()[0].translation) > 1e-5


def test_mujocos_momentum_is_pinocchios_and_the_arm_keeps_it(chaser) -> None:
    """(P, L) about the world origin from MuJoCo's subtree momenta equals Pinocchio's
    centroidal momentum moved to the origin (a check of the velocity conversions), and the
    arm's torques, internal, leave it unchanged (1e-9 relative)."""
    q, v = _state(chaser, 2)
    plant = MujocoPlant(chaser, 0.0, q, v)
    before = plant.momentum()
    np.testing.assert_allclose(before, _momentum_about_origin(chaser, q, v), atol=1e-10 * np.linalg.norm(before))
    _drive([plant], chaser, q, seconds=1.0)
    assert np.linalg.norm(plant.momentum() - before) <= 1e-9 * np.linalg.norm(before)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"timestep_s": 0.0}, "timestep_s"), ({"timestep_s": 0.05}, "timestep_s"), ({"base_inertia_error": -1.0}, "base_inertia_error")],
)
def test_bad_plant_settings_are_refused_naming_them(kwargs, field) -> None:
    chaser = load_chaser(config_dir() / "urdf" / CHASERS["planar"], "planar", "grasp_tool")
    with pytest.raises(ModelError, match=field):
        mujoco_model(chaser, **kwargs)


def test_the_simulation_refuses_an_unknown_engine() -> None:
    with pytest.raises(SettingsError, match="engine must be one of"):
        SimSettings(engine="bullet").checked()
    assert SimSettings(engine="mujoco").checked().engine == "mujoco"


def test_ff_planner_simulate_refuses_an_unknown_engine(tmp_path, capsys) -> None:
    from ff_planner.cli import main as cli_main

    scenario = config_dir() / "scenarios" / "paper_sc_target.yaml"
    with pytest.raises(SystemExit) as exc:
        cli_main(["simulate", "--scenario", str(scenario), "--engine", "bullet", "--output", str(tmp_path / "r.json")])
    assert exc.value.code == 2
    assert "invalid choice: 'bullet'" in capsys.readouterr().err


def test_through_capture_takes_mujoco_unless_told_pinocchio(tmp_path, capsys) -> None:
    """``--through-capture`` alone runs on MuJoCo (the engine with the target and the grip); with
    ``--engine pinocchio`` it is refused naming why. (A missing noise file stops both runs right
    after the settings are checked, before any planning.)"""
    from ff_planner.cli import main as cli_main

    scenario = config_dir() / "scenarios" / "paper_sc_target.yaml"
    base = ["simulate", "--scenario", str(scenario), "--noise", str(tmp_path / "missing.yaml"), "--through-capture", "--quiet"]
    assert cli_main([*base, "--engine", "pinocchio", "--output", str(tmp_path / "a.json")]) == 2
    assert "through_capture needs engine 'mujoco'" in capsys.readouterr().err
    assert cli_main([*base, "--output", str(tmp_path / "b.json")]) == 2
    err = capsys.readouterr().err
    assert "through_capture needs engine" not in err and "missing.yaml" in err, err
