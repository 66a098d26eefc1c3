"""
The scene of the live view, ROS-free: the graph, the drones with their trails, decided goals.

The viz node feeds a :class:`Scene` what the session publishes, as plain Python: transforms
(:class:`Transform`), the motion-capture poses, and the trial announcements, decisions and
results as JSON-ready dicts (:func:`astop_sim.viz.jsonmsg.jsonify` of the ROS messages). The
scene answers with :class:`Entity` lists that :mod:`astop_sim.viz.convert` turns into Foxglove
``SceneUpdate`` messages one for one.

Positions are metres in Crazyswarm2's ``world`` frame (x, y on the ground, z up); times are
seconds of the session's clock (sim time on the PyBullet world: the stamps of its messages).
The graph is drawn as the world node draws it on ``/markers`` (same sizes and colours), and
the drones in the colours of ``/drone_markers``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Iterable, Sequence

from astop_policy.core.graph import Graph
from astop_sim.world.colours import DRONE_COLOURS, value_colour

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
RGBA = tuple[float, float, float, float]

#: Crazyswarm2's world frame: parent of every drone frame, frame of the graph and the trails.
WORLD = 'world'
#: Kinds of :class:`Primitive`.
SPHERE, CYLINDER, LINE_STRIP, LINE_LIST, TEXT = 'sphere', 'cylinder', 'line_strip', \
    'line_list', 'text'
#: A location's disc: diameter and height, m (the Crazyflie arena's 9 in pads).
DISC = (0.2286, 0.2286, 0.004)
#: A decided goal's ring around its location's disc: diameter and height, m.
GOAL_RING = (0.34, 0.34, 0.002)
#: A drone's body (an ellipsoid): its axes, m.
BODY = (0.12, 0.12, 0.04)
#: Colour of the start nodes and the edges.
START_COLOUR = (0.3, 0.3, 0.3, 0.6)
EDGE_COLOUR = (0.5, 0.5, 0.5, 1.0)
WHITE = (1.0, 1.0, 1.0, 1.0)


@dataclasses.dataclass(frozen=True)
class Primitive:
    """One shape of an :class:`Entity`, in the entity's frame (m)."""

    kind: str
    """SPHERE, CYLINDER, LINE_STRIP, LINE_LIST or TEXT."""
    colour: RGBA
    """RGBA in [0, 1]."""
    position: Vec3 = (0.0, 0.0, 0.0)
    """Centre of a sphere or cylinder, anchor of a text, m (lines: their points)."""
    size: Vec3 = (0.0, 0.0, 0.0)
    """Sphere axes, cylinder diameters and height, m."""
    points: tuple[Vec3, ...] = ()
    """Points of a line, m."""
    thickness: float = 0.0
    """Line width, m."""
    text: str = ''
    """Text of a TEXT primitive (drawn facing the camera, ``size[2]`` m high)."""


@dataclasses.dataclass(frozen=True)
class Entity:
    """One thing in the 3D scene: primitives sharing a frame, under a unique id."""

    id: str  # noqa: A003
    """Unique id; an update with the same id replaces the entity."""
    frame_id: str
    """TF frame of the primitives."""
    primitives: tuple[Primitive, ...]
    """What it is drawn with."""
    frame_locked: bool = False
    """Moves with its frame (a drone in its own TF frame)."""
    metadata: tuple[tuple[str, str], ...] = ()
    """Key-value pairs a client shows on selection."""


@dataclasses.dataclass(frozen=True)
class Transform:
    """A transform of ``/tf``: where ``child`` is in ``parent``."""

    parent: str
    """Parent frame."""
    child: str
    """Child frame (a drone's name)."""
    stamp: float
    """Time stamp, s."""
    translation: Vec3
    """Position of the child's origin in the parent frame, m."""
    rotation: Quat
    """Orientation (x, y, z, w)."""


@dataclasses.dataclass(frozen=True)
class PoseSample:
    """The motion-capture poses of one ``/poses`` message."""

    stamp: float
    """Time stamp, s."""
    frame_id: str
    """Frame of the poses."""
    names: tuple[str, ...]
    """Rigid body names, in the message's order."""
    positions: tuple[Vec3, ...]
    """Positions, m."""
    orientations: tuple[Quat, ...]
    """Orientations (x, y, z, w)."""


