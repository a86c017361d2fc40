"""Step 1's first guesses (``ff_planner.ocp.first_guess``): the reaching guess brings the tool
to the grasp feature at t_f, where coasting leaves it far away; the arm's path is at rest at
both ends; the base follows the conserved momentum; the IK finds a pose it was given."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.model import load_chaser
from ff_planner.ocp.first_guess import coasting_states, reach_configuration, reaching_states
from ff_planner.paths import config_dir
from ff_planner.planner import Planner
from ff_planner.scenario import load_scenario, request_from_scenario

SCENARIOS = config_dir() / "scenarios"


def _setup(name: str):
    sc = load_scenario(SCENARIOS / f"{name}.yaml")
    chaser = load_chaser(sc.chaser.urdf, sc.chaser.root_joint, sc.chaser.grasp_frame)
    planner = Planner(chaser, nlp_cache=False)
    prep = planner.prepare(request_from_scenario(sc, chaser))
    return planner.problem, prep


def _tool_and_grasp(problem, X: np.ndarray, p: np.ndarray, tf: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    ch = problem.chaser
    m, d = ch.model, ch.model.createData()
    q = np.asarray(problem.configuration(X[:, -1], p).full()).ravel()
    pin.framesForwardKinematics(m, d, q)
    M = d.oMf[ch.grasp_frame_id()]
    g, _v, a, _w = (np.asarray(x.full()).ravel() for x in problem.target_grasp(tf, tf, p))
    return M.translation, M.rotation[:, 1], g, a


@pytest.mark.parametrize("name", ["paper_vega_rb", "vega_nutating_3d"])
def test_the_reaching_guess_ends_at_the_grasp_feature_and_coasting_does_not(name: str) -> None:
    problem, prep = _setup(name)
    tf = 5.0
    times = np.linspace(0.0, tf, 21)
    X = reaching_states(problem, prep.x0, prep.p_target, times)
    tool, y_tool, g, a = _tool_and_grasp(problem, X, prep.p_target, tf)
    # three rounds of (path -> base pose -> IK): the base's answer to the arm is taken in
    assert np.linalg.norm(tool - g) < 0.05, np.linalg.norm(tool - g)
    assert y_tool @ a > 0.99
    np.testing.assert_allclose(X[:, 0], prep.x0, atol=1e-12)
    lay = problem.layout
    np.testing.assert_allclose(X[lay.arm_v, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose(X[lay.arm_v, -1], 0.0, atol=1e-9)  # at rest at both ends
    # the chaser's momentum is the conserved one at every node: the base follows the arm
    from ff_planner.momentum import momentum_split
    from ff_planner.ocp.problem import TargetParameters

    rows, n0 = problem.chaser.momentum_rows, TargetParameters.SIZE_FIXED
    h0 = prep.p_target[n0 : n0 + len(rows)]
    for k in (5, 12, 20):
        q = np.asarray(problem.configuration(X[:, k], prep.p_target).full()).ravel()
        v = np.asarray(problem.velocity(X[:, k], prep.p_target).full()).ravel()
        s = momentum_split(problem.chaser, q, v)
        np.testing.assert_allclose(np.concatenate([s.P, s.L])[rows], h0, atol=1e-8)
    coast = coasting_states(problem, prep.x0, prep.p_target, times)
    tool_c, _, _, _ = _tool_and_grasp(problem, coast, prep.p_target, tf)
    assert np.linalg.norm(tool_c - g) > 0.5  # the guess it replaces starts far off


def test_reach_configuration_finds_a_pose_it_was_given_and_is_best_effort_beyond_reach() -> None:
    problem, _prep = _setup("vega_nutating_3d")
    ch = problem.chaser
    m, d = ch.model, ch.model.createData()
    q_goal = ch.configuration(np.radians([20.0, -40.0, 60.0, 10.0, -30.0, 15.0]))
    pin.framesForwardKinematics(m, d, q_goal)
    M = d.oMf[ch.grasp_frame_id()]
    start = ch.configuration(np.radians([0.0, -60.0, 45.0, 15.0, 0.0, 0.0]))
    phi = reach_configuration(problem, start, M.translation, M.rotation[:, 1])
    q = ch.configuration(phi)
    pin.framesForwardKinematics(m, d, q)
    assert np.linalg.norm(d.oMf[ch.grasp_frame_id()].translation - M.translation) < 1e-4
    assert d.oMf[ch.grasp_frame_id()].rotation[:, 1] @ M.rotation[:, 1] > 1 - 1e-6
    # 20 m away: no configuration reaches; the closest found is returned, within the limits
    far = reach_configuration(problem, start, np.array([0.0, 20.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    assert np.all(far >= ch.q_arm_lower) and np.all(far <= ch.q_arm_upper)
    pin.framesForwardKinematics(m, d, ch.configuration(far))
    assert np.linalg.norm(d.oMf[ch.grasp_frame_id()].translation - [0.0, 20.0, 0.0]) > 10.0


def test_guesses_at_many_t_f_share_one_march_and_chunks_and_padding_change_nothing() -> None:
    """Coasting guesses at 40 t_f guesses from 1 to 60 s (RK4 steps of at most 0.1 s: 10 to
    600 steps) build one mapped march (``MARCH_CHUNK`` steps, called as often as needed; one
    per step count leaked ~0.7 MB per t_f once), and a chunked, padded march's states equal an
    unpadded RK4 march step by step (zero-length steps change nothing)."""
    from ff_planner.ocp import first_guess as fg

    problem, prep = _setup("paper_sc_target")
    fg._MARCHES.clear()
    for tf in np.linspace(1.0, 60.0, 40):
        coasting_states(problem, prep.x0, prep.p_target, np.linspace(0.0, tf, 21))
    assert len(fg._MARCHES) == 1
    chunk = fg.MARCH_CHUNK
    assert fg.march_steps(1) == chunk and fg.march_steps(chunk + 1) == 2 * chunk and fg.march_steps(2 * chunk) == 2 * chunk
    times = np.linspace(0.0, 2.3 + chunk * 0.1, 24 + chunk)  # 23 + chunk steps of 0.1 s: two chunks, padded
    X = coasting_states(problem, prep.x0, prep.p_target, times)
    f = problem.dynamics
    x, u = prep.x0.copy(), np.zeros(problem.layout.nu)
    for k in range(1, len(times)):
        h = times[k] - times[k - 1]
        k1 = np.asarray(f(x, u, prep.p_target).full()).ravel()
        k2 = np.asarray(f(x + h / 2 * k1, u, prep.p_target).full()).ravel()
        k3 = np.asarray(f(x + h / 2 * k2, u, prep.p_target).full()).ravel()
        k4 = np.asarray(f(x + h * k3, u, prep.p_target).full()).ravel()
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(X[:, k], x, rtol=0, atol=1e-9)  # round-off over 87 steps of a swinging arm: 1.3e-10
