"""
``bag plot``: a top-down PNG of one trial from its bag, like the paper's Figures 1 and 8.

It draws the graph the trial was played on (edges; locations as their circles, coloured by
value and labelled with id and value; start nodes), each participating drone's flown path
from the motion-capture stream (``/poses``, else ``/<drone>/pose``) with its start and final
position, and the collisions: physical contacts from ``/contacts`` and entries into the
downwash keep-out ellipsoid computed from the same poses with the referee's rule; the title
carries the trial's TrialResult when the bag has it.
"""

from __future__ import annotations

import dataclasses
import os
from typing import Any

from astop_policy.core.graph import Graph
from astop_policy.rosutil import CONTACTS_TOPIC, POSES_TOPIC
from astop_sim.bag.errors import BagError
from astop_sim.bag.info import find_trials, graph_for, TrialSpan
from astop_sim.bag.storage import open_bag, read_messages
from astop_sim.bag.typestore import decoder_store
from astop_sim.referee.core import keepout_inside, RefereeConfig
import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle
import numpy as np

#: Colours of the drones (cycled), as the world's markers.
DRONE_COLOURS = ('#d95f02', '#1b9e77', '#7570b3', '#e7298a', '#66a61e', '#e6ab02')


@dataclasses.dataclass
class TrialTrace:
    """What a trial plot shows, read from a bag."""

    span: TrialSpan
    """The trial (window, drones, result)."""
    graph: Graph
    """The graph it was played on."""
    source: str
    """Topic(s) the paths come from: '/poses' or '/<drone>/pose'."""
    paths: dict[str, np.ndarray]
    """Per drone, its (N, 3) positions in time order, m."""
    contacts: list[tuple[str, str, float, float]]
    """Drone-drone contacts: (body_a, body_b, x, y)."""
    keepout: list[tuple[str, str, float, float]]
    """Keep-out ellipsoid entries: (drone_a, drone_b, x, y) at the pair's midpoint."""


def _stamp(header: Any) -> float:  # noqa: ANN401
    return header.stamp.sec + header.stamp.nanosec * 1e-9


def keepout_entries(paths: dict[str, np.ndarray], radii: tuple[float, float, float],
                    exit_scale: float = RefereeConfig.keepout_exit,
                    ) -> list[tuple[str, str, float, float]]:
    """
    Return where pairs of drones entered the keep-out ellipsoid (referee's rule).

    :param paths: per drone, (N, 3) positions of the same N frames.
    :param radii: ellipsoid radii along x, y, z, m.
    :param exit_scale: hysteresis: a pair inside leaves only beyond this times the radii.
    :returns: (drone_a, drone_b, x, y) of each entry, at the pair's midpoint.
    """
    names = list(paths)
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            pa, pb = paths[a], paths[b]
            inside = np.zeros((), dtype=bool)
            for k in range(min(len(pa), len(pb))):
                now = keepout_inside(pa[k] - pb[k], radii, inside, exit_scale)
                if now and not inside:
                    mid = (pa[k] + pb[k]) / 2.0
                    out.append((a, b, float(mid[0]), float(mid[1])))
                inside = now
    return out


def load_trace(path: str | os.PathLike[str], trial_id: int | None = None,
               graph_file: str | None = None) -> TrialTrace:
    """
    Read one trial's graph, paths and collisions from a bag.

    :param path: the bag.
    :param trial_id: the trial to read (default: the bag's first trial).
    :param graph_file: graph file or shipped name (default: the shipped graph whose
        fingerprint is the trial's).
    :raises BagError: for a bad bag, a bag without that trial or without poses, or when no
        graph matches.
    """
    where = str(path)
    with open_bag(path) as reader:
        trials = find_trials(reader, where)
        if not trials:
            raise BagError(f'{where}: no trial in the bag (no /trial message)')
        if trial_id is None:
            span = trials[0]
        else:
            match = [s for s in trials if s.trial_id == trial_id]
            if not match:
                raise BagError(f'{where}: no trial {trial_id} in the bag (trials: '
                               f'{[s.trial_id for s in trials]})')
            span = match[0]
        graph = graph_for(span.graph_fingerprint, graph_file)
        by_topic = {c.topic: c for c in reader.connections}
        drones = list(span.drones)
        per_drone = [f'/{d}/pose' for d in drones]
        if POSES_TOPIC in by_topic and by_topic[POSES_TOPIC].msgcount != 0:
            pose_topics = [POSES_TOPIC]
        elif all(t in by_topic for t in per_drone):
            pose_topics = per_drone
        else:
            raise BagError(f'{where}: trial {span.trial_id}: no poses in the bag (neither '
                           f'{POSES_TOPIC} nor {", ".join(per_drone)})')
        conns = [by_topic[t] for t in pose_topics + [CONTACTS_TOPIC] if t in by_topic]
        store = decoder_store(conns, where)
        points: dict[str, list[tuple[float, float, float]]] = {d: [] for d in drones}
        contacts = []
        for conn, _, data in read_messages(reader, where, conns, start=span.start_ns,
                                           stop=span.end_ns + 1):
            try:
                msg = store.deserialize_cdr(bytes(data), conn.msgtype)
            except Exception as exc:  # noqa: BLE001 - a message that does not decode
                raise BagError(f'{where}: topic {conn.topic}: a {conn.msgtype} message does '
                               f'not decode ({exc})') from None
            if conn.topic == CONTACTS_TOPIC:
                if msg.body_a in drones and msg.body_b in drones:
                    contacts.append((msg.body_a, msg.body_b, float(msg.position.x),
                                     float(msg.position.y)))
                continue
            if _stamp(msg.header) < span.stamp:
                continue
            if conn.topic == POSES_TOPIC:
                for named in msg.poses:
                    if named.name in points:
                        p = named.pose.position
                        points[named.name].append((p.x, p.y, p.z))
            else:
                p = msg.pose.position
                points[conn.topic.split('/')[1]].append((p.x, p.y, p.z))
    paths = {d: np.array(points[d], dtype=float).reshape(-1, 3) for d in drones}
    if not any(len(p) for p in paths.values()):
        raise BagError(f'{where}: trial {span.trial_id}: no poses of its drones in the '
                       "trial's window")
    return TrialTrace(span=span, graph=graph, source=', '.join(pose_topics), paths=paths,
                      contacts=contacts, keepout=keepout_entries(paths, RefereeConfig().keepout))


