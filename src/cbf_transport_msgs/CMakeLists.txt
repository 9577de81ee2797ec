cmake_minimum_required(VERSION 3.16)
project(cbf_transport_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

# The PyPI ros-jazzy-* wheels export <pkg>::<pkg>__rosidl_generator_py targets whose
# INTERFACE_INCLUDE_DIRECTORIES name the machine that built the wheels
# (/opt/python/cp311-cp311/...), which makes CMake's generate step fail. Point them at
# this machine's Python and NumPy headers before rosidl_generate_interfaces uses them.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module NumPy)
foreach(_dep std_msgs geometry_msgs builtin_interfaces)
  if(TARGET ${_dep}::${_dep}__rosidl_generator_py)
    set_target_properties(${_dep}::${_dep}__rosidl_generator_py PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${Python3_INCLUDE_DIRS};${Python3_NumPy_INCLUDE_DIRS}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TeamState.msg"
  "msg/UavState.msg"
  "msg/AllocatorCommand.msg"
  "msg/TeamCommand.msg"
  "msg/ThrustCommand.msg"
  "msg/SafetyStatus.msg"
  "msg/SeparationPair.msg"
  "msg/Separations.msg"
  "msg/PlantStatus.msg"
  "msg/AllocatorStatus.msg"
  "msg/PathSegment.msg"
  "msg/PathSegments.msg"
  "msg/PathStatus.msg"
  "msg/NamedPose.msg"
  "msg/MocapFrame.msg"
  "msg/Measurements.msg"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
