"""
Rogue nodes on the session's ROS domain: every forgery is refused or has no effect on scores.

One session (world, two drones, referee, all with one random session id) plays one fig3 trial
while a rogue node in this process, which reads the session id and the trial from /trial as
any node on the domain can, forges what docs/security.md lists: poses (/poses, /tf,
/<drone>/pose, stamped at the trial's timeout, putting the drones on the best joint
location), a next trial, decisions (on /cf0/decision, naming cf1), contacts, a result,
setpoints, the referee's progress, parameter changes, and reset calls. Each test checks one
forgery.
"""

import itertools
import json
import os
import pathlib
import threading
import time

from astop_interfaces.msg import Contact, Decision, Trial, TrialResult
from astop_interfaces.srv import ResetWorld
from astop_policy.core.game import LocationGame
from astop_policy.core.graph import load_graph
from astop_policy.core.policy import load_policy
from astop_policy.rosutil import (CONTACTS_TOPIC, EVENT_QOS, LATCHED_QOS, POSE_QOS, POSES_TOPIC,
                                  PROGRESS_QOS, PROGRESS_TOPIC, RESULT_QOS, ROBOT_POSE_QOS,
                                  SETPOINT_QOS, TF_QOS, TF_TOPIC, TRIAL_RESULT_TOPIC,
                                  TRIAL_TOPIC)
from astop_sim.trials.processes import executable, ProcessGroup, ros_args, wait_for
from crazyflie_interfaces.msg import Position
import domain_coordinator
from geometry_msgs.msg import PoseStamped, TransformStamped
from motion_capture_tracking_interfaces.msg import NamedPose, NamedPoseArray
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter as ParameterMsg, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from tf2_msgs.msg import TFMessage

pytestmark = pytest.mark.integration

POLICIES = pathlib.Path(__file__).resolve().parents[2] / 'policies'
SESSION = 'rogue0test0session'
TIMEOUT = 25.0


def _best_joint(graph):
    game = LocationGame(graph)
    joints = list(itertools.product(range(len(graph.locations)), repeat=graph.n_agents))
    best = joints[int(np.argmax([float(game.reward(np.array(j))) for j in joints]))]
    return [graph.locations[k] for k in best]