def _title(trace: TrialTrace) -> str:
    span, r = trace.span, trace.span.result
    head = f'Trial {span.trial_id} on {trace.graph.name}'
    if r is None:
        return head + ' (no result in the bag)'
    algos = '/'.join(a or '?' for a in r['algorithms'])
    return (f"{head}: {algos}, reached {r['reached_locations']}, reward "
            f"{r['normalized_reward']:.2f}, {r['collision_count']} collision(s)")


def draw_trace(trace: TrialTrace, out: str | os.PathLike[str], dpi: int = 120) -> None:
    """
    Draw a trial trace to a PNG file.

    :param trace: from :func:`load_trace`.
    :param out: PNG path.
    :param dpi: resolution.
    :raises BagError: when the PNG cannot be written.
    """
    graph = trace.graph
    radius = RefereeConfig().location_radius
    fig = Figure(figsize=(8.0, 6.0))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    for e in graph.edges:
        a, b = graph.node[e.a], graph.node[e.b]
        ax.plot([a.x, b.x], [a.y, b.y], color='0.75', lw=2.0, zorder=1)
    values = np.array([graph.node[v].value for v in graph.locations], dtype=float)
    norm = matplotlib.colors.Normalize(vmin=float(values.min()),
                                       vmax=float(values.max()) + 1e-9)
    cmap = matplotlib.colormaps['viridis']
    for v in graph.locations:
        node = graph.node[v]
        ax.add_patch(Circle((node.x, node.y), radius, facecolor=cmap(norm(node.value)),
                            edgecolor='0.2', lw=1.0, alpha=0.9, zorder=2))
        ax.annotate(f'{node.id}\nL={node.value:g}', (node.x, node.y + radius),
                    textcoords='offset points', xytext=(0, 4), ha='center', va='bottom',
                    fontsize=9, zorder=6)
    for k, v in enumerate(graph.agents):
        node = graph.node[v]
        ax.plot(node.x, node.y, 's', color='0.35', ms=11, zorder=2)
        ax.annotate(f'{node.id} (start {k})', (node.x, node.y), textcoords='offset points',
                    xytext=(0, -16), ha='center', va='top', fontsize=9, zorder=6)
    r = trace.span.result
    for i, (drone, path) in enumerate(trace.paths.items()):
        colour = DRONE_COLOURS[i % len(DRONE_COLOURS)]
        k = trace.span.drones.index(drone)
        label = f'{drone} (seat {trace.span.seats[k]}'
        if r is not None and k < len(r['algorithms']):
            label += f", {r['algorithms'][k] or '?'}, decided {r['decided_locations'][k]}"
            label += f", {r['outcomes'][k]}"
        label += ')'
        if len(path) == 0:
            continue
        ax.plot(path[:, 0], path[:, 1], '-', color=colour, lw=1.8, label=label, zorder=4)
        ax.plot(path[0, 0], path[0, 1], 'o', color=colour, ms=6, zorder=5)
        ax.plot(path[-1, 0], path[-1, 1], '*', color=colour, ms=16, mec='k', mew=0.8,
                zorder=5)
    if trace.contacts:
        xy = np.array([(x, y) for _, _, x, y in trace.contacts])
        ax.plot(xy[:, 0], xy[:, 1], 'X', color='red', ms=11, mec='k', zorder=7,
                label=f'contact ({len(trace.contacts)})')
    if trace.keepout:
        xy = np.array([(x, y) for _, _, x, y in trace.keepout])
        ax.plot(xy[:, 0], xy[:, 1], 'D', mfc='none', mec='red', ms=10, mew=1.5, zorder=7,
                label=f'keep-out entry ({len(trace.keepout)})')
    fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax,
                 label='location value L', shrink=0.8)
    ax.set_aspect('equal')
    ax.margins(x=0.08, y=0.25)
    ax.set_xlabel('x (m, world frame)')
    ax.set_ylabel('y (m)')
    ax.set_title(_title(trace), fontsize=10)
    ax.legend(loc='upper center', bbox_to_anchor=(0.5, -0.13), ncol=2, fontsize=8,
              frameon=False)
    ax.grid(True, alpha=0.3)
    if r is not None:
        ax.text(0.01, 0.01, f"duration {r['duration']:.2f} s sim, min separation "
                f"{r['min_separation']:.2f} m; paths from {trace.source}; * final position",
                transform=ax.transAxes, fontsize=8, va='bottom', color='0.3')
    try:
        fig.savefig(out, dpi=dpi, bbox_inches='tight')
    except OSError as exc:
        raise BagError(f'{out}: cannot write the PNG ({exc.strerror})') from None


def plot_trial(path: str | os.PathLike[str], out: str | os.PathLike[str],
               trial_id: int | None = None, graph_file: str | None = None) -> TrialTrace:
    """
    Draw one trial of a bag to a PNG; return what was drawn.

    :raises BagError: see :func:`load_trace` and :func:`draw_trace`.
    """
    trace = load_trace(path, trial_id, graph_file)
    draw_trace(trace, out)
    return trace
