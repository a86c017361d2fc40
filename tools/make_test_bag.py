"""Generate the bundled test bag: a noisy GNC estimate stream of the paper's generic S/C target.

usage: .venv/bin/python tools/make_test_bag.py [OUT]   (default test/data/gnc_sc_estimates)
2 Hz for 10 s of nav_msgs/Odometry on /target/odometry, header.frame_id "inertial",
child_frame_id "target", stamps from t = 1000 s (bag time = header stamp). The truth is the
target of config/scenarios/paper_sc_target.yaml in its flat spin, at the pose given there
LEAD_S after the first estimate (a GNC estimating the target ahead of the capture window: the
node's plan starts then, ``start_delay_s``); the noise (seed 7) is Gaussian, 1 cm on the position, 0.2 deg on the
attitude and 0.05 deg/s on the body rates: a GNC filter's output, not raw measurements.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from ff_planner.paths import config_dir, repo_root
from ff_planner.ros.bags import ODOMETRY, typestore, write_estimates
from ff_planner.scenario import load_scenario
from ff_planner.target import TargetMotion, matrix_to_quat

T0_S = 1000
RATE_HZ = 2.0
DURATION_S = 10.0
SEED = 7
LEAD_S = 8.0
"""The target is at the scenario's pose this long after the first estimate, s."""


def main(out: Path) -> int:
    sc = load_scenario(config_dir() / "scenarios" / "paper_sc_target.yaml")
    motion = TargetMotion(sc.target.body, sc.target.state)
    store = typestore()
    Odometry = store.types[ODOMETRY]
    H = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    PoseWC = store.types["geometry_msgs/msg/PoseWithCovariance"]
    TwistWC = store.types["geometry_msgs/msg/TwistWithCovariance"]
    Pose = store.types["geometry_msgs/msg/Pose"]
    Twist = store.types["geometry_msgs/msg/Twist"]
    Point = store.types["geometry_msgs/msg/Point"]
    Quat = store.types["geometry_msgs/msg/Quaternion"]
    Vec = store.types["geometry_msgs/msg/Vector3"]
    rng = np.random.default_rng(SEED)
    msgs = []
    for k in range(int(DURATION_S * RATE_HZ)):
        t = k / RATE_HZ
        st = motion.state_at(t - LEAD_S)
        R = pin.Quaternion(st.orientation[3], *st.orientation[:3]).toRotationMatrix()
        R_noisy = R @ pin.exp3(np.radians(0.2) * rng.normal(size=3))
        q = matrix_to_quat(R_noisy)
        p = st.com_position + 0.01 * rng.normal(size=3) * np.array([1, 1, 0])
        w_body = R.T @ st.angular_velocity + np.radians(0.05) * rng.normal(size=3) * np.array([0, 0, 1])
        stamp_ns = int((T0_S + t) * 1e9)
        sec, nsec = divmod(stamp_ns, 1_000_000_000)
        cov = np.zeros(36)
        msg = Odometry(
            header=H(stamp=Time(sec=sec, nanosec=nsec), frame_id="inertial"),
            child_frame_id="target",
            pose=PoseWC(pose=Pose(position=Point(x=p[0], y=p[1], z=p[2]), orientation=Quat(x=q[0], y=q[1], z=q[2], w=q[3])), covariance=cov),
            twist=TwistWC(twist=Twist(linear=Vec(x=0.0, y=0.0, z=0.0), angular=Vec(x=w_body[0], y=w_body[1], z=w_body[2])), covariance=cov),
        )
        msgs.append((stamp_ns, msg))
    if out.exists():
        shutil.rmtree(out)
    write_estimates(out, "/target/odometry", msgs)
    print(f"wrote {len(msgs)} estimates to {out}")
    return 0


if __name__ == "__main__":
    default = repo_root() / "test" / "data" / "gnc_sc_estimates"
    raise SystemExit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else default))
