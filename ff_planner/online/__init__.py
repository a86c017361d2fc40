"""The online layer: what a live planning service decides, without ROS.

``params`` is the node's parameter table (names, bounds, defaults; a snapshot the worker
plans with); ``requests`` turns a snapshot and an estimate into a core ``CaptureRequest``;
``jobs`` is the worker's queue (action goals first, the newest winning; plan requests in
arrival order; one estimate mailbox, the latest winning); ``live`` plans one job: it picks
the start (a fixed start, a capture window, the published window again, or a tracking join),
runs the core's ``PlanningService`` and rewrites the outcome's status for what the clock
says (late, superseded, a jump at the join). ``ff_planner.ros.node`` is the ROS shell around
it: messages in, ``live`` called on its worker thread, messages out. Nothing here imports
rclpy or a ROS message package (``test/test_layers.py`` checks it).
"""
