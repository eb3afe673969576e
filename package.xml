<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>zmp_balance</name>
  <version>0.1.0</version>
  <description>
    ZMP feedback balance control of a humanoid with a two-mass inverted pendulum and an
    output-weighted LQ servo (Napoleon, Nakaura and Sampei): controller, plant simulator and
    setpoint nodes, and the zmp_analysis command-line tool.
  </description>
  <maintainer email="maintainers@example.com">zmp_balance maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-sympy</exec_depend>
  <exec_depend>python3-pil</exec_depend>  <!-- the demo's video (GIF) -->
  <exec_depend>ament_index_python</exec_depend>
  <!-- pip only (no rosdep key): slycot, mcap, mujoco, daqp, imageio, imageio-ffmpeg:
       pip install -r requirements-extras.txt -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-psutil</test_depend>
  <!-- pip only for the tests: python-control (pip install control) -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
