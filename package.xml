<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>spherical_vpc_ros</name>
  <version>0.1.0</version>
  <description>
    Vision-based collision avoidance for small unmanned aircraft from a single point feature:
    spherical visual predictive control (McFadyen, Corke, Mejias), detection, estimation,
    lateral LQRI control, a closed-loop simulator and MCAP recording.
  </description>
  <maintainer email="dev@spherical-vpc-ros.invalid">spherical_vpc_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every key below resolves on Ubuntu 24.04 (noble) with rosdep: ROS packages, or keys
       checked against ros/rosdistro rosdep/python.yaml. Python packages without a noble key
       (numba: its key stops at focal; dask, distributed, pyarrow, mcap, rosbags, pymavlink:
       none) come from pip: requirements-onboard.txt, see docs/install.md. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>casadi-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python-control-pip</test_depend>
  <test_depend>python3-filterpy-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
