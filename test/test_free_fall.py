"""In orbit nothing falls: both models have zero gravity, so a coasting chaser keeps its
momentum under a free-flyer root too (a planar root would hide gravity along z)."""

from __future__ import annotations

import numpy as np

from ff_planner.model import to_numpy
from ff_planner.momentum import momentum_split, preload_base_velocity
from ff_planner.verify import resimulate


def test_no_gravity_in_either_model(chaser) -> None:
    rng = np.random.default_rng(5)
    q, _ = chaser.random_state(rng)
    zero = np.zeros(chaser.model.nv)
    np.testing.assert_allclose(to_numpy(chaser.symbolic.nle(q, zero)).ravel(), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.asarray(chaser.model.gravity.linear), 0.0)


def test_coasting_free_flyer_conserves_momentum(chaser) -> None:
    rng = np.random.default_rng(6)
    q, _ = chaser.random_state(rng)
    v = preload_base_velocity(chaser, q, np.array([0.0, 0.0, -50.55]))
    ts, Q, V = resimulate(chaser, q, v, lambda t: np.zeros(chaser.n_arm), 10.0, max_step_s=0.01)
    first, last = momentum_split(chaser, Q[0], V[0]), momentum_split(chaser, Q[-1], V[-1])
    # A planar root only leaves (P_x, P_y, L_z) free: it holds the rest (a 3D arm bent out of
    # the plane loads the planar joint), so only those components are conserved there.
    lin, ang = ([0, 1], [2]) if chaser.root_joint == "planar" else ([0, 1, 2], [0, 1, 2])
    np.testing.assert_allclose(last.L[ang], first.L[ang], atol=1e-6)
    np.testing.assert_allclose(last.P[lin], first.P[lin], atol=1e-6)
    np.testing.assert_allclose(last.com[lin], first.com[lin], atol=1e-6)  # P = 0: the centre of mass stays