def natural_key(name: str) -> tuple:
    """Sort key that puts cf2 before cf10 (the order of the fleet's colours)."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r'(\d+)', name))


def node_label(node: Any) -> str:  # noqa: ANN401
    """Label of a graph node, as on ``/markers``: '3: L=3' for a location, '0' for a start."""
    return f'{node.id}' if node.start else f'{node.id}: L={node.value:g}'


class Scene:
    """
    What the view shows, updated from the session's messages.

    :param graph: the graph played.
    :param trail_step: a trail gets a new point when its drone has moved this far, m.
    :param trail_points: the newest points a trail keeps.
    """

    def __init__(self, graph: Graph, trail_step: float = 0.02, trail_points: int = 500) -> None:
        self.graph = graph
        self.trail_step = trail_step
        self.trail_points = trail_points
        self.now = 0.0
        """Newest time stamp seen, s."""
        self.transforms: dict[str, Transform] = {}
        """Newest transform per child frame."""
        self.poses: PoseSample | None = None
        """Newest motion-capture poses."""
        self.trial: dict | None = None
        """Latest trial announcement."""
        self.result: dict | None = None
        """Latest trial result."""
        self.decisions: dict[str, dict] = {}
        """Decisions of the current trial, by drone."""
        self.trails: dict[str, list[Vec3]] = {}
        self._names: set[str] = set()

    # ------------------------------------------------------------------ input
    def _seen(self, stamp: float) -> None:
        if math.isfinite(stamp) and stamp > self.now:
            self.now = stamp

    def on_transforms(self, transforms: Iterable[Transform]) -> None:
        """Take transforms of ``/tf`` (in order of arrival): the newest per child, trails."""
        for t in transforms:
            old = self.transforms.get(t.child)
            if old is not None and t.stamp < old.stamp:
                continue  # an older sample that arrived late
            self.transforms[t.child] = t
            self._seen(t.stamp)
            if t.parent == WORLD:
                self._names.add(t.child)
                self._extend_trail(t.child, t.translation)

    def _extend_trail(self, name: str, position: Vec3) -> None:
        trail = self.trails.setdefault(name, [])
        if not trail or math.dist(trail[-1], position) > self.trail_step:
            trail.append(tuple(position))
            del trail[:-self.trail_points]

    def on_poses(self, sample: PoseSample) -> None:
        """Take one ``/poses`` message."""
        self.poses = sample
        self._seen(sample.stamp)

    def on_trial(self, trial: dict) -> None:
        """
        Take a trial announcement (the fields of astop_interfaces/Trial).

        A new trial clears the trails, and the decisions of other trials.
        """
        if self.trial is None or trial.get('trial_id') != self.trial.get('trial_id'):
            for trail in self.trails.values():
                trail.clear()
        self.trial = trial
        self.decisions = {d: dec for d, dec in self.decisions.items()
                          if dec.get('trial_id') == trial.get('trial_id')}
        self._names.update(str(d) for d in trial.get('drones', ()))
        self._seen(_stamp(trial))

    def on_decision(self, decision: dict) -> str | None:
        """
        Take a drone's decision (the fields of astop_interfaces/Decision).

        :returns: why it is not shown (a decision of an earlier trial, an unknown location), or
            None.
        """
        trial_id = decision.get('trial_id')
        if self.trial is not None and trial_id != self.trial.get('trial_id'):
            return f'decision of trial {trial_id}, not of the current trial ' \
                   f'{self.trial.get("trial_id")}'
        if decision.get('location') not in self.graph.node:
            return f'decided location {str(decision.get("location"))[:20]} is not a node of ' \
                   f"graph '{self.graph.name}'"
        drone = str(decision.get('drone', ''))
        self.decisions[drone] = decision
        self._names.add(drone)
        self._seen(_stamp(decision))
        return None

    def on_result(self, result: dict) -> None:
        """Take a trial result (the fields of astop_interfaces/TrialResult)."""
        self.result = result
        self._seen(_stamp(result))

    # ------------------------------------------------------------------ output
    @property
    def drones(self) -> list[str]:
        """Return the drones seen (in TF, announcements, decisions), in fleet order."""
        return sorted(self._names, key=natural_key)

    def colour(self, drone: str, alpha: float = 1.0) -> RGBA:
        """Return the colour of ``drone``: the fleet's colours by its place among the drones."""
        names = self.drones
        index = names.index(drone) if drone in names else len(names)
        r, g, b = DRONE_COLOURS[index % len(DRONE_COLOURS)]
        return (r, g, b, alpha)

    def graph_entities(self) -> list[Entity]:
        """Return the graph: its edges, and each node's disc and label."""
        graph = self.graph
        values = graph.values
        low, high = float(values.min()), float(values.max())
        points = []
        for e in graph.edges:
            for end in (e.a, e.b):
                points.append((graph.node[end].x, graph.node[end].y, 0.0))
        edges = Primitive(LINE_LIST, EDGE_COLOUR, points=tuple(points), thickness=0.02)
        out = [Entity('graph/edges', WORLD, (edges,))]
        for node in graph.nodes:
            colour = START_COLOUR if node.start else value_colour(float(node.value), low, high)
            meta = (('node', str(node.id)), ('start', str(node.start).lower()))
            if not node.start:
                meta += (('value', f'{node.value:g}'),)
            out.append(Entity(f'graph/node/{node.id}', WORLD, (
                Primitive(CYLINDER, colour, position=(node.x, node.y, DISC[2] / 2), size=DISC),
                Primitive(TEXT, WHITE, position=(node.x, node.y, 0.15), size=(0.0, 0.0, 0.1),
                          text=node_label(node))), metadata=meta))
        return out

    def drone_entities(self) -> tuple[list[Entity], list[str]]:
        """
        Return the drones, their trails and decided goals, and the ids of goals to delete.

        A drone is drawn in its own TF frame (so it moves with TF) once a transform of it has
        been seen; a trail needs two points; a goal, a decision of the current trial.
        """
        entities, deleted = [], []
        for name in self.drones:
            colour = self.colour(name)
            if name in self.transforms:
                entities.append(Entity(f'drone/{name}', name, (
                    Primitive(SPHERE, colour, size=BODY),
                    Primitive(TEXT, WHITE, position=(0.0, 0.0, 0.12), size=(0.0, 0.0, 0.08),
                              text=name)), frame_locked=True, metadata=(('drone', name),)))
            trail = self.trails.get(name, [])
            entities.append(Entity(f'trail/{name}', WORLD, (
                Primitive(LINE_STRIP, self.colour(name, 0.8), points=tuple(trail),
                          thickness=0.01),) if len(trail) > 1 else ()))
            decision = self.decisions.get(name)
            if decision is None:
                deleted.append(f'goal/{name}')
                continue
            entities.append(self._goal(name, decision))
        return entities, deleted

    def _goal(self, name: str, decision: dict) -> Entity:
        node = self.graph.node[decision['location']]
        waypoints = tuple((float(p.get('x', 0.0)), float(p.get('y', 0.0)), float(p.get('z', 0.0)))
                          for p in decision.get('waypoints', ()) if isinstance(p, dict))
        shapes = [Primitive(CYLINDER, self.colour(name, 0.6),
                            position=(node.x, node.y, GOAL_RING[2] / 2), size=GOAL_RING),
                  Primitive(TEXT, self.colour(name), position=(node.x, node.y, 0.3),
                            size=(0.0, 0.0, 0.08),
                            text=f'{name} -> {node.id} ({decision.get("algorithm", "")})')]
        if len(waypoints) > 1:
            shapes.append(Primitive(LINE_STRIP, self.colour(name, 0.5), points=waypoints,
                                    thickness=0.015))
        meta = tuple((key, str(decision.get(key, ''))) for key in
                     ('drone', 'trial_id', 'algorithm', 'policy_id', 'seat', 'location'))
        return Entity(f'goal/{name}', WORLD, tuple(shapes), metadata=meta)

    def newest_transforms(self) -> list[Transform]:
        """Return the newest transform of each child frame, children in fleet order."""
        return [self.transforms[c] for c in sorted(self.transforms, key=natural_key)]

    def latched(self) -> dict[str, list[dict]]:
        """Return the latest trial, result and the current decisions (for a new subscriber)."""
        decisions = [self.decisions[d] for d in sorted(self.decisions, key=natural_key)]
        return {'trial': [self.trial] if self.trial else [],
                'trial_result': [self.result] if self.result else [], 'decisions': decisions}


