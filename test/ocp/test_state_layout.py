"""The OCP state's map to Pinocchio (``ff_planner.ocp.state``): the free flyer's base is a
tangent increment xi from a reference pose, q = M_ref (+) xi, and ds/dt moves q along v.

Checked against numeric Pinocchio: q(s + h ds/dt) (+-) against integrate(q(s), +-h v), a
central difference (error O(h^2)), at xi = 0 (the start), at a small and at a large rotation
(2.6 rad); the inverse map s_of_q round-trips; and the raw twist in place of ds/dt (what a
wrong kinematics would be) is told apart by the same check.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from ff_planner.ocp.state import StateLayout


@pytest.fixture(scope="module")
def layout_3d() -> StateLayout:
    from ff_planner.model import load_chaser
    from ff_planner.paths import config_dir

    return StateLayout(load_chaser(config_dir() / "urdf" / "chaser_3d.urdf", "free_flyer", "grasp_tool"))


@pytest.fixture(scope="module")
def maps(layout_3d: StateLayout) -> tuple[ca.Function, ca.Function]:
    lay = layout_3d
    s = ca.SX.sym("s", lay.ns)
    v = ca.SX.sym("v", lay.nv)
    ref = ca.SX.sym("ref", lay.n_reference)
    q_of = ca.Function("q_of", [s, ref], [lay.q_of(s, ref)])
    sdot = ca.Function("sdot", [s, v, ref], [lay.sdot(s, v, ref)])
    return q_of, sdot


def _reference() -> np.ndarray:
    quat = pin.Quaternion(pin.rpy.rpyToMatrix(0.4, -1.1, 2.7)).coeffs()  # x y z w
    return np.concatenate([[0.3, -0.2, 0.1], quat])


def _state(layout: StateLayout, rng: np.random.Generator, xi: np.ndarray) -> np.ndarray:
    return np.concatenate([xi, rng.uniform(-1.0, 1.0, layout.chaser.n_arm)])


XIS = {
    "at the reference": np.zeros(6),
    "small": np.array([0.02, -0.01, 0.03, 0.01, -0.02, 0.015]),
    "large rotation": np.array([0.5, -0.3, 0.2, 1.5, -1.2, 1.6]),  # |rotation| 2.55 rad
}


@pytest.mark.parametrize("name", list(XIS))
def test_the_state_kinematics_move_q_along_the_twist(layout_3d, maps, name: str) -> None:
    q_of, sdot = maps
    rng = np.random.default_rng(7)
    ref = _reference()
    s = _state(layout_3d, rng, XIS[name])
    v = rng.normal(size=layout_3d.nv)
    q = np.asarray(q_of(s, ref)).ravel()
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=1e-12)
    ds = np.asarray(sdot(s, v, ref)).ravel()
    model = layout_3d.chaser.model
    h = 1e-4
    # central difference in the tangent space: (q(s + h ds) (-) q(s - h ds)) / 2h = v + O(h^2)
    moved = pin.difference(model, np.asarray(q_of(s - h * ds, ref)).ravel(), np.asarray(q_of(s + h * ds, ref)).ravel()) / (2 * h)
    np.testing.assert_allclose(moved, v, atol=1e-6)
    # the inverse map
    np.testing.assert_allclose(layout_3d.s_of_q(q, ref), s, atol=1e-10)


def test_the_raw_twist_as_ds_dt_is_told_apart(layout_3d, maps) -> None:
    """The check above can fail: xi's rate is not the base twist once the base has turned."""
    q_of, _ = maps
    rng = np.random.default_rng(3)
    ref = _reference()
    s = _state(layout_3d, rng, XIS["large rotation"])
    v = rng.normal(size=layout_3d.nv)
    wrong = v.copy()  # ds/dt = (v_b, dphi): the exp6 Jacobian left out
    h = 1e-4
    model = layout_3d.chaser.model
    moved = pin.difference(model, np.asarray(q_of(s - h * wrong, ref)).ravel(), np.asarray(q_of(s + h * wrong, ref)).ravel()) / (2 * h)
    assert np.linalg.norm(moved - v) > 0.1


