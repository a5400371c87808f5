<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>socbots_tools</name>
  <version>0.1.0</version>
  <description>SocBots tools: the socbots command line, the process launcher, experiment drivers, reports and plots, bags, render, topic tools and benchmarks</description>
  <maintainer email="socbots@example.org">SocBots developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>msgs_json</exec_depend>
  <exec_depend>sim_bridge</exec_depend>
  <exec_depend>learner_nodes</exec_depend>
  <exec_depend>robot_nodes</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>python3-imageio-ffmpeg-pip</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <!-- only for sweeps on a Ray cluster (the Ray executor): rosdep installs it when SOCBOTS_RAY=1 -->
  <exec_depend condition="$SOCBOTS_RAY == 1">python3-ray-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-lxml</test_depend>
  <test_depend>python3-colcon-common-extensions</test_depend>
  <test_depend>python3-mcap-pip</test_depend>
  <test_depend>python3-mcap-ros2-support-pip</test_depend>
  <test_depend>python3-websockets</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
