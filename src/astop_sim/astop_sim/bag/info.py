"""
``bag info``: a bag's files, storage, duration, topics with types and counts, and trials.

Trials are recovered from the bag itself: each ``/trial`` announcement starts one, and it
ends with the ``/trial_result`` of the same trial id (else at the next announcement, else at
the end of the bag). The graph a trial was played on is found by matching the announcement's
graph fingerprint against the shipped graphs (or a graph file given by the caller).
"""

from __future__ import annotations

import dataclasses
import datetime
import functools
import math
import os
from typing import Any, Iterable

from astop_policy.core.errors import GraphError
from astop_policy.core.graph import Graph, graphs_dir, load_graph
from astop_policy.rosutil import TRIAL_RESULT_TOPIC, TRIAL_TOPIC
from astop_sim.bag.errors import BagError
from astop_sim.bag.storage import open_bag, read_messages, resolve_bag, STORAGE_SUFFIXES
from astop_sim.bag.typestore import decoder_store
from astop_sim.referee.core import OUTCOMES
import numpy as np

#: Time stamps below this (about three years after the epoch) are shown as sim time.
SIM_TIME_LIMIT_NS = 10**17


@dataclasses.dataclass
class TopicSummary:
    """One topic of a bag."""

    name: str
    """Topic name."""
    msgtype: str
    """Message type."""
    count: int
    """Messages in the bag."""
    serialization_format: str
    """'cdr'."""
    offered_qos: list[dict]
    """Recorded offered QoS profiles (reliability, durability, history, depth)."""


