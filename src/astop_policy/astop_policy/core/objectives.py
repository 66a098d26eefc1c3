"""
Exact objectives of the learners, the label-free optimum, and convergence checks.

Each learner commits to the argmax of its own objective (:mod:`astop_policy.core.learners`);
here those objectives are computed exactly, without sampling, so that a trained policy can be
checked against them:

* SP: R(a).
* OP: J(a) = E R(a_0, phi_1(a_1), ..., phi_{n-1}(a_{n-1})), each phi_k drawn as OP draws it;
  for a group, each partner's action is uniform over its orbit. Computed by averaging the
  payoff tensor over every partner axis with the seat's averaging matrix.
* ASTOP: the crossover value X(a) = E_b E_mask R(cross(a, b, mask)), b uniform over a's whole
  reward class (ASTOP has tracked every joint action by the end of its sweep), each seat from
  a or b with probability 1/2. Small classes are evaluated pair by pair; a class with more than
  |A|^(1/2) members by contracting its indicator tensor with the payoff once per crossover
  mask. On location graphs only the actions that can reach the best value are evaluated:
  every child's reward is at most (1/n) sum_k max(0, u_k(child_k)) under either collision rule,
  so X(a) <= (U+(a) + mean over a's class of U+)/2 with U+(a) = (1/n) sum_k max(0, u_k(a_k)),
  and an action whose bound is below an exactly known value cannot be in the argmax.
* VSOP: OP's J under the group found by the payoff search of the game's table (what VSOP
  finds from its samples, which cover every joint action); VSOP then keeps the tied optima
  with the smallest label-free name.

The *label-free optimum* (:func:`label_free_optimum`) is the best expected cross-play that
policies may reach when they may not rely on labels. Trained policies are interchangeable
under relabeling by the full symmetry group G, so each seat's action is distributed
G-invariantly; the expected reward of independently drawn seats is multilinear in the seats'
distributions, so its maximum is at a vertex: every seat uniform over one orbit. Its value is
therefore max_a J(a) under G (for a group, averaging seat 0 over its orbit too changes
nothing). When several OP-optimal joint actions are not symmetric to each other, label-free
policies can still agree on one of them by a convention on a description that uses no ids:
for location graphs each seat's orbit is named by the value and the path costs from every
start of its locations, which tells different orbits apart by construction; for normal-form
games by the payoff search's colours, which may fail to (the result says so).
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

from astop_policy.core.game import Game, LocationGame
from astop_policy.core.learners import _Astop, TrainResult
from astop_policy.core.symmetries import SymmetrySet
import numpy as np


def op_values(game: Game, symmetry: SymmetrySet) -> np.ndarray:
    """Return OP's exact objective J for every flat joint action (raw)."""
    values = game.payoff
    for k in range(1, game.n_players):
        moved = np.tensordot(values, symmetry.averaging[k], axes=([k], [1]))
        values = np.moveaxis(moved, -1, k)
    return np.ascontiguousarray(values).ravel()


def _tracked(game: Game) -> _Astop:
    astop = _Astop(game)
    astop.track(np.arange(game.size), distinct=True)
    return astop


def _class_tensor_values(game: Game, members: np.ndarray) -> np.ndarray:
    """Exact crossover values of all members of one class, by tensor contraction."""
    n = game.n_players
    indicator = np.zeros(game.size)
    indicator[members] = 1.0
    indicator = indicator.reshape(game.n_actions)
    total = np.zeros(game.n_actions)
    for mask in range(1 << n):
        from_a = tuple(k for k in range(n) if mask >> k & 1)
        from_b = tuple(k for k in range(n) if not mask >> k & 1)
        counts = indicator.sum(axis=from_a, keepdims=True) if from_a else indicator
        part = game.payoff * counts
        total = total + (part.sum(axis=from_b, keepdims=True) if from_b else part)
    return total.ravel()[members] / (members.size * (1 << n))


