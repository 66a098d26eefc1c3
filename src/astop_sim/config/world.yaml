# Example parameter file of the world node (the PyBullet Crazyswarm2 server, node name
# crazyflie_server):
#   ros2 run astop_sim world --ros-args --params-file src/astop_sim/config/world.yaml
# (installed as share/astop_sim/config/world.yaml). See docs/nodes.md for every parameter.
# The robots come from crazyflies_yaml (or from robots.* parameters as Crazyswarm2's launch
# passes them, or, without either, one per seat of the graph).
crazyflie_server:
  ros__parameters:
    graph: fig5
    crazyflies_yaml: src/astop_sim/config/crazyflies_fig5.yaml
    physics_rate: 240.0
    position_rate: 100.0
    pose_rate: 100.0
    robot_pose_rate: 50.0
    status_rate: 10.0
    real_time_factor: 1.0
    mocap_noise: 0.0005
    mocap_noise_rot: 0.001
    seed: 0
    commander_watchdog: true
