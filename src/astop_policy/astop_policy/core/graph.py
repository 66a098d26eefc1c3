"""
Location-selection graphs (paper section 4.2): file format, validation, and the path rule.

A graph file is YAML (see ``docs/graph-format.md``)::

    name: fig3
    nodes:
      - {id: 0, x: 0.0, y: 0.0, start: true}
      - {id: 2, x: 1.0, y: 0.0, value: 1.6}
    edges:
      - {from: 0, to: 2}            # cost: Euclidean length in metres unless given
    agents: [0, 1]                  # seat k starts at agents[k]
    symmetries:                     # optional, for Other-Play
      - {3: 5, 5: 3}

Positions are metres in the ``world`` frame (REP 103/105). Location values and edge costs are
in one reward unit; with default costs that unit is the metre.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import heapq
import json
import math
import os
import pathlib
import re
from typing import Any, Mapping

from astop_policy.core.datafile import brief, clip, load_yaml
from astop_policy.core.errors import GraphError
import numpy as np

#: Largest node id: ids travel in int32 message fields (Decision.location, path).
MAX_NODE_ID = 2**31 - 1
#: Most nodes (starts and locations) in a graph.
MAX_NODES = 5000
#: Most edges in a graph.
MAX_EDGES = 25000
#: Most joint actions (locations ** agents) of a graph's game: every learner keeps several
#: arrays of this length (about 100 bytes per joint action in all, 1.6 GiB at the limit).
MAX_JOINT_ACTIONS = 2**24

#: A graph's name (it names policy files and appears in every message about the graph).
_NAME = re.compile(r'[A-Za-z0-9_.-]{1,64}')
_NODE_FIELDS = {'id', 'x', 'y', 'start', 'value', 'label'}
_EDGE_FIELDS = {'from', 'to', 'cost'}
_TOP_FIELDS = {'name', 'description', 'nodes', 'edges', 'agents', 'symmetries'}


@dataclasses.dataclass(frozen=True)
class Node:
    """One graph node: an agent start node or a location."""

    id: int  # noqa: A003
    """Node id, a non-negative integer unique in the graph."""
    x: float
    """Position along world +x, metres."""
    y: float
    """Position along world +y, metres."""
    start: bool
    """True for an agent start node (no value; never a goal or an intermediate node)."""
    value: float | None
    """Location value L(v) in reward units; None for start nodes."""
    label: str = ''
    """Optional display label."""


@dataclasses.dataclass(frozen=True)
class Edge:
    """An undirected edge with a non-negative cost."""

    a: int
    """Node id of one end."""
    b: int
    """Node id of the other end."""
    cost: float
    """Traversal cost in reward units (default: Euclidean length, metres)."""


@dataclasses.dataclass(frozen=True)
class Path:
    """The cheapest admissible path from a seat's start to one location."""

    nodes: tuple[int, ...]
    """Node ids from the start node to the goal location, inclusive."""
    cost: float
    """C(p_k,j): summed edge costs, reward units."""


