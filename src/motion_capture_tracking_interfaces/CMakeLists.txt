cmake_minimum_required(VERSION 3.8)
project(motion_capture_tracking_interfaces)

# The motion-capture messages of IMRCLab/motion_capture_tracking (the /poses stream that
# Crazyswarm2 uses), written field for field so that the RIHS01 type hashes are the same.
# Built only where no underlay provides the real package (tools/setup.sh decides).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/NamedPose.msg"
  "msg/NamedPoseArray.msg"
  DEPENDENCIES std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
