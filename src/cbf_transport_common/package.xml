<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cbf_transport_common</name>
  <version>0.1.0</version>
  <description>Shared pure-Python pieces of cbf_transport: geometry on SO(3) and S^2, system parameters, configuration schema, separations D, message conversions.</description>
  <maintainer email="maintainers@cbf-transport.example.org">cbf_transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>cbf_transport_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rclpy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
