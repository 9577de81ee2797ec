<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cbf_transport_estimation</name>
  <version>0.1.0</version>
  <description>State estimation from motion capture: per-body Kalman filters, cable states, latency compensation (pure Python).</description>
  <maintainer email="maintainers@cbf-transport.example.org">cbf_transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cbf_transport_common</exec_depend>
  <exec_depend>cbf_transport_sim</exec_depend>
  <exec_depend>cbf_transport_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rclpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
