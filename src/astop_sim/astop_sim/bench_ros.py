"""
Benchmarks that need ROS: the world node as it runs in a trial, and trials per minute.

``bench world`` starts the real world node (``ros2 run astop_sim world``) as fast as it can
run (``real_time_factor:=0``) with N drones, and a pilot node in this process streams every
drone's setpoints at 20 Hz of sim time (as N drone nodes do in a trial: take off to 1 m, then
fly a 1.5 m square). The world publishes /clock, /poses and every /<drone>/pose at 100 Hz of
sim time. The figure is the real-time factor over a window after take-off, from the /clock
stamps the pilot receives against wall time, with the share of the expected /poses frames
that arrived.

``bench trials`` runs the cross-play runner on the two-drone fig3 graph and reports trials per
minute of wall time (world, two drone processes and the referee on this machine).
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import statistics
import tempfile
import threading
import time

import yaml

#: Square flown by each drone relative to its start after take-off, m.
SQUARE = ((0.0, 0.0), (1.5, 0.0), (1.5, 1.5), (0.0, 1.5))


def bench_graph(n: int, directory: pathlib.Path) -> pathlib.Path:
    """Write a graph with ``n`` start nodes on a circle, each with its own location inward."""
    radius = max(3.0, 0.6 * n)
    nodes, edges = [], []
    for k in range(n):
        c, s = math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n)
        nodes.append({'id': k, 'x': radius * c, 'y': radius * s, 'start': True})
        nodes.append({'id': n + k, 'x': (radius - 1.0) * c, 'y': (radius - 1.0) * s,
                      'value': 5.0})
        edges.append({'from': k, 'to': n + k})
        if n > 2 or (n == 2 and k == 0):
            edges.append({'from': n + k, 'to': n + (k + 1) % n})
    data = {'name': f'bench-{n}', 'nodes': nodes, 'edges': edges,
            'agents': list(range(n))}
    path = directory / f'bench-{n}.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _world_rtf(n: int, window: float, domain: int, log_dir: pathlib.Path) -> tuple[float, float]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from astop_policy.core.graph import load_graph
    from crazyflie_interfaces.msg import Position
    from motion_capture_tracking_interfaces.msg import NamedPoseArray
    from astop_policy.rosutil import POSE_QOS, SETPOINT_QOS
    from astop_sim.processes import ProcessGroup, executable, ros_args

    graph_file = bench_graph(n, log_dir)
    graph = load_graph(graph_file)
    names = [f'cf{i}' for i in range(n)]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    with ProcessGroup(log_dir / f'world-{n}', env) as group:
        group.start('world', [executable('astop_sim', 'world')] + ros_args(
            {'graph': str(graph_file), 'drones': names, 'real_time_factor': 0.0,
             'geofence_margin': 3.0}))
        context = rclpy.Context()
        rclpy.init(context=context, domain_id=domain)
        node = rclpy.create_node('bench_pilot', context=context)
        pubs = [node.create_publisher(Position, f'/{d}/cmd_position', SETPOINT_QOS)
                for d in names]
        samples: list[tuple[float, float]] = []
        frames = [0]
        last_sent = [-1.0]
        starts = [(graph.node[s].x, graph.node[s].y) for s in graph.agents[:n]]

        def on_clock(msg: Clock) -> None:
            t = msg.clock.sec + msg.clock.nanosec * 1e-9
            samples.append((time.monotonic(), t))
            if t - last_sent[0] >= 0.05:
                last_sent[0] = t
                leg = SQUARE[int(max(0.0, t - 3.0) / 4.0) % len(SQUARE)]
                for (x, y), pub in zip(starts, pubs):
                    pub.publish(Position(x=x + leg[0], y=y + leg[1], z=1.0, yaw=0.0))

        def on_poses(msg: NamedPoseArray) -> None:
            frames[0] += 1

        node.create_subscription(Clock, '/clock', on_clock, 10)
        node.create_subscription(NamedPoseArray, '/poses', on_poses, POSE_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        try:
            deadline = time.monotonic() + 60
            while (not samples or samples[-1][1] < 3.0) and time.monotonic() < deadline:
                time.sleep(0.05)
            if not samples:
                raise RuntimeError(f'no /clock from the world within 60 s:\n{group.log("world")}')
            wall0, sim0 = samples[-1]
            frames0 = frames[0]
            time.sleep(window)
            wall1, sim1 = samples[-1]
            got = frames[0] - frames0
        finally:
            executor.shutdown(timeout_sec=1.0)
            node.destroy_node()
            rclpy.shutdown(context=context)
            spinner.join(timeout=2.0)
    rtf = (sim1 - sim0) / (wall1 - wall0)
    expected = (sim1 - sim0) * 100.0
    return rtf, got / expected if expected > 0 else float('nan')


def configure_world(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench world``."""
    parser.add_argument('--drones', type=int, nargs='+', default=[1, 2, 3, 5, 10],
                        help='drone counts (default: 1 2 3 5 10)')
    parser.add_argument('--window', type=float, default=8.0,
                        help='wall seconds measured per run (default: 8)')
    parser.add_argument('--repeats', type=int, default=3, help='runs per count (default: 3)')
    parser.add_argument('--domain-id', type=int, default=91, help='ROS_DOMAIN_ID (default: 91)')


