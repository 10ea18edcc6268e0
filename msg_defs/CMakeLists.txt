cmake_minimum_required(VERSION 3.8)
project(hct_rov_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AllocationResult.msg"
  "msg/Capacity.msg"
  "msg/FilterState.msg"
  "msg/PayloadEstimate.msg"
  "msg/ThrusterCommand.msg"
  "msg/TrajectorySetpoint.msg"
  "msg/WinchCommand.msg"
  "action/MoveTo.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
