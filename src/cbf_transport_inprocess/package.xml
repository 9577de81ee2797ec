<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cbf_transport_inprocess</name>
  <version>0.1.0</version>
  <description>The in-process closed loop: the plant and the controllers of a scenario stepped in one process, in the graph's order, through the same code.</description>
  <maintainer email="maintainers@cbf-transport.example.org">cbf_transport maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cbf_transport_analysis</exec_depend>
  <exec_depend>cbf_transport_common</exec_depend>
  <exec_depend>cbf_transport_control</exec_depend>
  <exec_depend>cbf_transport_estimation</exec_depend>
  <exec_depend>cbf_transport_scenario</exec_depend>
  <exec_depend>cbf_transport_sim</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
