<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>airgait_console</name>
  <version>0.1.0</version>
  <description>The operator's console of the AIRGAIT orthosis: a web page served from the
    machine running the graph (localhost by default) with the live joint charts, pressures,
    controller and bridge state, the session controls, trial recording and the e-stop.</description>
  <maintainer email="airgait@example.org">AIRGAIT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>airgait_msgs</exec_depend>
  <exec_depend>airgait_common</exec_depend>
  <exec_depend>airgait_control</exec_depend>
  <!-- Trial recording (rosbag2 MCAP) and the trials' report figures. -->
  <exec_depend>airgait_bringup</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>airgait_hw</test_depend>
  <test_depend>python3-yaml</test_depend>
  <!-- pip: rosbags selenium (test only: the trial bags, the browser tests) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
