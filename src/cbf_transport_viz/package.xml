<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cbf_transport_viz</name>
  <version>0.1.0</version>
  <description>The 3D view: marker frames of the team, the visualiser node, live Foxglove, the animation and marker bags of recorded runs.</description>
  <maintainer email="maintainers@cbf-transport.example.org">cbf_transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>cbf_transport_analysis</exec_depend>
  <exec_depend>cbf_transport_common</exec_depend>
  <exec_depend>cbf_transport_control</exec_depend>
  <exec_depend>cbf_transport_msgs</exec_depend>
  <exec_depend>cbf_transport_recording</exec_depend>
  <exec_depend>cbf_transport_scenario</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
