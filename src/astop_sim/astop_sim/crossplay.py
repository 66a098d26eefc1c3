"""
``ros2 run astop_sim crossplay``: zero-shot cross-play trials in simulation.

For each graph it starts the world, one drone process per seat (each loaded, offline, with
the policy files it may fly in that seat) and the referee, runs the trials, stops every
process it started, and prints the paper's Table 2 (two drones on fig3) and Table 3 (three
drones on fig5) computed in simulation.

A *pairing* such as (SP, SP, ASTOP) is a multiset of learners; its trials cycle through the
distinct seat arrangements of it ((SP, SP, ASTOP), (SP, ASTOP, SP), (ASTOP, SP, SP)), and
every trial seats policies of pairwise different seeds drawn from ``policies/`` with a seeded
generator. Each reported reward is the mean *normalised simulated* reward over a pairing's
trials (1.0 = the graph's best joint action), with its standard error; the game reward of
the same teams' decisions is printed beside it.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import math
import os
import pathlib
import sys
import time
from typing import Sequence

from astop_policy.core.errors import (ArgumentParser, AstopError, ConfigError, float_arg,
                                      int_arg, run_command)
from astop_policy.core.graph import load_graph
from astop_sim.processes import executable, ProcessGroup, ros_args, wait_for
import numpy as np
import yaml

#: The paper's pairings: Table 2 (fig3, two drones) and Table 3 (fig5, three drones).
PAIRINGS = {
    'fig3': (('SP', 'SP'), ('SP', 'ASTOP'), ('ASTOP', 'ASTOP')),
    'fig5': (('SP', 'SP', 'SP'), ('SP', 'SP', 'ASTOP'), ('SP', 'ASTOP', 'ASTOP'),
             ('ASTOP', 'ASTOP', 'ASTOP')),
}
#: Most trials per pairing (trial ids are uint32; a session of this many runs for days).
MAX_TRIALS = 100_000
PAPER = {('SP', 'SP'): 0.52, ('SP', 'ASTOP'): 0.92, ('ASTOP', 'ASTOP'): 0.84,
         ('SP', 'SP', 'SP'): 0.438, ('SP', 'SP', 'ASTOP'): 0.636,
         ('SP', 'ASTOP', 'ASTOP'): 0.746}


@dataclasses.dataclass
class CrossplayConfig:
    """One simulated cross-play session per graph."""

    graphs: tuple[str, ...] = ('fig3', 'fig5')
    """Graphs to play (each with its pairings from PAIRINGS)."""
    trials: int = 30
    """Trials per pairing."""
    policies: str = ''
    """Directory with <graph>/<graph>-<algorithm>-s<seed>.json policy files ('': ./policies
    if it exists, else the copy installed with astop_policy)."""
    seed: int = 0
    """Seed of the team draws."""
    real_time_factor: float = 10.0
    """Sim seconds per wall second of the world (0: as fast as possible)."""
    trial_timeout: float = 30.0
    """Sim-time budget of one trial, s."""
    out: str = 'out/crossplay'
    """Directory for logs, schedules and the results files."""
    domain_id: int = -1
    """ROS_DOMAIN_ID of the session's processes (-1: keep the environment's)."""
    record: str = 'none'
    """Record bags: 'none', 'session' (one bag per graph) or 'trial' (one bag per trial)."""
    storage: str = 'mcap'
    """Bag storage: 'mcap' or 'sqlite3'."""

    def validate(self) -> 'CrossplayConfig':
        """
        Check every field; return self.

        :raises ConfigError: for out-of-range fields.
        """
        for g in self.graphs:
            if g not in PAIRINGS:
                raise ConfigError(f'graph {g!r} has no pairings; choose from {list(PAIRINGS)}')
        if not 1 <= self.trials <= MAX_TRIALS:
            raise ConfigError(f'trials must be in 1..{MAX_TRIALS}, got {self.trials}')
        if self.seed < 0:
            raise ConfigError(f'seed must be >= 0, got {self.seed}')
        if not 0 <= self.real_time_factor <= 1000:
            raise ConfigError(f'real_time_factor must be in [0, 1000], got '
                              f'{self.real_time_factor}')
        if self.record not in ('none', 'session', 'trial'):
            raise ConfigError(f"record must be 'none', 'session' or 'trial', got {self.record!r}")
        if self.storage not in ('mcap', 'sqlite3'):
            raise ConfigError(f"storage must be 'mcap' or 'sqlite3', got {self.storage!r}")
        if self.policies and not pathlib.Path(self.policies).is_dir():
            raise ConfigError(f'{self.policies[:200]}: no such policy directory')
        if not -1 <= self.domain_id <= 232:
            raise ConfigError(f'domain_id must be in 0..232 (or -1), got {self.domain_id}')
        return self


def arrangements(pairing: Sequence[str]) -> list[tuple[str, ...]]:
    """Return the distinct seat orders of a pairing, sorted."""
    return sorted(set(itertools.permutations(pairing)))


def policy_path(root: pathlib.Path, graph: str, algorithm: str, seed: int) -> pathlib.Path:
    """Where the shipped policy of (graph, algorithm, seed) lives."""
    return root / graph / f'{graph}-{algorithm.lower()}-s{seed:02d}.json'


def policies_dir(given: str) -> pathlib.Path:
    """Resolve the policy directory: as given, else ./policies, else the installed copy."""
    if given:
        return pathlib.Path(given)
    if pathlib.Path('policies').is_dir():
        return pathlib.Path('policies')
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError

    try:
        return pathlib.Path(get_package_share_directory('astop_policy')) / 'policies'
    except (PackageNotFoundError, ValueError, KeyError):
        return pathlib.Path('policies')


def make_schedule(graph: str, config: CrossplayConfig, drones: list[str],
                  rng: np.random.Generator) -> tuple[list[dict], list[set[pathlib.Path]]]:
    """Trials of one graph and, per seat, the policy files the drone of that seat needs."""
    root = policies_dir(config.policies)
    n = len(drones)
    seeds_available = sorted({int(p.stem.rsplit('-s', 1)[1]) for p in (root / graph).glob(
        f'{graph}-*-s*.json')})
    if len(seeds_available) < n:
        raise ConfigError(f'{root / graph}: need policies of at least {n} seeds, found '
                          f'{len(seeds_available)} (run: astop policies)')
    schedule, files = [], [set() for _ in range(n)]
    for pairing in PAIRINGS[graph]:
        orders = arrangements(pairing)
        for t in range(config.trials):
            order = orders[t % len(orders)]
            seeds = rng.choice(seeds_available, size=n, replace=False)
            ids = []
            for seat, (algorithm, seed) in enumerate(zip(order, seeds)):
                path = policy_path(root, graph, algorithm, int(seed))
                if not path.exists():
                    raise ConfigError(f'{path}: missing policy file (run: astop policies)')
                files[seat].add(path)
                ids.append(path.stem)
            schedule.append({'drones': list(drones), 'seats': list(range(n)),
                             'policy_ids': ids, 'pairing': list(pairing),
                             'arrangement': list(order)})
    return schedule, files


def run_session(graph_name: str, config: CrossplayConfig, log=print) -> list[dict]:  # noqa: ANN001
    """Run every trial of one graph; return the referee's result rows."""
    graph = load_graph(graph_name)
    n = graph.n_agents
    drones = [f'cf{i}' for i in range(n)]
    out = pathlib.Path(config.out) / graph_name
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng([config.seed, n])
    schedule, files = make_schedule(graph_name, config, drones, rng)
    schedule_file = out / 'schedule.yaml'
    schedule_file.write_text(yaml.safe_dump(
        [{k: e[k] for k in ('drones', 'seats', 'policy_ids')} for e in schedule]))
    results_file = out / 'results.jsonl'
    if results_file.exists():
        results_file.unlink()
    env = dict(os.environ)
    if config.domain_id >= 0:
        env['ROS_DOMAIN_ID'] = str(config.domain_id)
    sim = {'use_sim_time': True}
    timeout_wall = 60.0 + len(schedule) * (config.trial_timeout + 10.0) * (
        1.0 if config.real_time_factor == 0 else max(1.0, 1.0 / config.real_time_factor))
    with ProcessGroup(out / 'logs', env) as group:
        group.start('world', [executable('astop_sim', 'world')] + ros_args({
            'graph': graph_name, 'drones': drones,
            'real_time_factor': float(config.real_time_factor)}))
        for seat, drone in enumerate(drones):
            group.start(drone, [executable('astop_policy', 'drone')] + ros_args(dict(
                sim, drone=drone, seat=seat,
                policy_files=[str(p) for p in sorted(files[seat])]), {'__node': drone}))
        bag_path = ''
        if config.record != 'none':
            bag_path = str(out / ('bags/trial_{trial_id}' if config.record == 'trial'
                                  else 'bags/session'))
            group.start('recorder', [executable('astop_sim', 'recorder')] + ros_args(dict(
                sim, output=bag_path.replace('/trial_{trial_id}', '/trial'),
                split_by_trial=config.record == 'trial', storage=config.storage,
                drones=drones)))
            recorder = group.procs['recorder']
            wait_for(lambda: 'recording ' in group.log('recorder') or recorder.poll() is not None,
                     60.0, 'the recorder to subscribe')
            if recorder.poll() is not None:
                raise AstopError(f'recorder exited with code {recorder.returncode}: '
                                 + group.log('recorder')[-2000:].strip())
        group.start('referee', [executable('astop_sim', 'referee')] + ros_args(dict(
            sim, graph=graph_name, drones=drones, schedule_file=str(schedule_file),
            results_file=str(results_file), trial_timeout=float(config.trial_timeout),
            bag_path=bag_path)))
        start = time.monotonic()
        last = 0
        while True:
            code = group.wait('referee', 1.0)
            rows = _read_rows(results_file)
            for row in rows[last:]:
                log(f'  trial {row["trial_id"] + 1}/{len(schedule)}: '
                    f'{"/".join(schedule[row["trial_id"]]["arrangement"])} reached '
                    f'{row["reached_locations"]} -> {row["normalized_reward"]:.3f}')
            last = len(rows)
            if code is not None:
                break
            for name, proc in group.procs.items():
                if name != 'referee' and proc.poll() is not None:
                    raise AstopError(f'{name} exited with code {proc.returncode} during the '
                                     f'session; its log: {group.log_dir / (name + ".log")}:\n'
                                     + group.log(name)[-2000:])
            if time.monotonic() - start > timeout_wall:
                raise AstopError(f'the session of {graph_name} did not finish within '
                                 f'{timeout_wall:.0f} s; logs in {group.log_dir}')
        if code != 0:
            raise AstopError(f'referee exited with code {code}; its log:\n'
                             + group.log('referee')[-2000:])
    rows = _read_rows(results_file)
    for row, entry in zip(rows, schedule):
        row['pairing'] = entry['pairing']
        row['arrangement'] = entry['arrangement']
    return rows