def test_sampled_poses_map_back_to_the_state(layout_3d, maps) -> None:
    """x_of_samples (warm starts from plan files) inverts sampling: a base that turns 2.5 rad
    from the reference along a path comes back as the same increments."""
    q_of, _ = maps
    rng = np.random.default_rng(11)
    ref = _reference()
    n_arm = layout_3d.chaser.n_arm
    S = np.array([_state(layout_3d, rng, a * XIS["large rotation"]) for a in np.linspace(0.0, 1.0, 9)])
    Q = np.array([np.asarray(q_of(s, ref)).ravel() for s in S])
    V = rng.normal(size=(len(S), n_arm))
    X = layout_3d.x_of_samples(Q[:, :3], Q[:, 3:7], Q[:, 7:], V, ref)
    np.testing.assert_allclose(X[: layout_3d.ns].T, S, atol=1e-9)
    np.testing.assert_allclose(X[layout_3d.ns :].T, V)


def test_sampled_poses_map_back_beyond_half_a_turn(layout_3d, maps) -> None:
    """A base turning 4.4 rad from the reference (past pi, where the principal logarithm jumps
    to the flipped axis): x_of_samples gives back the path's own increments, continuous."""
    q_of, _ = maps
    rng = np.random.default_rng(12)
    ref = _reference()
    xi_end = XIS["large rotation"] * (4.4 / np.linalg.norm(XIS["large rotation"][3:]))
    S = np.array([_state(layout_3d, rng, a * xi_end) for a in np.linspace(0.0, 1.0, 21)])
    Q = np.array([np.asarray(q_of(s, ref)).ravel() for s in S])
    V = np.zeros((len(S), layout_3d.chaser.n_arm))
    X = layout_3d.x_of_samples(Q[:, :3], Q[:, 3:7], Q[:, 7:], V, ref)
    np.testing.assert_allclose(X[: layout_3d.ns].T, S, atol=1e-9)
    principal = np.array([layout_3d.s_of_q(q, ref) for q in Q])  # what the samples gave before
    assert np.max(np.abs(principal[:, :6] - S[:, :6])) > 1.0


def test_the_planar_state_is_unchanged_by_the_reference() -> None:
    from ff_planner.model import load_chaser
    from ff_planner.paths import config_dir

    lay = StateLayout(load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool"))
    assert lay.n_reference == 0 and lay.n_base_s == 3
    q = lay.chaser.configuration(np.radians([-60.0, 45.0, 45.0, -30.0]), (1.0, 2.0, 0.0), (0.0, 0.0, np.sin(0.3), np.cos(0.3)))
    s = lay.s_of_q(q, lay.reference_of(q))
    np.testing.assert_allclose(s[:3], [1.0, 2.0, 0.6], atol=1e-12)


def test_a_planar_warm_start_keeps_the_yaw_of_its_start_whatever_the_quaternion_sign() -> None:
    """A yaw past pi: the samples' quaternions (negated: the same attitudes) give yaws 2 pi above
    the start's; ``start`` brings them back to it, still unwrapped along the samples."""
    from ff_planner.model import load_chaser
    from ff_planner.paths import config_dir

    lay = StateLayout(load_chaser(config_dir() / "urdf" / "chaser_planar.urdf", "planar", "grasp_tool"))
    yaws = np.linspace(-3.035, -3.035 + 2.85, 30)  # the node's 72 s approach: its base turned 2.85 rad
    quats = -np.column_stack([np.zeros((30, 2)), np.sin(yaws / 2), np.cos(yaws / 2)])
    pos, arm = np.zeros((30, 3)), np.zeros((30, lay.chaser.n_arm))
    q0 = lay.chaser.configuration(np.zeros(lay.chaser.n_arm), (0.0, 0.0, 0.0), tuple(quats[0]))
    ref = lay.reference_of(q0)
    start = lay.s_of_q(q0, ref)
    assert start[2] == pytest.approx(-3.035, abs=1e-9)
    assert lay.x_of_samples(pos, quats, arm, arm, ref)[2, 0] == pytest.approx(-3.035 + 2 * np.pi, abs=1e-9)  # without it
    np.testing.assert_allclose(lay.x_of_samples(pos, quats, arm, arm, ref, start)[2], yaws, atol=1e-9)