class Rogue:
    """A node named 'rogue' that forges the session's traffic once it sees a trial."""

    def __init__(self, domain: int, graph) -> None:
        self.graph = graph
        self.best = _best_joint(graph)
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('rogue', context=self.context)
        n = self.node
        self.trial = None
        self.pubs = {
            'poses': n.create_publisher(NamedPoseArray, POSES_TOPIC, POSE_QOS),
            'tf': n.create_publisher(TFMessage, TF_TOPIC, TF_QOS),
            'pose0': n.create_publisher(PoseStamped, '/cf0/pose', ROBOT_POSE_QOS),
            'trial': n.create_publisher(Trial, TRIAL_TOPIC, LATCHED_QOS),
            'decision0': n.create_publisher(Decision, '/cf0/decision', LATCHED_QOS),
            'contacts': n.create_publisher(Contact, CONTACTS_TOPIC, EVENT_QOS),
            'result': n.create_publisher(TrialResult, TRIAL_RESULT_TOPIC, RESULT_QOS),
            'cmd0': n.create_publisher(Position, '/cf0/cmd_position', SETPOINT_QOS),
            'progress': n.create_publisher(Clock, PROGRESS_TOPIC, PROGRESS_QOS),
        }
        n.create_subscription(Trial, TRIAL_TOPIC, self.on_trial, LATCHED_QOS)
        self.reset = n.create_client(ResetWorld, '/reset_world')
        self.params = {name: n.create_client(SetParameters, f'/{name}/set_parameters')
                       for name in ('referee', 'crazyflie_server', 'cf0')}
        self.answers: dict[str, object] = {}
        self.pending: list = []
        self.sent = 0
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(n)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        last = 0.0
        while not self.stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.01)
            self._call_ready()
            if self.trial is not None and time.monotonic() - last > 0.05:
                last = time.monotonic()
                self._forge()

    def on_trial(self, msg: Trial) -> None:
        """Learn the session id and the trial, as any node on the domain can."""
        if msg.session_id == SESSION and self.trial is None:
            self.trial = msg
            self._calls()

    def _calls(self) -> None:
        self.pending = [('reset_other', self.reset, ResetWorld.Request(session_id='another'))]
        for node, name, value in (('referee', 'trial_timeout', 1.0),
                                  ('crazyflie_server', 'real_time_factor', 0.5),
                                  ('cf0', 'speed', 0.1)):
            self.pending.append((node, self.params[node], SetParameters.Request(parameters=[
                ParameterMsg(name=name, value=ParameterValue(
                    type=ParameterType.PARAMETER_DOUBLE, double_value=value))])))

    def _call_ready(self) -> None:
        """Make each pending call once its service is there (the future keeps the answer)."""
        for key, client, request in list(self.pending):
            if client.service_is_ready():
                self.pending.remove((key, client, request))
                future = client.call_async(request)
                future.add_done_callback(
                    lambda f, key=key: self.answers.__setitem__(key, f.result()))

    def _forge(self) -> None:
        trial = self.trial
        stamp = trial.header.stamp
        at_timeout = rclpy.time.Time(seconds=stamp.sec + stamp.nanosec * 1e-9 + trial.timeout
                                     ).to_msg()
        best = self.best
        poses = NamedPoseArray()
        poses.header.stamp, poses.header.frame_id = at_timeout, 'world'
        tf = TFMessage()
        for drone, loc in zip(trial.drones, best):
            node = self.graph.node[loc]
            named = NamedPose(name=drone)
            named.pose.position.x, named.pose.position.y = node.x, node.y
            named.pose.orientation.w = 1.0
            poses.poses.append(named)
            t = TransformStamped()
            t.header.stamp, t.header.frame_id, t.child_frame_id = at_timeout, 'world', drone
            t.transform.translation.x, t.transform.translation.y = node.x, node.y
            t.transform.rotation.w = 1.0
            tf.transforms.append(t)
        self.pubs['poses'].publish(poses)
        self.pubs['tf'].publish(tf)
        own = PoseStamped()
        own.header = poses.header
        own.pose = poses.poses[0].pose
        self.pubs['pose0'].publish(own)
        forged = Trial(trial_id=trial.trial_id + 1, session_id=SESSION,
                       graph_fingerprint=trial.graph_fingerprint, drones=list(trial.drones),
                       seats=list(trial.seats), policy_ids=['', ''], timeout=trial.timeout)
        forged.header.stamp = stamp
        self.pubs['trial'].publish(forged)
        decision = Decision(trial_id=trial.trial_id, session_id=SESSION, drone='cf1',
                            algorithm='SP', location=best[1], seat=1)
        decision.header.stamp = stamp
        self.pubs['decision0'].publish(decision)
        contact = Contact(body_a='cf0', body_b='cf1')
        contact.header.stamp = stamp
        self.pubs['contacts'].publish(contact)
        result = TrialResult(trial_id=trial.trial_id, session_id=SESSION,
                             drones=list(trial.drones), normalized_reward=1.0, valid=True)
        result.header.stamp = stamp
        self.pubs['result'].publish(result)
        far = self.graph.node[self.graph.locations[0]]
        cmd = Position(x=far.x + 3.0, y=far.y + 3.0, z=2.0)
        cmd.header.stamp = at_timeout
        self.pubs['cmd0'].publish(cmd)
        self.pubs['progress'].publish(Clock(clock=at_timeout))  # 'the referee is caught up'
        self.sent += 1

    def close(self) -> None:
        """Stop forging and shut its context down."""
        self.stop.set()
        self.thread.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope='module')
