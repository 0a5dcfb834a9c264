<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>radar_diffusion_ros</name>
  <version>0.1.0</version>
  <description>Online mmWave radar point-cloud enhancement with a mean-reverting SDE diffusion model: 5-frame pose-aligned radar BEV in, dense LiDAR-like point cloud out.</description>
  <maintainer email="dev@radar-diffusion-ros.invalid">radar_diffusion_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pytorch-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-mcap-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <!-- the lab extra (setup.py): training, simulation, evaluation; the node does not need it -->
  <test_depend>python3-matplotlib</test_depend>
  <test_depend>python3-pypatchworkpp-pip</test_depend>
  <test_depend>python3-lion-pytorch-pip</test_depend>
  <test_depend>python3-small-gicp-pip</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
