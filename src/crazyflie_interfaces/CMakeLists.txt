cmake_minimum_required(VERSION 3.8)
project(crazyflie_interfaces)

# Crazyswarm2's interface package, written field for field from its published definitions so
# that the RIHS01 type hashes (and so the wire types) are the same. Built only where no
# underlay provides the real package (tools/setup.sh decides).

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/FullState.msg"
  "msg/Hover.msg"
  "msg/Position.msg"
  "msg/Status.msg"
  "msg/TrajectoryPolynomialPiece.msg"
  "srv/Arm.srv"
  "srv/GoTo.srv"
  "srv/Land.srv"
  "srv/NotifySetpointsStop.srv"
  "srv/StartTrajectory.srv"
  "srv/Takeoff.srv"
  "srv/UploadTrajectory.srv"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
