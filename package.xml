<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ff_planner</name>
  <version>0.1.0</version>
  <description>Planning service for free-floating space manipulators capturing tumbling targets: momentum-managed approach trajectories (Jankovic &amp; Kirchner) with Pinocchio, CasADi and IPOPT.</description>
  <maintainer email="maintainers@ff-planner.dev">ff_planner maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- ROS 2 packages (the Jazzy wheels on PyPI provide them under make setup) -->
  <depend>rclpy</depend>
  <depend>ff_planner_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>trajectory_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>rosgraph_msgs</depend>
  <depend>action_msgs</depend>
  <depend>lifecycle_msgs</depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- Python libraries (rosdep keys where they exist; PyPI: requirements.lock) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>coal</exec_depend>
  <exec_depend>casadi</exec_depend>
  <exec_depend>rosbags</exec_depend>
  <exec_depend>mujoco</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
