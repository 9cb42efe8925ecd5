<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>vgsd_ros</name>
  <version>0.1.0</version>
  <description>Video-guided skill discovery: learn discrete skills and a skill-conditioned value model from action-free rosbags, acquire them on the robot with an intrinsic reward, finetune them to tasks.</description>
  <maintainer email="maintainers@vgsd-ros.dev">vgsd_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- not in rosdep's base keys: installed with pip (see README) -->
  <exec_depend>python3-torch-pip</exec_depend>
  <exec_depend>python3-mujoco-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-tensorboard-pip</exec_depend>
  <!-- the Franka Kitchen MJCF assets (env kitchen only) -->
  <exec_depend>python3-gymnasium-robotics-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