def _upper_bounds(game: LocationGame) -> np.ndarray:
    """Return the bound on X(a) of the module docstring for every flat joint action (raw)."""
    n = game.n_players
    u = np.maximum(game.graph.utilities, 0.0)
    plus = np.zeros(game.n_actions)
    for k in range(n):
        shape = [1] * n
        shape[k] = game.n_actions[k]
        plus = plus + u[k].reshape(shape)
    plus = plus.ravel() / n
    key = game.reward_classes[0]
    mean = np.bincount(key, weights=plus) / np.bincount(key)
    return (plus + mean[key]) / 2


@dataclasses.dataclass(frozen=True)
class CrossoverValues:
    """ASTOP's exact objective where it matters."""

    values: np.ndarray
    """X(a) per flat joint action (raw); NaN where not evaluated (the bound rules it out)."""
    argmax: np.ndarray
    """Flat joint actions with the largest X (within the game's tolerance)."""
    best: float
    """The largest X (raw)."""


def crossover_values(game: Game, astop: _Astop | None = None) -> CrossoverValues:
    """
    Compute ASTOP's crossover values exactly (module docstring) and their argmax.

    :param game: the game.
    :param astop: a learner that has tracked every joint action (built here by default).
    """
    astop = astop or _tracked(game)
    key, order, offsets = game.reward_classes
    sizes = np.diff(offsets)
    values = np.full(game.size, np.nan)
    single = sizes[key] == 1
    values[single] = game.flat[single]
    is_big = sizes * sizes > game.size
    bound = _upper_bounds(game) if isinstance(game, LocationGame) else None
    best = np.nanmax(values) if single.any() else -np.inf
    done_class = np.zeros(len(sizes), dtype=bool)
    done_class[sizes == 1] = True
    if bound is None:
        todo = np.flatnonzero(~single)
    else:
        todo = np.flatnonzero(~single)
        todo = todo[np.argsort(-bound[todo], kind='stable')]
    chunk = 4096
    pos = 0
    while pos < todo.size:
        if bound is not None and bound[todo[pos]] < best - game.tolerance:
            break
        part = todo[pos:pos + chunk]
        if bound is not None:
            part = part[bound[part] >= best - game.tolerance]
        pos += chunk
        part = part[np.isnan(values[part])]
        in_big = is_big[key[part]]
        for k in np.flatnonzero(np.bincount(key[part[in_big]], minlength=sizes.size)):
            members = order[offsets[k]:offsets[k + 1]]
            values[members] = _class_tensor_values(game, members)
        small = part[~in_big]
        if small.size:
            values[small] = astop.exhaust(small)[0]
        if part.size:
            best = max(best, float(np.nanmax(values[part])))
    argmax = np.flatnonzero(values >= best - game.tolerance)
    return CrossoverValues(values, argmax, float(best))


def _argmax(values: np.ndarray, tolerance: float) -> np.ndarray:
    return np.flatnonzero(values >= values.max() - tolerance)


@dataclasses.dataclass(frozen=True)
class Objective:
    """One learner's exact objective on one game."""

    algorithm: str
    """'SP', 'OP', 'ASTOP' or 'VSOP'."""
    argmax: np.ndarray
    """Flat joint actions maximising it (within tolerance)."""
    best: float
    """Its maximum (raw)."""
    symmetry: SymmetrySet | None
    """The group it used (OP, VSOP)."""
    preferred: np.ndarray | None = None
    """VSOP: the argmax actions with the smallest label-free name (what VSOP commits to)."""
    values: np.ndarray | None = None
    """Per flat joint action (NaN where not needed), raw."""


