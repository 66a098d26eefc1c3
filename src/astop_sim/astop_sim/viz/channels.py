"""
The channels of the live view, as a Foxglove client sees them (docs/viz.md documents each).

ROS-free; the node (:mod:`astop_sim.viz.node`) creates them, the shipped Foxglove layout
(``tools/foxglove_layout.py``) shows them.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class ChannelSpec:
    """One channel of the view."""

    topic: str
    """Foxglove topic."""
    schema: str
    """Schema name."""
    encoding: str
    """Message encoding: 'protobuf' (Foxglove's schemas) or 'json'."""


#: The graph: edges, locations coloured by value with their labels, start nodes.
SCENE = ChannelSpec('/scene', 'foxglove.SceneUpdate', 'protobuf')
#: The drones (in their TF frames), their trails and their decided goals.
DRONES = ChannelSpec('/scene/drones', 'foxglove.SceneUpdate', 'protobuf')
#: TF: world -> <drone>.
TF = ChannelSpec('/tf', 'foxglove.FrameTransforms', 'protobuf')
#: The motion-capture poses of /poses.
POSES = ChannelSpec('/poses', 'foxglove.PosesInFrame', 'protobuf')
#: Trial announcements, results and the drones' decisions, as JSON.
TRIAL = ChannelSpec('/trial', 'astop_interfaces/msg/Trial', 'json')
TRIAL_RESULT = ChannelSpec('/trial_result', 'astop_interfaces/msg/TrialResult', 'json')
DECISIONS = ChannelSpec('/decisions', 'astop_interfaces/msg/Decision', 'json')

CHANNELS = (SCENE, DRONES, TF, POSES, TRIAL, TRIAL_RESULT, DECISIONS)
