cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

# TFMessage of ROS 2's tf2_msgs (the /tf and /tf_static type), for the PyPI-wheel setup, which
# has no tf2_msgs. Field for field as upstream, so that the RIHS01 type hash is the same.
# Built only where no underlay provides the real package (tools/setup.sh decides).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
