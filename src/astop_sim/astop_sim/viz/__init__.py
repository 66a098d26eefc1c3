"""
The live view of a session in Foxglove (``ros2 run astop_sim viz``).

:mod:`~astop_sim.viz.scene` is the ROS-free core (the graph, the drones with their trails, the
decided goals, the latest trial messages), :mod:`~astop_sim.viz.jsonmsg` turns ROS messages
into JSON and JSON Schema without ROS, :mod:`~astop_sim.viz.convert` turns the scene into
Foxglove messages, and :mod:`~astop_sim.viz.node` is the thin node that feeds the core from the
session's topics and serves the Foxglove WebSocket protocol (docs/viz.md).
"""