@dataclasses.dataclass
class TrialSpan:
    """One trial found in a bag."""

    trial_id: int
    """Trial id of the announcement."""
    start_ns: int
    """Bag time stamp of the /trial announcement, ns."""
    end_ns: int
    """Bag time stamp of its end (see ``ended_by``), ns."""
    ended_by: str
    """'result' (its /trial_result), 'next trial' or 'end of bag'."""
    stamp: float
    """Header stamp of the announcement, s."""
    graph_fingerprint: str
    """Fingerprint of the graph it was played on."""
    drones: list[str]
    """Participating drones."""
    seats: list[int]
    """Seat of each drone."""
    policy_ids: list[str]
    """Policy id of each drone ('' = its only policy)."""
    timeout: float
    """Sim-time budget, s."""
    result: dict[str, Any] | None
    """The trial's TrialResult fields (outcomes as names), when the bag has it."""

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON)."""
        return dataclasses.asdict(self)


@dataclasses.dataclass
class BagInfo:
    """What ``bag info`` reports."""

    path: str
    """Bag path as given."""
    files: list[tuple[str, int]]
    """Storage files and their sizes, bytes."""
    storage: str
    """'mcap' or 'sqlite3'."""
    ros_distro: str
    """Writer's distro field ('rosbags' for bags of this stack's recorder)."""
    compression: str
    """Compression format and mode, or ''."""
    start_ns: int
    """First time stamp, ns (0 for an empty bag)."""
    end_ns: int
    """Last time stamp, ns."""
    message_count: int
    """Messages in the bag."""
    topics: list[TopicSummary]
    """Topics, sorted by name."""
    trials: list[TrialSpan]
    """Trials found."""

    @property
    def duration_ns(self) -> int:
        """Last minus first time stamp, ns."""
        return max(0, self.end_ns - self.start_ns)

    @property
    def size(self) -> int:
        """Total size of the storage files, bytes."""
        return sum(size for _, size in self.files)

    def as_dict(self) -> dict[str, Any]:
        """Plain data (JSON)."""
        return dict(dataclasses.asdict(self), duration_ns=self.duration_ns, size=self.size)


def _plain(value: Any) -> Any:  # noqa: ANN401
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


def result_fields(msg: Any) -> dict[str, Any]:  # noqa: ANN401
    """Return the fields of a decoded TrialResult, outcomes as names ('reached', ...)."""
    out = {}
    for field in ('trial_id', 'graph_fingerprint', 'drones', 'seats', 'algorithms',
                  'policy_ids', 'decided_locations', 'reached_locations', 'outcomes',
                  'raw_reward', 'normalized_reward', 'collision_count', 'contact_count',
                  'keepout_entries', 'min_separation', 'duration', 'game_reward'):
        out[field] = _plain(getattr(msg, field))
    # Fields added with sessions and validity (a bag of an older version has none of them).
    for field, default in (('session_id', ''), ('valid', True), ('invalid_reasons', []),
                           ('ignored_messages', 0), ('dropped_setpoints', 0),
                           ('refused_messages', 0)):
        out[field] = _plain(getattr(msg, field, default))
    out['invalid_reasons'] = list(out['invalid_reasons'])
    out['outcomes'] = [OUTCOMES[o] if 0 <= o < len(OUTCOMES) else f'unknown({o})'
                       for o in out['outcomes']]
    out['stamp'] = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    if isinstance(out['game_reward'], float) and math.isnan(out['game_reward']):
        out['game_reward'] = None
    return out


def _qos_summary(qos: Any) -> dict:  # noqa: ANN401
    return {'reliability': qos.reliability.name.lower(), 'durability': qos.durability.name.lower(),
            'history': qos.history.name.lower(), 'depth': int(qos.depth)}


def find_trials(reader: Any, path: str) -> list[TrialSpan]:  # noqa: ANN401
    """
    Return the trials of an open bag, in announcement order.

    :param reader: an open reader (:func:`~astop_sim.bag.storage.open_bag`).
    :param path: the bag path, for messages.
    :raises BagError: when the bag is corrupt or a /trial message does not decode.
    """
    conns = [c for c in reader.connections if c.topic in (TRIAL_TOPIC, TRIAL_RESULT_TOPIC)]
    if not conns:
        return []
    store = decoder_store(conns, path)
    trials: list[TrialSpan] = []
    open_trial: TrialSpan | None = None
    for conn, t, data in read_messages(reader, path, conns):
        try:
            msg = store.deserialize_cdr(bytes(data), conn.msgtype)
            trial_id = int(msg.trial_id)
        except Exception as exc:  # noqa: BLE001 - any decoding failure is a corrupt message
            raise BagError(f'{path}: topic {conn.topic}: a {conn.msgtype} message at '
                           f'{t} ns does not decode ({exc})') from None
        if conn.topic == TRIAL_TOPIC:
            if open_trial is not None and open_trial.trial_id == trial_id:
                continue  # the same announcement again (a late-joining latched copy)
            if open_trial is not None:
                open_trial.end_ns, open_trial.ended_by = t, 'next trial'
            open_trial = TrialSpan(
                trial_id=trial_id, start_ns=t, end_ns=t, ended_by='end of bag',
                stamp=msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9,
                graph_fingerprint=str(msg.graph_fingerprint), drones=list(msg.drones),
                seats=[int(s) for s in _plain(msg.seats)], policy_ids=list(msg.policy_ids),
                timeout=float(msg.timeout), result=None)
            trials.append(open_trial)
        else:
            match = [s for s in trials if s.trial_id == trial_id and s.result is None]
            if match:
                span = match[-1]
                span.result = result_fields(msg)
                if span is open_trial:
                    span.end_ns, span.ended_by = t, 'result'
                    open_trial = None
    if open_trial is not None:
        open_trial.end_ns = max(open_trial.start_ns, reader.end_time - 1
                                if reader.message_count else open_trial.start_ns)
    return trials


def bag_info(path: str | os.PathLike[str]) -> BagInfo:
    """
    Summarise a bag.

    :raises BagError: for a missing, foreign, corrupt or truncated bag.
    """
    resolved = resolve_bag(path)
    with open_bag(path) as reader:
        files = ([resolved] if resolved.is_file() else
                 sorted(f for f in resolved.iterdir() if f.suffix in STORAGE_SUFFIXES))
        storage = {'.mcap': 'mcap', '.db3': 'sqlite3'}.get(files[0].suffix, '') if files else ''
        topics = []
        for name, info in sorted(reader.topics.items()):
            conn = info.connections[0]
            qos = getattr(conn.ext, 'offered_qos_profiles', [])
            topics.append(TopicSummary(name=name, msgtype=info.msgtype or conn.msgtype,
                                       count=int(info.msgcount),
                                       serialization_format=getattr(
                                           conn.ext, 'serialization_format', 'cdr'),
                                       offered_qos=[_qos_summary(q) for q in qos]))
        count = int(reader.message_count)
        start = int(reader.start_time) if count else 0
        end = int(reader.end_time) - 1 if count else 0
        compression = ' '.join(x for x in (reader.compression_format or '',
                                           reader.compression_mode or '') if x)
        trials = find_trials(reader, str(path))
        return BagInfo(path=str(path), files=[(f.name, f.stat().st_size) for f in files],
                       storage=storage, ros_distro=str(reader.ros_distro or ''),
                       compression=compression, start_ns=start, end_ns=end,
                       message_count=count, topics=topics, trials=trials)


def format_time(ns: int) -> str:
    """Show a bag time stamp: sim time in seconds, or a UTC date for wall-clock stamps."""
    if ns < SIM_TIME_LIMIT_NS:
        return f'{ns * 1e-9:.3f} s (sim time)'
    when = datetime.datetime.fromtimestamp(ns * 1e-9, tz=datetime.timezone.utc)
    return f'{when:%b %d %Y %H:%M:%S}.{(ns // 1_000_000) % 1000:03d} UTC ({ns * 1e-9:.9f})'


def _size(n: int) -> str:
    for unit in ('B', 'KiB', 'MiB', 'GiB'):
        if n < 1024 or unit == 'GiB':
            return f'{n:.1f} {unit}' if unit != 'B' else f'{n} B'
        n /= 1024
    return f'{n} B'


def describe_trial(span: TrialSpan, graph_name: str | None = None) -> str:
    """One line about a trial: window, graph, seats and policies, and its result."""
    seats = ', '.join(f'{d} seat {s}' + (f' {p}' if p else '')
                      for d, s, p in zip(span.drones, span.seats, span.policy_ids))
    line = (f'trial {span.trial_id}: {span.start_ns * 1e-9:.3f}-{span.end_ns * 1e-9:.3f} s '
            f'({(span.end_ns - span.start_ns) * 1e-9:.2f} s, ended by {span.ended_by}), graph '
            f'{graph_name or span.graph_fingerprint[:12]}, {seats}')
    r = span.result
    if r is None:
        return line + '; no result in the bag'
    return (line + f"; result: reached {r['reached_locations']} ({', '.join(r['outcomes'])}), "
            f"reward {r['normalized_reward']:.3f}, {r['collision_count']} collision(s), min "
            f"separation {r['min_separation']:.2f} m")


def format_info(info: BagInfo) -> str:
    """Return ``bag info``'s text (the layout of ``ros2 bag info``, plus the trials)."""
    pad = ' ' * 19
    lines = [f"{'Files:':<19}" + ('\n' + pad).join(name for name, _ in info.files),
             f"{'Bag size:':<19}{_size(info.size)}",
             f"{'Storage id:':<19}{info.storage}",
             f"{'ROS Distro:':<19}{info.ros_distro}"]
    if info.compression:
        lines.append(f"{'Compression:':<19}{info.compression}")
    lines += [f"{'Duration:':<19}{info.duration_ns * 1e-9:.9f}s",
              f"{'Start:':<19}{format_time(info.start_ns)}",
              f"{'End:':<19}{format_time(info.end_ns)}",
              f"{'Messages:':<19}{info.message_count}"]
    topic_lines = []
    for t in info.topics:
        qos = '; '.join(f"{q['reliability']} {q['durability']} {q['history']} {q['depth']}"
                        for q in t.offered_qos) or '-'
        topic_lines.append(f'Topic: {t.name} | Type: {t.msgtype} | Count: {t.count} | '
                           f'Serialization Format: {t.serialization_format} | QoS: {qos}')
    lines.append(f"{'Topic information:':<19}" + ('\n' + pad).join(topic_lines))
    trial_lines = [describe_trial(s, graph_name(s.graph_fingerprint)) for s in info.trials]
    lines.append(f"{'Trials:':<19}" + (f'{len(info.trials)}\n' + pad if info.trials else '0')
                 + ('\n' + pad).join(trial_lines))
    return '\n'.join(lines)


