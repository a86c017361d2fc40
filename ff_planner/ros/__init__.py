"""The ROS 2 layer of ff_planner: the only package that imports rclpy."""
