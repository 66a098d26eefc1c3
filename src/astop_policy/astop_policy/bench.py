"""
``astop bench``: speed of the learners and of the Table 1 protocol (figures, not tests).

Prints joint-action samples per second of each learner, the time to train one policy of each
learner on a (5,11) random graph (161,051 joint actions), and the wall time of the full
Table 1 protocol: measured with ``--full``, otherwise estimated from a sample of graphs per
cell run the same way (same workers) and scaled to 1200 graphs per cell.

``astop bench --paths`` instead prints the time to validate a chain graph and compute its
shortest paths (the path rule), for chains of 1000, 2000 and 4000 locations.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import time

from astop_policy.core.experiments import table1, TABLE1_CELLS, Table1Config
from astop_policy.core.graph import graph_from_dict
from astop_policy.core.learners import train, TrainConfig
from astop_policy.core.randgraph import graph_rng, random_game
import numpy as np


def machine() -> str:
    """CPU model and core count, for the report."""
    model = platform.processor() or 'unknown CPU'
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    model = line.split(':', 1)[1].strip()
                    break
    except OSError:
        pass
    return f'{model}, {os.cpu_count()} logical cores, Python {platform.python_version()}'


def _time_train(game, config: TrainConfig, repeats: int) -> list[float]:  # noqa: ANN001
    times = []
    for r in range(repeats):
        cfg = dataclasses.replace(config, seed=r)
        start = time.perf_counter()
        train(game, cfg, np.random.default_rng(r))
        times.append(time.perf_counter() - start)
    return times


def chain_graph(locations: int) -> dict:
    """
    Return a chain graph as plain data: start, ``locations`` locations 1 m apart, start.

    Seat 0 starts at one end and seat 1 at the other, so every path runs along the chain.
    """
    n = locations + 2
    nodes = [{'id': i, 'x': float(i), 'y': 0.0, 'value': 1.0} for i in range(n)]
    for end in (0, n - 1):
        nodes[end] = {'id': end, 'x': float(end), 'y': 0.0, 'start': True}
    return {'name': f'chain{locations}', 'nodes': nodes,
            'edges': [{'from': i, 'to': i + 1} for i in range(n - 1)], 'agents': [0, n - 1]}


def run_paths(sizes: tuple[int, ...] = (1000, 2000, 4000)) -> int:
    """Print the seconds to validate chain graphs and compute their shortest paths."""
    print(f'machine: {machine()}')
    print('Shortest paths (path rule) of chain graphs, two seats at the two ends: wall '
          'seconds of graph_from_dict (validation) plus Graph.paths, one run each, 1 core')
    print(f'  {"locations":>9} {"validate s":>11} {"paths s":>9} {"total s":>9}')
    for size in sizes:
        data = chain_graph(size)
        start = time.perf_counter()
        graph = graph_from_dict(data, f'<chain {size}>')
        validated = time.perf_counter()
        assert len(graph.paths[0]) == size
        done = time.perf_counter()
        print(f'  {size:>9} {validated - start:>11.2f} {done - validated:>9.2f} '
              f'{done - start:>9.2f}', flush=True)
    return 0


def run(args: argparse.Namespace) -> int:
    """Run the benchmark and print its figures."""
    if getattr(args, 'paths', False):
        return run_paths()
    print(f'machine: {machine()}')
    game = random_game(5, 11, graph_rng(0, 5, 11, 0))
    iterations, batch = TrainConfig().budget(game)
    print(f'\nLearners on one (5,11) random graph: {game.size} joint actions, default budget '
          f'{iterations} iterations in batches of {batch}; median of 5 runs, 1 core')
    print(f'  {"learner":<7} {"samples/s":>12} {"s per policy":>13}')
    for algorithm in ('SP', 'OP', 'ASTOP', 'RANDOM'):
        times = _time_train(game, TrainConfig(algorithm=algorithm), 5)
        median = statistics.median(times)
        rate = iterations / median if algorithm != 'RANDOM' else float('nan')
        print(f'  {algorithm:<7} {rate:>12,.0f} {median:>13.3f}')

    graphs = 1200 if args.full else args.sample_graphs
    config = Table1Config(graphs=graphs, workers=args.workers)
    print(f'\nTable 1 protocol: {len(TABLE1_CELLS)} cells, SP/OP/ASTOP/RANDOM, max(4, robots) '
          f'seeds per learner per graph, {args.workers} worker process(es); '
          + ('full run, 1200 graphs per cell' if args.full else
             f'{graphs} graphs per cell timed, scaled to 1200'))
    result = table1(config)
    total = 0.0
    print(f'  {"cell":<8} {"measured s":>11} {"for 1200 graphs s":>18}')
    for cell in config.cells:
        seconds = result.seconds[cell]
        scaled = seconds * 1200 / graphs
        total += scaled
        print(f'  {str(cell):<8} {seconds:>11.1f} {scaled:>18.1f}')
    kind = 'measured' if args.full else 'estimated'
    print(f'  full Table 1 wall time ({kind}): {total:.0f} s = {total / 60:.1f} min '
          f'(target: at most 60 min on 2 cores)')
    return 0
