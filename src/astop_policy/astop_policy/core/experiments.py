"""
The paper's game experiments.

Learning curves (Figures 4 and 6), the cross-play matrix (Figure 7), the random-graph
protocol (Table 1) and the convergence check of the learners against their exact objectives
(:func:`verify_game`).

Every reward reported here is *normalised* (divided by the game's best joint reward, so the
best joint action scores 1.0). "Training" means the expected reward of a policy's committed
joint action under its own learner's training rule; "cross-play" means teams of different,
independently trained policies, each seat acting on its own policy's choice (see
:mod:`astop_policy.core.crossplay`); the "label-free optimum" is the best cross-play any
label-free policy can reach (:func:`astop_policy.core.objectives.label_free_optimum`).
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import math
import multiprocessing
import pathlib
import time
from typing import Callable, Sequence

from astop_policy.core.crossplay import (distinct_teams, Estimate, policy_sums, pool_cross_play,
                                         self_play, team_rewards)
from astop_policy.core.errors import ConfigError
from astop_policy.core.game import Game, SCORING_RULES
from astop_policy.core.learners import ALGORITHMS, train, TrainConfig, TrainResult
from astop_policy.core.objectives import (Agreement, agreement, Ceiling, label_free_optimum,
                                          objective)
from astop_policy.core.outfile import write_new
from astop_policy.core.randgraph import graph_rng, random_game
from astop_policy.core.ties import tie_stats, TieStats
import numpy as np

#: The ten distinct (robots, locations) cells of the paper's Table 1, in its order.
TABLE1_CELLS = ((2, 5), (3, 7), (4, 9), (5, 11), (3, 9), (3, 11), (3, 13), (2, 7), (4, 7),
                (5, 7))


def policy_rng(seed: int) -> np.random.Generator:
    """Return the Generator of the training run with this seed (policy files record the seed)."""
    return np.random.default_rng(seed)


def train_pool(game: Game, algorithm: str, seeds: Sequence[int], base: TrainConfig,
               checkpoints: Sequence[int] = ()) -> list[TrainResult]:
    """Train one policy per seed with ``base``'s hyper-parameters."""
    return [train(game, dataclasses.replace(base, algorithm=algorithm, seed=int(s)),
                  policy_rng(int(s)), checkpoints) for s in seeds]


@dataclasses.dataclass
class CurveConfig:
    """Learning curves of Figures 4 and 6."""

    graph: str = 'fig3'
    """Graph file or shipped graph name."""
    algorithms: tuple[str, ...] = ('SP', 'OP', 'ASTOP', 'VSOP')
    """Learners to compare."""
    seeds: int = 30
    """Independent training runs per learner (seeds 0..seeds-1)."""
    points: int = 40
    """Checkpoints, spaced geometrically over the training run."""
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    """Hyper-parameters shared by every run (algorithm and seed are set per run)."""


@dataclasses.dataclass
class Curves:
    """Per learner: checkpoints and normalised rewards at each (mean and std over seeds)."""

    iterations: np.ndarray
    """Checkpoint iterations, shape (points,)."""
    training: dict[str, np.ndarray]
    """Per learner, (seeds, points) expected training reward of the greedy action."""
    cross: dict[str, np.ndarray]
    """Per learner, (seeds, points) cross-play reward of each seed with the other seeds."""
    final: dict[str, tuple[Estimate, Estimate, Estimate]]
    """Per learner at the end: (training, self-play, cross-play) estimates."""
    joints: dict[str, np.ndarray]
    """Per learner, (seeds, n) committed joint actions at the end."""
    ceiling: Ceiling
    """The game's label-free optimum."""
    agreement: dict[str, Agreement]
    """Per learner, how many policies committed into its exact argmax set."""


def per_seed_cross_play(game: Game, joints: np.ndarray) -> np.ndarray:
    """Return, per policy, the mean normalised reward of the cross-play teams it sits in."""
    p = len(joints)
    teams = distinct_teams([range(p)] * game.n_players)
    sums, counts = policy_sums(team_rewards(game, joints, teams), teams, p)
    return sums / np.maximum(counts, 1)