def _stamp(message: dict) -> float:
    """Header stamp of a JSON-ready message, s (0 without one)."""
    stamp = (message.get('header') or {}).get('stamp') or {}
    try:
        return float(stamp.get('sec', 0)) + float(stamp.get('nanosec', 0)) * 1e-9
    except (TypeError, ValueError):
        return 0.0


def transforms_of(items: Sequence[Any]) -> list[Transform]:  # noqa: ANN401
    """
    Return the transforms of geometry_msgs/TransformStamped-shaped objects (duck-typed).

    :param items: objects with ``header.stamp.sec/nanosec``, ``header.frame_id``,
        ``child_frame_id`` and ``transform.translation/rotation``.
    """
    out = []
    for t in items:
        tr, rot, stamp = t.transform.translation, t.transform.rotation, t.header.stamp
        out.append(Transform(t.header.frame_id, t.child_frame_id,
                             stamp.sec + stamp.nanosec * 1e-9, (tr.x, tr.y, tr.z),
                             (rot.x, rot.y, rot.z, rot.w)))
    return out


def pose_sample_of(msg: Any) -> PoseSample:  # noqa: ANN401
    """
    Return the poses of a motion_capture_tracking_interfaces/NamedPoseArray-shaped object.

    :param msg: an object with ``header`` and ``poses[i].name`` / ``poses[i].pose``.
    """
    stamp = msg.header.stamp
    names, positions, orientations = [], [], []
    for named in msg.poses:
        p, q = named.pose.position, named.pose.orientation
        names.append(named.name)
        positions.append((p.x, p.y, p.z))
        orientations.append((q.x, q.y, q.z, q.w))
    return PoseSample(stamp.sec + stamp.nanosec * 1e-9, msg.header.frame_id, tuple(names),
                      tuple(positions), tuple(orientations))