def objective(game: Game, algorithm: str, symmetries: str = 'exact') -> Objective:
    """
    Compute a learner's exact objective and its argmax set on ``game``.

    :param game: the game.
    :param algorithm: 'SP', 'OP', 'ASTOP' or 'VSOP'.
    :param symmetries: OP's symmetry source ('exact' or 'given').
    """
    if algorithm == 'SP':
        return Objective('SP', _argmax(game.flat, game.tolerance), game.max_reward, None,
                         values=game.flat)
    if algorithm == 'ASTOP':
        cv = crossover_values(game)
        return Objective('ASTOP', cv.argmax, cv.best, None, values=cv.values)
    if algorithm == 'OP':
        sym = SymmetrySet.from_source(game, symmetries)
        values = op_values(game, sym)
        return Objective('OP', _argmax(values, game.tolerance), float(values.max()), sym,
                         values=values)
    if algorithm == 'VSOP':
        sym = SymmetrySet.searched(game, source='verified')
        values = op_values(game, sym)
        arg = _argmax(values, game.tolerance)
        names = [sym.group.describe_joint(game.digits[a]) for a in arg]
        smallest = min(names)
        preferred = arg[[i for i, name in enumerate(names) if name == smallest]]
        return Objective('VSOP', arg, float(values.max()), sym, preferred, values)
    raise ValueError(f'no objective for {algorithm!r}')


def location_descriptions(game: LocationGame) -> list[tuple[float, ...]]:
    """Per location: (value, path cost from each start), rounded to the tolerance: no ids."""
    graph = game.graph
    digits = max(0, int(-np.floor(np.log10(game.tolerance))))
    return [tuple(round(float(v), digits) for v in (graph.values[j], *graph.costs[:, j]))
            for j in range(len(graph.locations))]


@dataclasses.dataclass(frozen=True)
class Ceiling:
    """The label-free optimum of a game (module docstring)."""

    raw: float
    """Best expected cross-play reward of label-free policies (raw)."""
    normalised: float
    """The same divided by the game's best joint reward."""
    group: SymmetrySet
    """The full symmetry group used."""
    optima: int
    """Distinct OP-optimal orbit tuples (non-symmetric optima)."""
    told_apart: bool
    """Whether the label-free descriptions tell those optima apart (a convention can pick
    one); when False the value is an upper bound no policy here is known to reach."""


def label_free_optimum(game: Game) -> Ceiling:
    """Compute the label-free optimum exactly from the game's full group."""
    group = SymmetrySet.exact(game)
    values = op_values(game, group)
    arg = _argmax(values, game.tolerance)
    digits = game.digits[arg].astype(np.int64)
    tuples = {tuple(int(group.orbits[k][d]) for k, d in enumerate(row)) for row in digits}
    if isinstance(game, LocationGame):
        names = location_descriptions(game)
        described = {tuple(names[j] for j in t) for t in tuples}
    else:
        searched = group.group
        described = {searched.describe_joint(t) for t in tuples}
    best = float(values.max())
    return Ceiling(best, float(game.normalised(best)), group, len(tuples),
                   len(described) == len(tuples))


@dataclasses.dataclass(frozen=True)
class Agreement:
    """How many policies of one learner committed into its exact argmax set."""

    algorithm: str
    """The learner."""
    policies: int
    """Policies checked."""
    agreed: int
    """Policies whose committed joint action is in the argmax set."""
    preferred: int
    """VSOP: policies in its preferred (label-free convention) subset; else = agreed."""
    undecided: int
    """Policies whose budget ran out before the decision was made."""
    argmax_size: int
    """Size of the argmax set."""


def agreement(game: Game, algorithm: str, results: Sequence[TrainResult],
              target: Objective | None = None) -> Agreement:
    """
    Check trained policies against their learner's exact objective.

    :param game: the game they were trained on.
    :param algorithm: their learner.
    :param results: the training runs.
    :param target: the objective, if already computed.
    """
    if target is None:
        symmetries = results[0].config.symmetries if results else 'exact'
        target = objective(game, algorithm, symmetries)
    inside = set(target.argmax.tolist())
    preferred = set(target.preferred.tolist()) if target.preferred is not None else inside
    actions = [r.action for r in results]
    return Agreement(algorithm, len(results), sum(a in inside for a in actions),
                     sum(a in preferred for a in actions),
                     sum(not r.decided for r in results), len(inside))
