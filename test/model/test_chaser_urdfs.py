"""The bundled chasers carry the paper's Table 1 values and can reach the grasp point."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import PLANAR_URDF, URDF_3D

# Jankovic & Kirchner, Table 1: (mass kg, Izz kg m^2)
TABLE_1 = {
    "base_link": (868.92, 579.28),
    "link_1": (57.46, 0.2281),
    "link_2": (38.43, 0.1525),
    "link_3": (26.0, 0.1032),
    "link_4": (18.49, 0.0734),
}
R_GF = np.array([0.3149, 3.6615])  # the paper's grasp point, m


def _body_inertias(model: pin.Model) -> dict[str, pin.Inertia]:
    out = {}
    for j in range(1, model.njoints):
        body = next(f.name for f in model.frames if f.parentJoint == j and f.type == pin.FrameType.BODY)
        out[body] = model.inertias[j]
    return out


def test_planar_chaser_matches_table_1(planar_chaser) -> None:
    inertias = _body_inertias(planar_chaser.model)
    assert set(inertias) == set(TABLE_1)
    for body, (mass, izz) in TABLE_1.items():
        assert inertias[body].mass == pytest.approx(mass, abs=1e-12), body
        assert inertias[body].inertia[2, 2] == pytest.approx(izz, abs=1e-12), body
    assert planar_chaser.n_arm == 4
    assert planar_chaser.arm_joint_names == ["joint_1", "joint_2", "joint_3", "joint_4"]


def test_planar_chaser_reaches_the_paper_grasp_point(planar_chaser) -> None:
    m, d = planar_chaser.model, planar_chaser.model.createData()
    q0 = planar_chaser.configuration(np.radians([-60, 45, 45, -30]))
    pin.forwardKinematics(m, d, q0)
    shoulder = d.oMi[m.getJointId("joint_1")].translation[:2]
    reach = 0.9 + 0.9 + 0.7 + 0.5
    assert np.linalg.norm(R_GF - shoulder) < 0.95 * reach  # inside the workspace, with margin
    pin.updateFramePlacements(m, d)
    tool = d.oMf[planar_chaser.grasp_frame_id()].translation[:2]
    # The paper's phi_0 puts the tool near, not at, r_gf: the approach has to move the arm.
    assert 0.1 < np.linalg.norm(tool - R_GF) < 1.0


@pytest.mark.parametrize("urdf", [PLANAR_URDF, URDF_3D], ids=["planar", "3d"])
def test_limits_and_collision_geometry(urdf) -> None:
    from ff_planner.model import load_chaser

    c = load_chaser(urdf, "free_flyer", "grasp_tool")
    assert np.all(np.isfinite(c.q_arm_lower)) and np.all(c.q_arm_lower < c.q_arm_upper)
    assert np.all(c.v_arm_limit > 0) and np.all(np.isfinite(c.v_arm_limit))
    assert np.all(c.tau_arm_limit > 0) and np.all(np.isfinite(c.tau_arm_limit))
    geom = pin.buildGeomFromUrdfString(c.model, c.urdf_xml, pin.GeometryType.COLLISION)
    bodies = {c.model.frames[g.parentFrame].name for g in geom.geometryObjects}
    assert {"base_link", "grasp_tool"} <= bodies
    assert sum(b.startswith("link_") for b in bodies) == c.n_arm
    assert c.total_mass == pytest.approx(868.92 + (140.38 if urdf == PLANAR_URDF else 140.0))


def test_srdf_disables_only_the_pair_that_never_touches() -> None:
    """The 3D chaser's SRDF keeps link_5 / grasp_tool out (proven clear by sampling in
    test_geometry.py); the pairs that do touch are checked, by spheres in the NLP."""
    from ff_planner.model import load_chaser
    from ff_planner.ocp.collision import chaser_collision_model

    c = load_chaser(URDF_3D, "free_flyer", "grasp_tool")
    disabled = c.disabled_collision_pairs
    assert disabled == {frozenset(("link_5", "grasp_tool"))}
    cm = chaser_collision_model(c)
    bodies = {frozenset((cm.spheres[i].body, cm.spheres[j].body)) for i, j in cm.sphere_pairs}
    bodies |= {frozenset((cm.boxes[b].body, cm.spheres[s].body)) for b, s in cm.box_pairs}
    assert not bodies & disabled
    assert {frozenset(("link_2", "link_4")), frozenset(("base_link", "link_2")), frozenset(("link_4", "link_6"))} <= bodies
    # the planar chaser has no SRDF: only adjacency is skipped
    planar = load_chaser(PLANAR_URDF, "planar", "grasp_tool")
    assert planar.disabled_collision_pairs == frozenset()
