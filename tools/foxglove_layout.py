"""
Write src/astop_sim/config/astop.foxglove-layout.json: the Foxglove layout of the live view.

It is built with the Foxglove SDK's layout model (``foxglove.layouts``) on the channels of
:mod:`astop_sim.viz.channels`: a 3D panel on the scene and TF (fixed frame ``world``, looking
down on the graphs' area), a table of the trial results, and the raw trial announcements and
decisions. Run after changing the view's channels: ``./run exec python tools/foxglove_layout.py``.
``tests/astop_sim/viz/test_layout.py`` fails when the file is out of date.
"""

import json
import pathlib
import sys

from astop_sim.viz import channels as ch
from astop_sim.viz.scene import WORLD
import foxglove.layouts as fl

ROOT = pathlib.Path(__file__).resolve().parent.parent
LAYOUT = ROOT / 'src' / 'astop_sim' / 'config' / 'astop.foxglove-layout.json'


def layout() -> fl.Layout:
    """Return the layout: the 3D scene on the left, the trial messages on the right."""
    three_d = fl.ThreeDeePanel(title='Session (world frame)', config=fl.ThreeDeeConfig(
        follow_tf=WORLD, fixed_frame=WORLD, follow_mode='follow-none',
        # Centred between the shipped graphs (fig3: x 0..3.5, y -0.75..0.75; fig5: x 0.3..3.7,
        # y 1..4), seen from above at an angle.
        camera_state=fl.ThreeDeeCameraState(distance=7.0, perspective=True, phi=35.0,
                                            theta_offset=90.0, target_offset=(1.9, 1.5, 0.0)),
        scene=fl.BaseRendererSceneSettings(transforms=fl.BaseRendererTransforms(
            show_label=True, axis_size=0.15, label_size=0.1)),
        topics={ch.SCENE.topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                ch.DRONES.topic: fl.BaseRendererSceneUpdateTopicSettings(visible=True),
                ch.POSES.topic: fl.BaseRendererPosesTopicSettings(visible=True, type='axis',
                                                                  axis_scale=0.3)},
        layers={'grid': fl.BaseRendererGridLayerSettings(visible=True, frame_id=WORLD,
                                                         size=10.0, divisions=10.0)}))
    messages = fl.SplitContainer(direction='column', items=[
        fl.SplitItem(proportion=2, content=fl.TablePanel(
            title='Trial results', config=fl.TableConfig(topic_path=ch.TRIAL_RESULT.topic))),
        fl.SplitItem(content=fl.RawMessagesPanel(
            title='Trial', config=fl.RawMessagesConfig(topic_path=ch.TRIAL.topic,
                                                       expansion='all'))),
        fl.SplitItem(content=fl.RawMessagesPanel(
            title='Decisions', config=fl.RawMessagesConfig(topic_path=ch.DECISIONS.topic,
                                                           expansion='all')))])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=2, content=three_d), fl.SplitItem(content=messages)]))


def render() -> str:
    """Return the layout file's text (the SDK's JSON, indented, sorted as the SDK writes it)."""
    return json.dumps(json.loads(layout().to_json()), indent=2) + '\n'


def main() -> int:
    """Write the layout file."""
    LAYOUT.write_text(render())
    print(f'wrote {LAYOUT}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