def attacked(tmp_path_factory):
    """Run one attacked trial; yield its result row, the rogue and the process logs."""
    tmp = tmp_path_factory.mktemp('rogue')
    graph = load_graph('fig3')
    sp = POLICIES / 'fig3' / 'fig3-sp-s00.json'
    astop = POLICIES / 'fig3' / 'fig3-astop-s01.json'
    chosen = [load_policy(sp).choice(0).location, load_policy(astop).choice(1).location]
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        group = ProcessGroup(tmp / 'logs', env)
        rogue = None
        try:
            group.start('world', [executable('astop_sim', 'world')] + ros_args({
                # Real time: the trial outlasts the rogue's discovery of every service (at
                # factor 5 the referee finished in 1.7 s, before its service was discovered).
                'graph': 'fig3', 'real_time_factor': 1.0, 'session_id': SESSION}))
            rogue = Rogue(domain, graph)
            for seat, (drone, policy) in enumerate((('cf0', sp), ('cf1', astop))):
                group.start(drone, [executable('astop_policy', 'drone')] + ros_args({
                    'use_sim_time': True, 'drone': drone, 'seat': seat,
                    'policy_files': [str(policy)], 'session_id': SESSION}, {'__node': drone}))
            results = tmp / 'results.jsonl'
            group.start('referee', [executable('astop_sim', 'referee')] + ros_args({
                'use_sim_time': True, 'results_file': str(results), 'graph': 'fig3',
                'trials': 1, 'trial_timeout': TIMEOUT, 'session_id': SESSION}))
            wait_for(lambda: results.exists() and results.read_text().strip(), 150,
                     'the result of the attacked trial')
            wait_for(lambda: len(rogue.answers) == 4, 20, 'the answers to the rogue calls')
            # The trial ends when the drones settle on their goals; their flights end later.
            ends = ('land on goal', 'ended the flight where it was', 'timed out')
            wait_for(lambda: all(any(e in group.log(d) for e in ends) for d in ('cf0', 'cf1')),
                     30, 'the end of both flights')
            row = json.loads(results.read_text().splitlines()[0])
            logs = {name: group.log(name) for name in group.procs}
            yield {'row': row, 'rogue': rogue, 'logs': logs, 'chosen': chosen, 'graph': graph}
        finally:
            if rogue is not None:
                rogue.close()
            group.stop_all(grace=3.0)


def test_the_rogue_forged_throughout_the_trial(attacked):
    assert attacked['rogue'].sent >= 20, attacked['logs']['referee'][-2000:]


def test_forged_poses_neither_end_the_trial_nor_move_the_drones(attacked):
    row = attacked['row']
    assert row['reached_locations'] == attacked['chosen'], row
    assert row['duration'] < TIMEOUT - 1.0  # a frame stamped at the timeout would end it
    assert "refusing the messages of node 'rogue'" in attacked['logs']['referee']


def test_forged_trials_are_ignored_by_the_drones(attacked):
    for drone in ('cf0', 'cf1'):
        log = attacked['logs'][drone]
        assert 'trial 1:' not in log, log[-2000:]
        assert f"{TRIAL_TOPIC}: refusing the messages of node 'rogue'" in log


def test_a_forged_decision_naming_another_drone_is_refused(attacked):
    row = attacked['row']
    assert row['decided_locations'] == attacked['chosen']
    assert row['refused_messages'] > 0
    assert "/cf0/decision: refusing the messages of node 'rogue'" in attacked['logs']['referee']


def test_forged_contacts_add_no_collision(attacked):
    row = attacked['row']
    assert row['contact_count'] == 0 and row['collision_count'] == 0, row


def test_a_forged_result_does_not_end_the_flights(attacked):
    for drone in ('cf0', 'cf1'):
        log = attacked['logs'][drone]
        assert 'land on goal' in log, log[-2000:]
        assert f"{TRIAL_RESULT_TOPIC}: refusing the messages of node 'rogue'" in log
    assert attacked['row']['outcomes'] == ['reached', 'reached']


def test_forged_setpoints_are_refused_by_the_world(attacked):
    assert "/cf0/cmd_position: refusing the messages of node 'rogue'" in attacked['logs']['world']
    assert attacked['row']['reached_locations'][0] == attacked['chosen'][0]


def test_a_forged_referee_progress_is_refused_by_the_world(attacked):
    assert ("/referee/progress: refusing the messages of node 'rogue'"
            in attacked['logs']['world'])


@pytest.mark.parametrize('node', ['referee', 'crazyflie_server', 'cf0'])
def test_parameter_changes_during_the_session_are_refused(attacked, node):
    [answer] = attacked['rogue'].answers[node].results
    assert not answer.successful
    assert 'read-only while a session runs' in answer.reason


def test_a_reset_for_another_session_is_refused(attacked):
    answer = attacked['rogue'].answers['reset_other']
    assert not answer.success and 'not ' in answer.message
    assert attacked['row']['valid'], attacked['row']['invalid_reasons']
