"""Every bridge function against numeric Pinocchio on random states, to 1e-9."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ff_planner.model import to_numpy

N_STATES = 50
TOL = 1e-9


def _np(x) -> np.ndarray:
    return to_numpy(x)


def _close(actual, expected, what: str) -> None:
    np.testing.assert_allclose(_np(actual).reshape(np.shape(expected)), expected, rtol=TOL, atol=TOL, err_msg=what)


@pytest.fixture(scope="module")
def states(chaser):
    rng = np.random.default_rng(20261214)
    out = []
    for _ in range(N_STATES):
        q, v = chaser.random_state(rng)
        out.append((q, v, rng.normal(size=chaser.model.nv), rng.normal(size=chaser.model.nv)))
    return out


def test_dynamics(chaser, states) -> None:
    m, d, s = chaser.model, chaser.model.createData(), chaser.symbolic
    for q, v, tau, a in states:
        _close(s.aba(q, v, tau), pin.aba(m, d, q, v, tau), "aba")
        _close(s.rnea(q, v, a), pin.rnea(m, d, q, v, a), "rnea")
        M = pin.crba(m, d, q)
        M = np.triu(M) + np.triu(M, 1).T
        _close(s.crba(q), M, "crba")
        _close(s.nle(q, v), pin.nonLinearEffects(m, d, q, v), "nle")


def test_centroidal_and_energy(chaser, states) -> None:
    m, d, s = chaser.model, chaser.model.createData(), chaser.symbolic
    for q, v, _, _ in states:
        Ag, hg, com = s.ccrba(q, v)
        _close(Ag, pin.ccrba(m, d, q, v), "ccrba Ag")
        _close(hg, np.concatenate([d.hg.linear, d.hg.angular]), "ccrba hg")
        _close(com, d.com[0], "ccrba com")
        _close(Ag, pin.computeCentroidalMap(m, d, q), "computeCentroidalMap")
        c, vc = s.com(q, v)
        pin.centerOfMass(m, d, q, v)
        _close(c, d.com[0], "com")
        _close(vc, d.vcom[0], "vcom")
        _close(s.kinetic_energy(q, v), pin.computeKineticEnergy(m, d, q, v), "kinetic energy")


def test_frames_and_joints(chaser, states) -> None:
    m, d, s = chaser.model, chaser.model.createData(), chaser.symbolic
    assert len(s.frame_names) == len(m.frames) - 1
    for q, v, _, _ in states[:20]:
        pin.forwardKinematics(m, d, q, v)
        pin.updateFramePlacements(m, d)
        for name in s.frame_names:
            fid = m.getFrameId(name)
            p, R = s.frame_placement(name)(q)
            _close(p, d.oMf[fid].translation, f"placement of {name}")
            _close(R, d.oMf[fid].rotation, f"rotation of {name}")
            vl, va = s.frame_velocity(name)(q, v)
            ref = pin.getFrameVelocity(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            _close(vl, ref.linear, f"linear velocity of {name}")
            _close(va, ref.angular, f"angular velocity of {name}")
        for j in range(1, m.njoints):
            p, R = s.joint_placement(m.names[j])(q)
            _close(p, d.oMi[j].translation, f"placement of joint {m.names[j]}")
            _close(R, d.oMi[j].rotation, f"rotation of joint {m.names[j]}")


def test_configuration_space(chaser, states) -> None:
    m, s = chaser.model, chaser.symbolic
    for q, v, _, _ in states:
        q1 = pin.integrate(m, q, 0.3 * v)
        _close(s.integrate(q, 0.3 * v), q1, "integrate")
        _close(s.difference(q, q1), pin.difference(m, q, q1), "difference")
