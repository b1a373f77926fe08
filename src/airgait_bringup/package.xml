<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>airgait_bringup</name>
  <version>0.1.0</version>
  <description>Launch files, configuration and the airgait command-line tools (demo,
    characterize, experiment, report) for the AIRGAIT orthosis.</description>
  <maintainer email="airgait@example.org">AIRGAIT developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>airgait_common</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>airgait_msgs</exec_depend>
  <exec_depend>airgait_control</exec_depend>
  <exec_depend>airgait_sim</exec_depend>
  <exec_depend>airgait_hw</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- pip: rosbags (MCAP bags without the ros2 CLI; no rosdep key) -->
  <!-- pip: selenium (test only: the console in a real browser) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>diagnostic_msgs</test_depend>
  <test_depend>lifecycle_msgs</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