@dataclasses.dataclass(frozen=True, eq=False)
class Graph:
    """
    A validated location-selection graph.

    Build it with :func:`load_graph` or :func:`graph_from_dict`; the constructor does not
    validate.
    """

    name: str
    """Short name, e.g. 'fig3'."""
    description: str
    """Free text."""
    nodes: tuple[Node, ...]
    """All nodes, sorted by id."""
    edges: tuple[Edge, ...]
    """All edges, in file order."""
    agents: tuple[int, ...]
    """Start node of each seat: seat k starts at ``agents[k]``."""
    symmetries: tuple[dict[int, int], ...]
    """Location permutations given in the file for Other-Play (may be empty)."""
    source: str
    """Where the graph came from (file path or '<dict>'), for messages."""

    @functools.cached_property
    def node(self) -> dict[int, Node]:
        """Nodes by id."""
        return {n.id: n for n in self.nodes}

    @functools.cached_property
    def locations(self) -> tuple[int, ...]:
        """Ids of the non-agent locations in increasing order; action j picks locations[j]."""
        return tuple(n.id for n in self.nodes if not n.start)

    @functools.cached_property
    def location_index(self) -> dict[int, int]:
        """Return the action index of each location id."""
        return {v: j for j, v in enumerate(self.locations)}

    @property
    def n_agents(self) -> int:
        """Return the number of seats (robots)."""
        return len(self.agents)

    @functools.cached_property
    def values(self) -> np.ndarray:
        """Location values L, shape (n_locations,), reward units."""
        return np.array([self.node[v].value for v in self.locations], dtype=float)

    @functools.cached_property
    def paths(self) -> tuple[tuple[Path, ...], ...]:
        """``paths[k][j]``: the path of seat k to location ``locations[j]`` under the rule."""
        return tuple(tuple(self.paths_from(start)[v] for v in self.locations)
                     for start in self.agents)

    @functools.cached_property
    def _paths_by_start(self) -> dict[int, dict[int, Path]]:
        return {}

    def paths_from(self, start: int) -> dict[int, Path]:
        """
        Return the path rule's path from ``start`` to every location it reaches, by id.

        One Dijkstra run per start node, kept for later calls.
        """
        if start not in self._paths_by_start:
            self._paths_by_start[start] = _admissible_paths(self, start)
        return self._paths_by_start[start]

    @functools.cached_property
    def costs(self) -> np.ndarray:
        """Path costs C, shape (n_agents, n_locations), reward units."""
        return np.array([[p.cost for p in row] for row in self.paths], dtype=float)

    @functools.cached_property
    def utilities(self) -> np.ndarray:
        """u[k, j] = L(locations[j]) - C(p_k,j), shape (n_agents, n_locations)."""
        return self.values[None, :] - self.costs

    @functools.cached_property
    def fingerprint(self) -> str:
        """
        sha256 (hex) of the graph's canonical form: nodes, edges with their costs, agents.

        Names, descriptions, labels and OP symmetries do not enter it: they do not change the
        game or the arena.
        """
        canon = {
            'nodes': [[n.id, float(n.x), float(n.y), n.start,
                       None if n.value is None else float(n.value)] for n in self.nodes],
            'edges': sorted([min(e.a, e.b), max(e.a, e.b), float(e.cost)] for e in self.edges),
            'agents': list(self.agents),
        }
        text = json.dumps(canon, sort_keys=True, separators=(',', ':'))
        return hashlib.sha256(text.encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        """Return the graph as plain data, in the file format (costs always explicit)."""
        nodes = []
        for n in self.nodes:
            item: dict[str, Any] = {'id': n.id, 'x': n.x, 'y': n.y}
            if n.start:
                item['start'] = True
            else:
                item['value'] = n.value
            if n.label:
                item['label'] = n.label
            nodes.append(item)
        data: dict[str, Any] = {
            'name': self.name,
            'description': self.description,
            'nodes': nodes,
            'edges': [{'from': e.a, 'to': e.b, 'cost': e.cost} for e in self.edges],
            'agents': list(self.agents),
        }
        if self.symmetries:
            data['symmetries'] = [dict(s) for s in self.symmetries]
        return data


def _admissible_paths(graph: Graph, start: int) -> dict[int, Path]:
    """
    Dijkstra from ``start`` where only non-agent locations may be intermediate nodes.

    Ties between equally cheap paths go to the lexicographically smallest node sequence, so
    the waypoints are deterministic.
    """
    adjacency: dict[int, list[tuple[int, float]]] = {n.id: [] for n in graph.nodes}
    for e in graph.edges:
        adjacency[e.a].append((e.b, e.cost))
        adjacency[e.b].append((e.a, e.cost))
    best: dict[int, Path] = {}
    heap: list[tuple[float, tuple[int, ...]]] = [(0.0, (start,))]
    while heap:
        cost, nodes = heapq.heappop(heap)
        here = nodes[-1]
        if here in best:
            continue
        best[here] = Path(nodes, cost)
        if here != start and graph.node[here].start:
            continue
        for there, c in adjacency[here]:
            if there not in best and not graph.node[there].start:
                heapq.heappush(heap, (cost + c, nodes + (there,)))
    return {v: p for v, p in best.items() if not graph.node[v].start}


def _fail(source: str, what: str) -> GraphError:
    return GraphError(f'{source}: {what}')


def _number(source: str, where: str, value: Any, *, minimum: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(source, f'{where} must be a number, got {brief(value)}')
    number = float(value) if abs(value) <= 1e308 else math.inf
    if not math.isfinite(number):
        raise _fail(source, f'{where} must be finite, got {brief(value)}')
    if minimum is not None and number < minimum:
        raise _fail(source, f'{where} must be >= {minimum:g}, got {brief(value)}')
    return number


def _node_id(source: str, where: str, value: Any) -> int:
    if (isinstance(value, bool) or not isinstance(value, int) or value < 0
            or value > MAX_NODE_ID):
        raise _fail(source, f'{where} must be an integer node id in 0..{MAX_NODE_ID} (ids are '
                            f'int32 in messages), got {brief(value)}')
    return value


def _check_item(source: str, where: str, item: Any, fields: set[str], kind: str) -> None:
    """Refuse a list item that is not a mapping or has fields other than ``fields``."""
    if not isinstance(item, Mapping):
        raise _fail(source, f'{where} must be {kind}, got {brief(item)}')
    bad = sorted(set(map(str, item)) - fields)
    if bad:
        raise _fail(source, f'{where}: unknown field(s) {brief(bad)}; expected {sorted(fields)}')


def check_game_size(n_agents: int, n_locations: int, source: str = '<graph>') -> None:
    """
    Refuse a game too big to build or train, before anything of its size is allocated.

    A graph itself may be bigger (the world flies it, nothing enumerates its joint actions);
    its game is built by :class:`~astop_policy.core.game.LocationGame`, which calls this.

    :param n_agents: seats (robots).
    :param n_locations: locations.
    :param source: the graph, for the message.
    :raises GraphError: naming the size and the limit, when the graph has more than
        :data:`MAX_NODES` nodes or its game more than :data:`MAX_JOINT_ACTIONS` joint actions.
    """
    if n_agents + n_locations > MAX_NODES:
        raise _fail(source, f'{n_agents + n_locations} nodes, more than the limit of '
                            f'{MAX_NODES}')
    if n_locations ** n_agents > MAX_JOINT_ACTIONS:
        digits = n_agents * math.log10(n_locations)
        joint = n_locations ** n_agents if digits < 18 else f'about 1e{digits:.0f}'
        raise _fail(source, f'{n_agents} agents on {n_locations} locations make '
                            f'{n_locations}^{n_agents} = {joint} joint actions, more than the '
                            f'limit of {MAX_JOINT_ACTIONS} (2^24) a game can be trained with')


def graph_from_dict(data: Any, source: str = '<dict>') -> Graph:
    """
    Validate plain data in the graph file format and build a :class:`Graph`.

    :param data: the parsed YAML document.
    :param source: the file it came from, used in error messages.
    :raises GraphError: naming the offending item when anything is invalid.
    """
    if not isinstance(data, Mapping):
        raise _fail(source, 'a graph file must be a mapping with nodes, edges and agents')
    unknown = sorted(set(map(str, data)) - _TOP_FIELDS)
    if unknown:
        raise _fail(source, f'unknown top-level field(s) {brief(unknown)}; '
                            f'expected {sorted(_TOP_FIELDS)}')
    for key in ('nodes', 'edges', 'agents'):
        if key not in data:
            raise _fail(source, f"missing '{key}'")
    raw_nodes, raw_edges, raw_agents = data['nodes'], data['edges'], data['agents']
    if not isinstance(raw_nodes, list) or not raw_nodes:
        raise _fail(source, "'nodes' must be a non-empty list (the graph is empty)")
    if len(raw_nodes) > MAX_NODES:
        raise _fail(source, f'{len(raw_nodes)} nodes, more than the limit of {MAX_NODES}')
    if isinstance(raw_edges, list) and len(raw_edges) > MAX_EDGES:
        raise _fail(source, f'{len(raw_edges)} edges, more than the limit of {MAX_EDGES}')

    nodes: dict[int, Node] = {}
    for i, item in enumerate(raw_nodes):
        where = f'nodes[{i}]'
        _check_item(source, where, item, _NODE_FIELDS, 'a mapping')
        if 'id' not in item:
            raise _fail(source, f"{where}: missing 'id'")
        nid = _node_id(source, f'{where}.id', item['id'])
        where = f'node {nid}'
        if nid in nodes:
            raise _fail(source, f'duplicate node id {nid} (nodes[{i}])')
        for axis in ('x', 'y'):
            if axis not in item:
                raise _fail(source, f"{where}: missing '{axis}' (position, metres)")
        start = item.get('start', False)
        if not isinstance(start, bool):
            raise _fail(source, f"{where}: 'start' must be true or false, got {brief(start)}")
        if start and 'value' in item:
            raise _fail(source, f'{where}: a start node has no value')
        if not start and 'value' not in item:
            raise _fail(source, f"{where}: a location needs a 'value'")
        value = None if start else _number(source, f'{where}.value', item['value'], minimum=0.0)
        label = item.get('label', '')
        if not isinstance(label, str):
            raise _fail(source, f"{where}: 'label' must be a string")
        nodes[nid] = Node(nid, _number(source, f'{where}.x', item['x']),
                          _number(source, f'{where}.y', item['y']), start, value, label)

    if not isinstance(raw_edges, list):
        raise _fail(source, "'edges' must be a list")
    edges: list[Edge] = []
    seen_pairs: set[tuple[int, int]] = set()
    for i, item in enumerate(raw_edges):
        where = f'edges[{i}]'
        _check_item(source, where, item, _EDGE_FIELDS, 'a mapping with from/to')
        for key in ('from', 'to'):
            if key not in item:
                raise _fail(source, f"{where}: missing '{key}'")
        a = _node_id(source, f'{where}.from', item['from'])
        b = _node_id(source, f'{where}.to', item['to'])
        for end in (a, b):
            if end not in nodes:
                raise _fail(source, f'{where} refers to unknown node id {end}')
        if a == b:
            raise _fail(source, f'{where} is a self-loop on node {a}')
        pair = (min(a, b), max(a, b))
        if pair in seen_pairs:
            raise _fail(source, f'{where}: duplicate edge between nodes {a} and {b}')
        seen_pairs.add(pair)
        if 'cost' in item:
            cost = _number(source, f'{where}.cost', item['cost'], minimum=0.0)
        else:
            cost = math.hypot(nodes[a].x - nodes[b].x, nodes[a].y - nodes[b].y)
        edges.append(Edge(a, b, cost))

    if not isinstance(raw_agents, list) or not raw_agents:
        raise _fail(source, "'agents' must be a non-empty list of start node ids, one per seat")
    agents: list[int] = []
    for k, nid in enumerate(raw_agents):
        nid = _node_id(source, f'agents[{k}]', nid)
        if nid not in nodes:
            raise _fail(source, f'agents[{k}] refers to unknown node id {nid}')
        if not nodes[nid].start:
            raise _fail(source, f'agents[{k}]: node {nid} is a location, not a start node')
        if nid in agents:
            raise _fail(source, f'agents[{k}]: start node {nid} is listed twice')
        agents.append(nid)
    unlisted = sorted(n.id for n in nodes.values() if n.start and n.id not in agents)
    if unlisted:
        raise _fail(source, f'start node(s) {unlisted} are not listed in agents')
    locations = sorted(n.id for n in nodes.values() if not n.start)
    if not locations:
        raise _fail(source, 'the graph has no locations (every node is a start node)')
    if len(locations) < len(agents):
        raise _fail(source, f'{len(agents)} agents but only {len(locations)} locations: '
                            'every joint action would put two robots on one location')

    symmetries: list[dict[int, int]] = []
    raw_syms = data.get('symmetries') or []
    if not isinstance(raw_syms, list):
        raise _fail(source, "'symmetries' must be a list of {location: location} maps")
    for i, item in enumerate(raw_syms):
        where = f'symmetries[{i}]'
        if not isinstance(item, Mapping) or not item:
            raise _fail(source, f'{where} must be a non-empty mapping of location ids')
        perm: dict[int, int] = {}
        for src, dst in item.items():
            for end in (src, dst):
                _node_id(source, f'{where} entry {brief(src)}: {brief(dst)}', end)
                if end not in nodes:
                    raise _fail(source, f'{where} refers to unknown node id {end}')
                if nodes[end].start:
                    raise _fail(source, f'{where} maps start node {end}; only locations permute')
            perm[src] = dst
        if sorted(perm) != sorted(perm.values()):
            raise _fail(source, f'{where} {brief(dict(item))} is not a permutation: its images '
                                f'{brief(sorted(perm.values()))} differ from its domain '
                                f'{brief(sorted(perm))}')
        symmetries.append({k: v for k, v in perm.items() if k != v})

    default = re.sub(r'[^A-Za-z0-9_.-]', '_', pathlib.Path(source).stem)[:64]
    name = data.get('name', default if source != '<dict>' and default else 'graph')
    description = data.get('description', '')
    if not isinstance(name, str) or not isinstance(description, str):
        raise _fail(source, "'name' and 'description' must be strings")
    if not _NAME.fullmatch(name):
        raise _fail(source, f"'name' must be 1 to 64 letters, digits, '_', '-' or '.' (it names "
                            f'policy files), got {brief(name)}')
    graph = Graph(name, description, tuple(nodes[i] for i in sorted(nodes)), tuple(edges),
                  tuple(agents), tuple(symmetries), source)

    for k, start in enumerate(graph.agents):
        if not any(start in (e.a, e.b) and not nodes[e.b if e.a == start else e.a].start
                   for e in edges):
            raise _fail(source, f'start node {start} (seat {k}) has no edge to a location')
        reachable = graph.paths_from(start)
        missing = [v for v in locations if v not in reachable]
        if missing:
            raise _fail(source, f'location(s) {brief(missing)} are unreachable from start node '
                                f'{start} (seat {k}) through locations only')
    return graph


def graphs_dir() -> pathlib.Path:
    """Return the directory of graphs shipped with astop_policy (installed share/ or source)."""
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        candidate = pathlib.Path(prefix) / 'share' / 'astop_policy' / 'graphs'
        if prefix and candidate.is_dir():
            return candidate
    return pathlib.Path(__file__).resolve().parents[2] / 'graphs'


#: A shipped graph's name: no directory and no suffix.
_BARE_NAME = re.compile(r'[A-Za-z0-9_-]{1,64}')


def shipped_graphs() -> list[str]:
    """Return the names of the shipped graphs."""
    return sorted(p.stem for p in graphs_dir().glob('*.yaml'))


def resolve_graph_path(name_or_path: str | os.PathLike[str]) -> pathlib.Path:
    """
    Resolve a graph path or name.

    A bare name (letters, digits, '_' and '-' only, such as 'fig3') names a shipped graph;
    anything else is a path, which must exist (use './name' for a file in the working
    directory named like a shipped graph).

    :raises GraphError: for a bare name that is not a shipped graph, or a missing path.
    """
    text = os.fspath(name_or_path)
    if _BARE_NAME.fullmatch(text):
        shipped = graphs_dir() / f'{text}.yaml'
        if not shipped.is_file():
            raise GraphError(f"graph '{text}': no shipped graph of that name (shipped: "
                             f"{', '.join(shipped_graphs())}); give a file path for another "
                             'graph')
        return shipped
    path = pathlib.Path(text)
    if not path.exists():
        raise GraphError(f'{clip(text)}: no such graph file (a shipped graph is named without '
                         "directory or suffix, e.g. 'fig3')")
    return path


def load_graph_data(name_or_path: str | os.PathLike[str]) -> tuple[Any, str]:
    """
    Read a graph or game file (a path, or a shipped graph's name) as plain data.

    :returns: the data and its source (the file path), for :func:`graph_from_dict`.
    :raises GraphError: if the file is missing, unreadable, too big, or not safe YAML.
    """
    resolved = resolve_graph_path(name_or_path)
    return load_yaml(resolved, 'graph file', GraphError), str(resolved)


def load_graph(path: str | os.PathLike[str]) -> Graph:
    """
    Read and validate a graph file (a path, or the name of a shipped graph such as 'fig3').

    :raises GraphError: if the file is missing, is not YAML, or fails validation.
    """
    return graph_from_dict(*load_graph_data(path))