def _read_rows(path: pathlib.Path) -> list[dict]:
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def table(graph_name: str, rows: list[dict], trials: int) -> str:
    """Return the pairing table of one graph (Table 2 or 3), computed in simulation."""
    n = len(rows[0]['drones']) if rows else 0
    lines = [f'{graph_name}: {n} drones, simulated cross-play; reward normalised (1.0 = best '
             f'joint action), mean +- SE over {trials} trials per pairing; every trial seats '
             'policies of pairwise different seeds',
             f'  {"pairing":<24} {"sim reward":>15} {"game reward":>12} {"paper":>6} '
             f'{"collisions":>10} {"trials":>6}']
    for pairing in PAIRINGS[graph_name]:
        sel = [r for r in rows if tuple(r['pairing']) == pairing]
        if not sel:
            continue
        sim = np.array([r['normalized_reward'] for r in sel])
        game = np.array([r['game_reward_of_decisions'] if r['game_reward_of_decisions']
                         is not None else math.nan for r in sel])
        sem = sim.std(ddof=1) / math.sqrt(len(sim)) if len(sim) > 1 else math.nan
        paper = PAPER.get(pairing)
        lines.append(f'  {"(" + ", ".join(pairing) + ")":<24} {sim.mean():>7.3f} +- {sem:.3f} '
                     f'{np.nanmean(game):>12.3f} {paper if paper else "-":>6} '
                     f'{sum(r["collision_count"] for r in sel):>10} {len(sel):>6}')
    return '\n'.join(lines)


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``ros2 run astop_sim crossplay``."""
    parser = ArgumentParser(prog='ros2 run astop_sim crossplay',
                            description=__doc__.strip().split('\n')[0])
    parser.add_argument('--graph', choices=['fig3', 'fig5', 'both'], default='both',
                        help='graph(s) to play (default: both)')
    parser.add_argument('--trials', type=int_arg(),
                        help='trials per pairing (default: 30; --quick: 4)')
    parser.add_argument('--quick', action='store_true', help='4 trials per pairing')
    parser.add_argument('--rtf', type=float_arg, default=CrossplayConfig.real_time_factor,
                        help='real-time factor of the world (default: %(default)s)')
    parser.add_argument('--seed', type=int_arg(), default=0, help='seed of the team draws')
    parser.add_argument('--policies', default='',
                        help='policy directory (default: ./policies, else the installed copy)')
    parser.add_argument('--out', default='out/crossplay', help='output directory')
    parser.add_argument('--domain-id', type=int_arg(), default=-1,
                        help='ROS_DOMAIN_ID to use')
    parser.add_argument('--record', choices=['none', 'session', 'trial'], default='none',
                        help='record bags: one per graph session, or one per trial')
    parser.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap',
                        help='bag storage (default: mcap)')
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ros2 run astop_sim crossplay``."""
    args = build_parser().parse_args(argv)
    trials = args.trials if args.trials is not None else (4 if args.quick else 30)
    config = CrossplayConfig(graphs=('fig3', 'fig5') if args.graph == 'both' else (args.graph,),
                             trials=trials, policies=args.policies, seed=args.seed,
                             real_time_factor=args.rtf, out=args.out, domain_id=args.domain_id,
                             record=args.record, storage=args.storage)

    def session() -> int:
        config.validate()
        tables = []
        for graph_name in config.graphs:
            print(f'{graph_name}: {len(PAIRINGS[graph_name]) * trials} trials '
                  f'({trials} per pairing), world at real-time factor '
                  f'{config.real_time_factor:g}', flush=True)
            start = time.monotonic()
            rows = run_session(graph_name, config, lambda s: print(s, flush=True))
            wall = time.monotonic() - start
            tables.append(table(graph_name, rows, trials)
                          + f'\n  {len(rows)} trials in {wall:.0f} s wall '
                          f'({60 * len(rows) / wall:.1f} trials/min); results: '
                          f'{pathlib.Path(config.out) / graph_name / "results.jsonl"}')
        print('\n' + '\n\n'.join(tables))
        return 0

    return run_command('crossplay', session,
                       'interrupted; every started process was stopped')


if __name__ == '__main__':
    sys.exit(main())