def run_world(args: argparse.Namespace) -> int:
    """Run ``bench world`` and print its table."""
    from astop_sim.bench import machine_info

    info = machine_info()
    print(f'machine: {info}')
    print('World node as in a trial: 240 Hz physics, 100 Hz position control, /clock, /poses '
          'and every /<drone>/pose at 100 Hz of sim time, setpoints streamed at 20 Hz of sim '
          f'time per drone; real_time_factor:=0; median of {args.repeats} runs of '
          f'{args.window:g} s wall')
    print(f'  {"drones":>6} {"real-time factor":>17} {"/poses frames received":>23} '
          f'{"target":>7}')
    targets = {3: 10.0, 10: 4.0}
    with tempfile.TemporaryDirectory() as tmp:
        for n in args.drones:
            runs = [_world_rtf(n, args.window, args.domain_id, pathlib.Path(tmp))
                    for _ in range(args.repeats)]
            rtf = statistics.median(r[0] for r in runs)
            share = statistics.median(r[1] for r in runs)
            target = f'{targets[n]:g}x' if n in targets else '-'
            print(f'  {n:>6} {rtf:>16.1f}x {100 * share:>22.1f}% {target:>7}', flush=True)
    return 0


def configure_trials(parser: argparse.ArgumentParser) -> None:
    """Options of ``bench trials``."""
    parser.add_argument('--trials', type=int, default=4,
                        help='trials per pairing, 3 pairings (default: 4)')
    parser.add_argument('--rtf', type=float, nargs='+', default=[10.0, 0.0],
                        help='world real-time factors to try (default: 10 0)')
    parser.add_argument('--domain-id', type=int, default=92, help='ROS_DOMAIN_ID (default: 92)')


def run_trials(args: argparse.Namespace) -> int:
    """Run ``bench trials`` and print trials per minute."""
    from astop_sim.bench import machine_info
    from astop_sim.crossplay import CrossplayConfig, run_session

    print(f'machine: {machine_info()}')
    print(f'Two-drone fig3 cross-play trials (world, 2 drone processes, referee), '
          f'{3 * args.trials} trials per run')
    with tempfile.TemporaryDirectory() as tmp:
        for rtf in args.rtf:
            config = CrossplayConfig(graphs=('fig3',), trials=args.trials, real_time_factor=rtf,
                                     out=f'{tmp}/rtf{rtf:g}', domain_id=args.domain_id
                                     ).validate()
            start = time.monotonic()
            rows = run_session('fig3', config, log=lambda s: None)
            wall = time.monotonic() - start
            sim = sum(r['duration'] for r in rows)
            print(f'  real_time_factor {rtf:g}: {len(rows)} trials in {wall:.1f} s wall '
                  f'(including start-up) = {60 * len(rows) / wall:.1f} trials/min; mean trial '
                  f'{sim / len(rows):.1f} s of sim time', flush=True)
    return 0