def learning_curves(game: Game, config: CurveConfig,
                    progress: Callable[[str, int], None] | None = None) -> Curves:
    """Train ``config.seeds`` policies per learner and record their curves."""
    if config.seeds < game.n_players:
        raise ConfigError(f'cross-play of {game.n_players} seats needs at least '
                          f'{game.n_players} seeds, got {config.seeds}')
    total = config.train.budget(game)
    points = np.unique(np.geomspace(max(1, total / 1000), total, config.points).astype(int))
    training, cross, final, joints, agreed = {}, {}, {}, {}, {}
    for algorithm in config.algorithms:
        runs = []
        for s in range(config.seeds):
            runs.append(train(game, dataclasses.replace(config.train, algorithm=algorithm,
                                                        seed=s), policy_rng(s), points))
            if progress is not None:
                progress(algorithm, s + 1)
        greedy = np.array([[c[1] for c in r.curve] for r in runs])
        training[algorithm] = game.normalised(np.array([[c[2] for c in r.curve]
                                                        for r in runs]))
        cross[algorithm] = np.stack([per_seed_cross_play(game, game.joint(greedy[:, i]))
                                     for i in range(len(points))], axis=1)
        final_joints = np.array([r.joint for r in runs])
        joints[algorithm] = final_joints
        trained = np.array([game.normalised(r.training_reward()) for r in runs])
        final[algorithm] = (
            Estimate(float(trained.mean()), float(trained.std(ddof=1) / math.sqrt(len(runs))),
                     len(runs)),
            self_play(game, final_joints), pool_cross_play(game, final_joints))
        if algorithm != 'RANDOM':
            agreed[algorithm] = agreement(game, algorithm, runs)
    return Curves(points, training, cross, final, joints, label_free_optimum(game), agreed)


def random_bound(n_robots: int, n_locations: int) -> float:
    """
    Bound on RANDOM's normalised reward under the paper's stated collision rule.

    A joint action scores at most 1.0 normalised and 0 when two robots pick one location, so
    a uniformly random joint action scores at most the chance m!/((m-n)! m^n) that its n
    locations out of m are pairwise different.
    """
    return math.perm(n_locations, n_robots) / n_locations ** n_robots


@dataclasses.dataclass
class Table1Config:
    """The random-graph protocol of Table 1."""

    graphs: int = 1200
    """Random graphs per (robots, locations) cell."""
    seeds: int = 4
    """Policies per learner per graph; raised to the number of robots where that is larger,
    so every cross-play team has pairwise different policies."""
    cells: tuple[tuple[int, int], ...] = TABLE1_CELLS
    """(robots, locations) cells."""
    algorithms: tuple[str, ...] = ALGORITHMS
    """Learners (OP uses the exact symmetries computed from each graph)."""
    scoring: str = 'stated'
    """Collision rule: 'stated' (the paper's: any shared location scores 0) or 'colliders'
    (only the robots sharing a location score 0)."""
    seed: int = 0
    """Base seed: graph i of cell (n, m) is drawn from randgraph.graph_rng(seed, n, m, i)."""
    workers: int = 2
    """Worker processes (graphs are spread over them)."""
    train: TrainConfig = dataclasses.field(default_factory=TrainConfig)
    """Hyper-parameters of every run (algorithm and seed are set per run)."""

    def validate(self) -> 'Table1Config':
        """
        Check every field; return self.

        :raises ConfigError: for out-of-range fields.
        """
        if self.graphs < 1:
            raise ConfigError(f'graphs must be >= 1, got {self.graphs}')
        if self.seeds < 2:
            raise ConfigError(f'seeds must be >= 2 for cross-play, got {self.seeds}')
        if self.workers < 1:
            raise ConfigError(f'workers must be >= 1, got {self.workers}')
        for cell in self.cells:
            if len(cell) != 2 or not 1 <= cell[0] <= cell[1]:
                raise ConfigError(f'cell {cell} must be (robots, locations), 1 <= robots <= '
                                  'locations')
        for a in self.algorithms:
            if a not in ALGORITHMS:
                raise ConfigError(f'unknown algorithm {a!r}; expected one of {ALGORITHMS}')
        if self.scoring not in SCORING_RULES:
            raise ConfigError(f'scoring must be one of {SCORING_RULES}, got {self.scoring!r}')
        self.train.validate()
        return self


