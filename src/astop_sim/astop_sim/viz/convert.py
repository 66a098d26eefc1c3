"""
The scene (:mod:`astop_sim.viz.scene`) as Foxglove messages (``foxglove.messages``), ROS-free.

One :class:`~astop_sim.viz.scene.Entity` is one ``foxglove.SceneEntity``, one
:class:`~astop_sim.viz.scene.Primitive` one of its primitives; transforms become
``foxglove.FrameTransforms``, the motion-capture poses ``foxglove.PosesInFrame``.
"""

from __future__ import annotations

import math
from typing import Sequence

from astop_sim.viz.scene import (CYLINDER, Entity, LINE_LIST, LINE_STRIP, PoseSample, Primitive,
                                 SPHERE, TEXT, Transform)
from foxglove.messages import (Color, CylinderPrimitive, FrameTransform, FrameTransforms,
                               KeyValuePair, LinePrimitive, LinePrimitiveLineType, Point3, Pose,
                               PosesInFrame, Quaternion, SceneEntity, SceneEntityDeletion,
                               SceneEntityDeletionType, SceneUpdate, SpherePrimitive,
                               TextPrimitive, Timestamp, Vector3)

_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)


def timestamp(seconds: float) -> Timestamp:
    """Return a Foxglove Timestamp of ``seconds`` (>= 0; earlier clamps to 0)."""
    seconds = max(0.0, seconds)
    sec = int(math.floor(seconds))
    return Timestamp(sec, min(999_999_999, int(round((seconds - sec) * 1e9))))


def nanoseconds(seconds: float) -> int:
    """Return a time in s as a Foxglove log time: integer nanoseconds, >= 0."""
    return max(0, int(round(seconds * 1e9)))


def _colour(rgba: Sequence[float]) -> Color:
    r, g, b, a = rgba
    return Color(r=r, g=g, b=b, a=a)


def _pose(position: Sequence[float]) -> Pose:
    x, y, z = position
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=_IDENTITY)


def _vector(size: Sequence[float]) -> Vector3:
    x, y, z = size
    return Vector3(x=x, y=y, z=z)


def scene_entity(entity: Entity, stamp: float) -> SceneEntity:
    """Return ``entity`` as a Foxglove SceneEntity stamped ``stamp`` (s); it lives forever."""
    spheres, cylinders, lines, texts = [], [], [], []
    for p in entity.primitives:
        spheres += [_sphere(p)] if p.kind == SPHERE else []
        cylinders += [_cylinder(p)] if p.kind == CYLINDER else []
        lines += [_line(p)] if p.kind in (LINE_STRIP, LINE_LIST) else []
        texts += [_text(p)] if p.kind == TEXT else []
    return SceneEntity(timestamp=timestamp(stamp), frame_id=entity.frame_id, id=entity.id,
                       frame_locked=entity.frame_locked,
                       metadata=[KeyValuePair(key=k, value=v) for k, v in entity.metadata],
                       spheres=spheres, cylinders=cylinders, lines=lines, texts=texts)


def _sphere(p: Primitive) -> SpherePrimitive:
    return SpherePrimitive(pose=_pose(p.position), size=_vector(p.size), color=_colour(p.colour))


def _cylinder(p: Primitive) -> CylinderPrimitive:
    return CylinderPrimitive(pose=_pose(p.position), size=_vector(p.size), bottom_scale=1.0,
                             top_scale=1.0, color=_colour(p.colour))


def _line(p: Primitive) -> LinePrimitive:
    kind = LinePrimitiveLineType.LineList if p.kind == LINE_LIST else \
        LinePrimitiveLineType.LineStrip
    return LinePrimitive(type=kind, pose=_pose((0.0, 0.0, 0.0)), thickness=p.thickness,
                         points=[Point3(x=x, y=y, z=z) for x, y, z in p.points],
                         color=_colour(p.colour))


def _text(p: Primitive) -> TextPrimitive:
    return TextPrimitive(pose=_pose(p.position), billboard=True, font_size=p.size[2],
                         color=_colour(p.colour), text=p.text)


def scene_update(entities: Sequence[Entity], stamp: float,
                 deleted: Sequence[str] = ()) -> SceneUpdate:
    """
    Return a Foxglove SceneUpdate: delete the ids ``deleted``, then add or replace ``entities``.

    :param stamp: time stamp of the update and its entities, s.
    """
    ts = timestamp(stamp)
    return SceneUpdate(
        deletions=[SceneEntityDeletion(timestamp=ts, type=SceneEntityDeletionType.MatchingId,
                                       id=i) for i in deleted],
        entities=[scene_entity(e, stamp) for e in entities])


def frame_transforms(transforms: Sequence[Transform]) -> FrameTransforms:
    """Return transforms as Foxglove FrameTransforms, each with its own stamp."""
    return FrameTransforms(transforms=[FrameTransform(
        timestamp=timestamp(t.stamp), parent_frame_id=t.parent, child_frame_id=t.child,
        translation=_vector(t.translation),
        rotation=Quaternion(x=t.rotation[0], y=t.rotation[1], z=t.rotation[2], w=t.rotation[3]))
        for t in transforms])


def poses_in_frame(sample: PoseSample) -> PosesInFrame:
    """Return one ``/poses`` message as Foxglove PosesInFrame (poses in the message's order)."""
    return PosesInFrame(timestamp=timestamp(sample.stamp), frame_id=sample.frame_id, poses=[
        Pose(position=_vector(p), orientation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))
        for p, q in zip(sample.positions, sample.orientations)])
