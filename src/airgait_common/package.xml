<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>airgait_common</name>
  <version>0.1.0</version>
  <description>What every AIRGAIT package shares: joint and muscle conventions, error types,
    the safety rules between a pressure command and a regulator (ROS-free), the one safety
    configuration, the config resolver and the node helpers (parameters, QoS, run loop).</description>
  <maintainer email="airgait@example.org">AIRGAIT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
