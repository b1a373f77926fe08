"""ROS-free couple-control model of the AIRGAIT orthosis.

Nothing in this package imports rclpy: time comes in as ``dt`` (s), angles in rad,
forces in N, couples in N·m, pressures in Pa.  The nodes in ``airgait_control.nodes``
only convert messages and call into here.
"""
