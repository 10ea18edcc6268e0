# tf2_msgs/msg/TFMessage as ROS 2 Jazzy defines it (the same type name and type hash), for a
# machine without the ROS distribution's tf2_msgs: tools/bootstrap.py builds it into .venv
# only when `import tf2_msgs` fails. On a real install the system's package is used.
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
