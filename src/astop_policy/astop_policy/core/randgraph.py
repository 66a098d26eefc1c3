"""
Seeded random location-selection graphs for the Table 1 protocol.

The generator (documented in docs/experiments.md) builds a graph with ``n_robots`` start
nodes and ``n_locations`` locations in three steps:

1. Base graph. ``n_locations - t`` base locations, where the number of twins ``t`` is drawn
   uniformly from 0..floor(n_locations/2), at uniform positions in a 4 m x 4 m square, with
   values drawn uniformly from {6, 7, 8, 9}. They form a random spanning tree (each location
   after the first links to a uniformly chosen earlier one) plus every other pair with
   probability 0.25. The start nodes sit on a circle of radius 3 m around the square's
   centre; each links to 1 or 2 distinct base locations. Every edge costs its Euclidean
   length rounded to 0.01 m (written explicitly in the graph).
2. Twins. Each of the ``t`` twins copies a uniformly chosen base location: same value, an
   edge to every neighbour of the original with the same cost, and no edge to the original;
   it is drawn 0.3 m away. A twin and its original are interchangeable (equal value, equal
   path cost from every start), so the graph has the symmetries the paper is about; graphs
   drawn with t = 0 usually have none.
3. Rejection. A graph whose best joint reward under the paper's stated collision rule is
   not positive (rewards could not be normalised) is discarded and the generator draws
   again from the same stream; so both collision rules see the same graphs.

Ties the location symmetries do not explain are common, not rare: values take four levels and
costs are sums of edge lengths rounded to 0.01 m, so joint rewards lie on a grid of 0.01 / n
and many unrelated collision-free joint actions share a reward (and so an ASTOP class), some
of them at the best reward, including two robots swapping destinations. A path through a
location to another can also make two locations' value minus cost equal from every start
with different values, a symmetry of the payoff that the location rule does not count.
:func:`astop_policy.core.ties.tie_stats` measures all of these per graph (docs/results.md
reports them per Table 1 cell).

Everything is drawn from the Generator passed
in; :func:`graph_rng` derives one per (seed, robots, locations, index).
"""

from __future__ import annotations

import math

from astop_policy.core.errors import ConfigError, GameError
from astop_policy.core.game import LocationGame, SCORING_RULES
from astop_policy.core.graph import graph_from_dict
import numpy as np

VALUES = (6, 7, 8, 9)
EXTRA_EDGE_P = 0.25


def graph_rng(seed: int, n_robots: int, n_locations: int, index: int) -> np.random.Generator:
    """Return the Generator of graph ``index`` of the (n_robots, n_locations) cell."""
    return np.random.default_rng([seed, n_robots, n_locations, index])


def _draw(n: int, m: int, rng: np.random.Generator) -> dict:
    twins = int(rng.integers(0, m // 2 + 1))
    base = m - twins
    loc = list(range(n, n + m))
    pos: dict[int, tuple[float, float]] = {}
    for k in range(n):
        angle = 2 * math.pi * k / n
        pos[k] = (2 + 3 * math.cos(angle), 2 + 3 * math.sin(angle))
    value = {v: int(rng.choice(VALUES)) for v in loc[:base]}
    pos.update({v: (float(rng.uniform(0, 4)), float(rng.uniform(0, 4))) for v in loc[:base]})
    pairs: set[tuple[int, int]] = set()
    for i in range(1, base):
        pairs.add((loc[int(rng.integers(0, i))], loc[i]))
    for i in range(base):
        for j in range(i + 1, base):
            if rng.random() < EXTRA_EDGE_P:
                pairs.add((loc[i], loc[j]))
    for k in range(n):
        for j in rng.choice(base, size=min(base, int(rng.integers(1, 3))), replace=False):
            pairs.add((k, loc[int(j)]))
    edges = {(a, b): max(0.01, round(math.dist(pos[a], pos[b]), 2)) for a, b in pairs}
    for t in range(twins):
        twin = loc[base + t]
        orig = loc[int(rng.integers(0, base))]
        value[twin] = value[orig]
        angle = rng.uniform(0, 2 * math.pi)
        pos[twin] = (pos[orig][0] + 0.3 * math.cos(angle), pos[orig][1] + 0.3 * math.sin(angle))
        for (a, b), c in list(edges.items()):
            if orig in (a, b):
                other = b if a == orig else a
                edges[(min(other, twin), max(other, twin))] = c
    nodes = [{'id': k, 'x': pos[k][0], 'y': pos[k][1], 'start': True} for k in range(n)]
    nodes += [{'id': v, 'x': pos[v][0], 'y': pos[v][1], 'value': value[v]} for v in loc]
    return {
        'name': f'random-{n}x{m}',
        'description': f'random graph, {n} robots, {m} locations, {twins} twins',
        'nodes': nodes,
        'edges': [{'from': a, 'to': b, 'cost': c} for (a, b), c in sorted(edges.items())],
        'agents': list(range(n)),
    }


def random_game(n_robots: int, n_locations: int, rng: np.random.Generator,
                max_tries: int = 1000, scoring: str = 'stated') -> LocationGame:
    """
    Draw one random graph (see the module docstring) and return its game.

    :param n_robots: number of start nodes (seats), >= 1.
    :param n_locations: number of locations, >= n_robots.
    :param rng: the generator to draw from.
    :param max_tries: rejection-sampling bound.
    :param scoring: the game's collision rule (the graph drawn does not depend on it).
    :returns: the location game; its graph is ``game.graph``.
    :raises ConfigError: for impossible sizes, an unknown rule, or when no valid graph is found.
    """
    if n_robots < 1 or n_locations < n_robots:
        raise ConfigError(f'random graphs need 1 <= robots <= locations, got '
                          f'({n_robots}, {n_locations})')
    if scoring not in SCORING_RULES:
        raise ConfigError(f'scoring must be one of {SCORING_RULES}, got {scoring!r}')
    for _ in range(max_tries):
        graph = graph_from_dict(_draw(n_robots, n_locations, rng), '<random>')
        try:
            game = LocationGame(graph)
        except GameError:
            continue
        return game if scoring == 'stated' else LocationGame(graph, scoring)
    raise ConfigError(f'no random ({n_robots}, {n_locations}) graph with a positive best '
                      f'joint reward in {max_tries} tries')