@functools.lru_cache(maxsize=None)
def shipped_graphs() -> dict[str, Graph]:
    """Return the shipped graphs by fingerprint (files that do not load are skipped)."""
    out = {}
    for path in sorted(graphs_dir().glob('*.yaml')):
        try:
            graph = load_graph(path)
        except GraphError:
            continue
        out.setdefault(graph.fingerprint, graph)
    return out


def graph_name(fingerprint: str) -> str | None:
    """Return the name of the shipped graph with this fingerprint, or None."""
    graph = shipped_graphs().get(fingerprint)
    return graph.name if graph is not None else None


def graph_for(fingerprint: str, graph_file: str | None = None,
              candidates: Iterable[Graph] | None = None) -> Graph:
    """
    Return the graph a trial was played on.

    :param fingerprint: the trial's graph fingerprint.
    :param graph_file: a graph file (or shipped name) to use instead of searching; it must
        have the trial's fingerprint.
    :param candidates: graphs to search (default: the shipped graphs).
    :raises BagError: when no graph matches, or ``graph_file`` is another graph.
    """
    if graph_file:
        try:
            graph = load_graph(graph_file)
        except GraphError as exc:
            raise BagError(str(exc)) from None
        if graph.fingerprint != fingerprint:
            raise BagError(f'graph {graph_file}: fingerprint {graph.fingerprint[:12]}... is '
                           f'not the one of the trial, {fingerprint[:12]}... (another graph)')
        return graph
    pool = {g.fingerprint: g for g in candidates} if candidates is not None else (
        shipped_graphs())
    if fingerprint in pool:
        return pool[fingerprint]
    raise BagError(f'no shipped graph in {graphs_dir()} has the fingerprint of the trial, '
                   f'{fingerprint[:12]}...; give the graph file with --graph')
