<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>radarpose_ros</name>
  <version>0.1.0</version>
  <description>Live 3D human pose estimation from TI AWR1843 mmWave radar raw data (DCA1000) on ROS 2: ingestion, range-Doppler/CFAR, MVDR point clouds, ONNX CNN skeletons, camera ground truth, record, replay and evaluation.</description>
  <maintainer email="dev@radarpose.org">radarpose_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>radarpose_msgs</depend>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <!-- Not in rosdep's base keys everywhere; installed with pip on a Jetson (see README). -->
  <exec_depend>python3-onnxruntime-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <!-- mcap (radarpose repair) has no rosdep key: pip install mcap (README, "Real ROS installs") -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
