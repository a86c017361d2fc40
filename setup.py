"""ff_planner: ROS 2 planning service for free-floating space manipulators.

Installed editable into ``.venv`` by ``make setup``; also an ament_python package, so it
builds with colcon in a ROS 2 Jazzy workspace (see README, "colcon"): the executables go to
``lib/ff_planner`` (setup.cfg) for ``ros2 run``, the bundled files to ``share/ff_planner``,
where the installed package finds them through the ament index (``ff_planner.paths``).
"""

from glob import glob

from setuptools import find_packages, setup

package_name = "ff_planner"

setup(
    name=package_name,
    version="0.1.0",
    description="Momentum-managed capture trajectories for free-floating space manipulators",
    license="Apache-2.0",
    python_requires=">=3.11",
    packages=find_packages(include=["ff_planner", "ff_planner.*"]),
    package_data={"ff_planner": ["py.typed", "model/bridge.cpp"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config", glob("config/*.yaml") + glob("config/*.rviz") + glob("config/*.json")),
        ("share/" + package_name + "/config/urdf", glob("config/urdf/*.urdf") + glob("config/urdf/*.srdf")),
        ("share/" + package_name + "/config/scenarios", glob("config/scenarios/*.yaml")),
        ("share/" + package_name + "/test/data", glob("test/data/*.yaml")),
        ("share/" + package_name + "/test/data/gnc_sc_estimates", glob("test/data/gnc_sc_estimates/*")),
    ],
    install_requires=["numpy", "pyyaml", "casadi", "pin"],
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "ff-planner = ff_planner.cli:main",
            "ff-planner-node = ff_planner.ros.entry:node_main",
            "ff-planner-sim = ff_planner.sim.ros_node:main",
            # the ROS names (`ros2 run ff_planner ff_planner_node`)
            "ff_planner_node = ff_planner.ros.entry:node_main",
            "ff_planner_sim = ff_planner.sim.ros_node:main",
        ],
    },
)