@dataclasses.dataclass(frozen=True)
class LearnerOutcome:
    """One learner's policies on one game."""

    cross: float
    """Mean normalised cross-play of its policies."""
    selfplay: float
    """Mean normalised self-play."""
    agreement: Agreement | None
    """Against its exact objective (None for RANDOM)."""
    iterations: float
    """Mean iterations per policy, divided by the number of joint actions."""
    seconds: float
    """CPU time of training its policies (process time, so other load does not count)."""
    group: str
    """OP and VSOP: the group used by the first policy (its description)."""


@dataclasses.dataclass(frozen=True)
class GameOutcome:
    """Every learner on one game, and the game's exact figures."""

    learners: dict[str, LearnerOutcome]
    """Per learner."""
    ceiling: Ceiling
    """The label-free optimum."""
    ties: TieStats | None
    """Tie statistics (location games)."""
    exact_seconds: float
    """CPU time of the exact objectives, the optimum and the tie statistics."""


def evaluate_game(game: Game, algorithms: Sequence[str], seeds: Sequence[int],
                  base: TrainConfig, rng_seed: Sequence[int] | None = None,
                  verify: bool = True) -> GameOutcome:
    """
    Train every learner's policies on ``game`` and check them.

    :param game: the game.
    :param algorithms: learners.
    :param seeds: one policy per seed.
    :param base: shared hyper-parameters.
    :param rng_seed: prefix of each policy's generator seed (policy s uses
        ``default_rng([*rng_seed, s])``; default: ``default_rng(s)``, as policy files do).
    :param verify: compute each learner's exact objective and the agreement with it.
    """
    from astop_policy.core.game import LocationGame

    learners = {}
    for algorithm in algorithms:
        start = time.process_time()
        runs = [train(game, dataclasses.replace(base, algorithm=algorithm, seed=int(s)),
                      np.random.default_rng([*rng_seed, int(s)]) if rng_seed is not None
                      else policy_rng(int(s))) for s in seeds]
        seconds = time.process_time() - start
        joints = np.array([r.joint for r in runs])
        learners[algorithm] = [runs, joints, seconds]
    start = time.process_time()
    ceiling = label_free_optimum(game)
    out = {}
    for algorithm, (runs, joints, seconds) in learners.items():
        agreed = None
        if verify and algorithm != 'RANDOM':
            target = objective(game, algorithm, base.symmetries)
            agreed = agreement(game, algorithm, runs, target)
        group = runs[0].symmetry.describe() if runs[0].symmetry is not None else ''
        out[algorithm] = LearnerOutcome(
            pool_cross_play(game, joints).mean, self_play(game, joints).mean, agreed,
            float(np.mean([r.iterations for r in runs])) / game.size, seconds, group)
    ties = tie_stats(game) if isinstance(game, LocationGame) else None
    return GameOutcome(out, ceiling, ties, time.process_time() - start)


def _graph_task(args: tuple[Table1Config, int, int, int]) -> GameOutcome:
    """Train every learner on one random graph and check it."""
    config, n, m, index = args
    game = random_game(n, m, graph_rng(config.seed, n, m, index), scoring=config.scoring)
    return evaluate_game(game, config.algorithms, range(max(config.seeds, n)), config.train,
                         (config.seed, n, m, index))


@dataclasses.dataclass
class Table1Result:
    """Per cell and learner: mean normalised cross-play (and self-play) over graphs."""

    config: Table1Config
    """The protocol that produced it."""
    cross: dict[tuple[int, int], dict[str, Estimate]]
    """Cross-play reward per cell and learner: mean and SE over graphs."""
    selfplay: dict[tuple[int, int], dict[str, Estimate]]
    """Self-play reward per cell and learner: mean and SE over graphs."""
    ceiling: dict[tuple[int, int], Estimate]
    """The label-free optimum per cell: mean and SE over graphs."""
    agreement: dict[tuple[int, int], dict[str, tuple[int, int, int]]]
    """Per cell and learner: (policies in the exact argmax set, policies, undecided)."""
    iterations: dict[tuple[int, int], dict[str, float]]
    """Per cell and learner: mean iterations per policy per joint action."""
    ties: dict[tuple[int, int], dict[str, float]]
    """Per cell: fraction of graphs with each kind of tie (:class:`TieStats` fields)."""
    told_apart: dict[tuple[int, int], float]
    """Per cell: fraction of graphs whose OP-optimal orbits the descriptions tell apart."""
    cpu: dict[tuple[int, int], dict[str, float]]
    """Per cell: CPU seconds per graph of each learner's training, and of 'exact' (the
    objectives, the optimum and the tie statistics)."""
    seconds: dict[tuple[int, int], float]
    """Wall time per cell."""

    def _row(self, label: str, cells: Sequence[str]) -> str:
        return f'| {label} | ' + ' | '.join(cells) + ' |'

    def markdown(self) -> str:
        """Table 1, the convergence check and the tie statistics, as Markdown."""
        cfg = self.config
        head = ['learner'] + [f'({n},{m})' for n, m in cfg.cells]
        rule = ("the paper's stated rule (two robots on one location: reward 0)"
                if cfg.scoring == 'stated' else
                'colliders only (robots sharing a location score 0, the others keep L - C)')
        lines = [
            f'Normalised cross-play reward (1.0 = best joint action), mean +- standard error '
            f'over {cfg.graphs} random graphs per (robots, locations) cell, '
            f'max({cfg.seeds}, robots) independently trained policies per learner per graph; '
            f'collision rule: {rule}. OP uses the exact location-rule group of each graph; '
            'VSOP finds its own group from its sampled rewards. The label-free optimum is the '
            'best cross-play any policy can reach without relying on node labels, computed '
            'exactly per graph.',
            '',
            '| ' + ' | '.join(head) + ' |',
            '|' + '---|' * len(head),
        ]
        for a in cfg.algorithms:
            lines.append(self._row(a, [str(self.cross[c][a]) for c in cfg.cells]))
        lines.append(self._row('label-free optimum', [str(self.ceiling[c]) for c in cfg.cells]))
        if cfg.scoring == 'stated':
            lines.append(self._row('bound on RANDOM', [f'{random_bound(*c):.3f}'
                                                       for c in cfg.cells]))
        learning = [a for a in cfg.algorithms if a != 'RANDOM']
        lines += ['', 'Convergence: policies that committed into the argmax set of their own '
                  "learner's exact objective (undecided: the budget ran out before the decision "
                  'was made), and iterations per policy per joint action.', '',
                  '| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
        for a in learning:
            cells = []
            for c in cfg.cells:
                agreed, total, undecided = self.agreement[c][a]
                cells.append(f'{100 * agreed / total:.2f}% of {total} ({undecided} undecided, '
                             f'{self.iterations[c][a]:.1f}x)')
            lines.append(self._row(a, cells))
        names = {'symmetric': 'interchangeable locations',
                 'symmetric_optimum': 'symmetric optimum',
                 'swap_tie': 'swap tie at the optimum',
                 'accidental_optimum': 'accidental tie at the optimum',
                 'accidental_tie': 'accidental tie (any reward)',
                 'payoff_symmetry': 'payoff-only symmetry'}
        lines += ['', 'Ties: percent of graphs with each kind (see astop_policy.core.ties), and '
                  'with the OP-optimal orbits told apart by their label-free descriptions.', '',
                  '| kind | ' + ' | '.join(head[1:]) + ' |', '|' + '---|' * len(head)]
        for field, label in names.items():
            lines.append(self._row(label, [f'{100 * self.ties[c][field]:.1f}%'
                                           for c in cfg.cells]))
        lines.append(self._row('optima told apart', [f'{100 * self.told_apart[c]:.1f}%'
                                                     for c in cfg.cells]))
        return '\n'.join(lines) + '\n'

    def csv(self) -> str:
        """One row per cell and learner (the label-free optimum as learner LABEL-FREE)."""
        rows = ['robots,locations,learner,scoring,graphs,seeds,crossplay_mean,crossplay_sem,'
                'selfplay_mean,selfplay_sem,agreed,policies,undecided,iterations_per_action,'
                'seconds']
        cfg = self.config
        for c in cfg.cells:
            seeds = max(cfg.seeds, c[0])
            for a in cfg.algorithms:
                x, s = self.cross[c][a], self.selfplay[c][a]
                agreed, total, undecided = self.agreement[c].get(a, ('', '', ''))
                rows.append(f'{c[0]},{c[1]},{a},{cfg.scoring},{x.count},{seeds},{x.mean:.6f},'
                            f'{x.sem:.6f},{s.mean:.6f},{s.sem:.6f},{agreed},{total},'
                            f'{undecided},{self.iterations[c][a]:.3f},{self.seconds[c]:.2f}')
            z = self.ceiling[c]
            rows.append(f'{c[0]},{c[1]},LABEL-FREE,{cfg.scoring},{z.count},,{z.mean:.6f},'
                        f'{z.sem:.6f},,,,,,,{self.seconds[c]:.2f}')
        return '\n'.join(rows) + '\n'

    def ties_csv(self) -> str:
        """One row per cell: fraction of graphs with each kind of tie."""
        fields = TieStats.FIELDS + ('told_apart',)
        rows = ['robots,locations,scoring,graphs,' + ','.join(fields)]
        for c in self.config.cells:
            values = [self.ties[c][f] for f in TieStats.FIELDS] + [self.told_apart[c]]
            rows.append(f'{c[0]},{c[1]},{self.config.scoring},{self.config.graphs},'
                        + ','.join(f'{v:.4f}' for v in values))
        return '\n'.join(rows) + '\n'


def write_table1(out: pathlib.Path, result: Table1Result) -> list[pathlib.Path]:
    """
    Write a Table 1 run's Markdown, CSV and ties CSV into ``out`` (created if missing).

    :returns: the files written.
    :raises ConfigError: when one of them exists (an output file is never overwritten).
    """
    out.mkdir(parents=True, exist_ok=True)
    files = [out / 'table1.md', out / 'table1.csv', out / 'table1_ties.csv']
    for path, text in zip(files, (result.markdown(), result.csv(), result.ties_csv())):
        write_new(path, text, ConfigError)
    return files


def _estimate(values: Sequence[float]) -> Estimate:
    arr = np.asarray(values, dtype=float)
    sem = float(arr.std(ddof=1) / math.sqrt(arr.size)) if arr.size > 1 else math.nan
    return Estimate(float(arr.mean()), sem, int(arr.size))


def _pool(workers: int):  # noqa: ANN202
    if workers <= 1:
        return None
    context = multiprocessing.get_context('fork')
    return concurrent.futures.ProcessPoolExecutor(workers, mp_context=context)


def table1(config: Table1Config,
           progress: Callable[[tuple[int, int], int], None] | None = None) -> Table1Result:
    """Run the Table 1 protocol, graphs spread over ``config.workers`` processes."""
    config.validate()
    cross, selfplay, ceiling, agreed, iterations, ties, apart, cpu, seconds = (
        {} for _ in range(9))
    pool = _pool(config.workers)
    try:
        for n, m in config.cells:
            start = time.perf_counter()
            tasks = [(config, n, m, i) for i in range(config.graphs)]
            results: list[GameOutcome] = []
            chunks = max(1, min(16, config.graphs // (4 * config.workers)))
            mapper = pool.map(_graph_task, tasks, chunksize=chunks) if pool else map(
                _graph_task, tasks)
            for r in mapper:
                results.append(r)
                if progress is not None:
                    progress((n, m), len(results))
            cell = (n, m)
            cross[cell] = {a: _estimate([r.learners[a].cross for r in results])
                           for a in config.algorithms}
            selfplay[cell] = {a: _estimate([r.learners[a].selfplay for r in results])
                              for a in config.algorithms}
            ceiling[cell] = _estimate([r.ceiling.normalised for r in results])
            agreed[cell] = {a: (sum(r.learners[a].agreement.agreed for r in results),
                                sum(r.learners[a].agreement.policies for r in results),
                                sum(r.learners[a].agreement.undecided for r in results))
                            for a in config.algorithms if a != 'RANDOM'}
            iterations[cell] = {a: float(np.mean([r.learners[a].iterations for r in results]))
                                for a in config.algorithms}
            ties[cell] = {f: float(np.mean([getattr(r.ties, f) for r in results]))
                          for f in TieStats.FIELDS}
            apart[cell] = float(np.mean([r.ceiling.told_apart for r in results]))
            cpu[cell] = {a: float(np.mean([r.learners[a].seconds for r in results]))
                         for a in config.algorithms}
            cpu[cell]['exact'] = float(np.mean([r.exact_seconds for r in results]))
            seconds[cell] = time.perf_counter() - start
    finally:
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    return Table1Result(config, cross, selfplay, ceiling, agreed, iterations, ties, apart, cpu,
                        seconds)
