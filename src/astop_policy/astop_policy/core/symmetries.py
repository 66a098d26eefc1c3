"""
Symmetry groups of games, and the symmetry sets Other-Play draws from.

A symmetry is a relabeling of every seat's actions, phi = (phi_0, ..., phi_{n-1}) with phi_k a
permutation of seat k's actions, that leaves every joint reward unchanged:
R(phi_0(a_0), ..., phi_{n-1}(a_{n-1})) = R(a) for every joint action a. The symmetries form a
group G. Other-Play draws a symmetry uniformly from G independently for each partner (every
seat but seat 0) and learns the reward of the permuted joint action; drawing phi uniformly
from a group and applying phi_k to one action sends it to a uniformly random member of its
*orbit* under G's seat-k part, which is how it is sampled here. So OP under a group needs only
the per-seat orbits.

Where groups come from:

* ``exact``, location graphs (the *location rule*): locations are interchangeable when their
  value and their path cost from every start are equal. The group is every permutation within
  each class of interchangeable locations, applied to every seat alike: a product of symmetric
  groups, whose orbits are the classes.
* ``exact``, normal-form games (the *payoff search*): the full group of per-seat action
  permutations preserving the payoff, cycles included, found by :func:`payoff_group`
  (individualisation and refinement, every candidate verified on the whole payoff table). The
  search is bounded; a search cut short says so and its orbits are those of the symmetries
  found, a subgroup of the true group.
* ``verified``: the payoff search run by a learner on the rewards it has sampled (VSOP, see
  :mod:`astop_policy.core.learners`), not on the game.
* ``given``: the permutations listed in the graph or game file (each applied to every seat,
  each checked to leave the game invariant), plus the identity; phi is drawn uniformly from
  that list, which need not be a group.

The payoff search also yields *label-free colours*: a colour per seat and action computed from
the rewards alone (never from ids), equal for actions in one orbit. They name joint actions
canonically (:meth:`PayoffGroup.describe_joint`).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Sequence

from astop_policy.core.errors import GameError
from astop_policy.core.game import Game, LocationGame
import numpy as np

SOURCES = ('exact', 'given')

#: Default bound of the payoff search, in refinement passes.
SEARCH_BUDGET = 4000

_SEAT_MULT = np.array([0x9E3779B97F4A7C15, 0xC2B2AE3D27D4EB4F, 0x165667B19E3779F9,
                       0xD6E8FEB86659FD93, 0xFF51AFD7ED558CCD, 0xC4CEB9FE1A85EC53,
                       0x27D4EB2F165667C5, 0x94D049BB133111EB], dtype=np.uint64)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser, elementwise on uint64 (arithmetic modulo 2**64)."""
    with np.errstate(over='ignore'):
        x = x ^ (x >> np.uint64(30))
        x = x * np.uint64(0xBF58476D1CE4E5B9)
        x = x ^ (x >> np.uint64(27))
        x = x * np.uint64(0x94D049BB133111EB)
        return x ^ (x >> np.uint64(31))


def _seat_mult(k: int) -> np.uint64:
    base = _SEAT_MULT[k % len(_SEAT_MULT)]
    return np.uint64(base) + np.uint64(2 * (k // len(_SEAT_MULT)))


class _Cut(Exception):
    """The payoff search ran out of its budget."""


class _Refiner:
    """
    Colour refinement of a payoff table (1-dimensional Weisfeiler-Leman on its joint actions).

    A colouring gives each seat's actions a uint64 colour. One pass gives every joint action the
    hash of its reward class and its seats' colours, then re-colours each action of each seat
    with the hash of its old colour and the multiset (an order-free sum of hashes) of its joint
    actions' hashes. Passes repeat until no colour class splits. Every step is a function of
    rewards and colours only, so the colours are label-free and equivariant: a symmetry maps a
    refined colouring onto the refinement of the mapped colouring.
    """

    def __init__(self, table: np.ndarray, key: np.ndarray, budget: int) -> None:
        self.shape = table.shape
        self.n = table.ndim
        self.base = _mix(key.astype(np.uint64).reshape(self.shape) + np.uint64(0x51ED27))
        self.budget = budget
        self.used = 0

    def refine(self, colours: list[np.ndarray], bounded: bool = True) -> list[np.ndarray]:
        """Return the stable refinement of ``colours``; raises _Cut past the budget."""
        cells = [np.unique(c).size for c in colours]
        while True:
            if bounded and self.used >= self.budget:
                raise _Cut()
            self.used += 1
            h = self.base
            for k in range(self.n):
                shape = [1] * self.n
                shape[k] = self.shape[k]
                h = h + colours[k].reshape(shape) * _seat_mult(k)
            h = _mix(h)
            new = []
            for k in range(self.n):
                axes = tuple(j for j in range(self.n) if j != k)
                signature = h.sum(axis=axes, dtype=np.uint64) if axes else h
                new.append(_mix(colours[k] * np.uint64(0x2545F4914F6CDD1D) + _mix(signature)))
            counts = [np.unique(c).size for c in new]
            colours = new
            if counts == cells:
                return colours
            cells = counts


def _individualise(colours: list[np.ndarray], seat: int, action: int,
                   depth: int) -> list[np.ndarray]:
    out = [c.copy() for c in colours]
    out[seat][action:action + 1] = _mix(out[seat][action:action + 1]
                                        + np.uint64(0x7F4A7C15) * np.uint64(depth + 1))
    return out


def _same_multisets(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(np.array_equal(np.sort(x), np.sort(y)) for x, y in zip(a, b))


@dataclasses.dataclass(frozen=True, eq=False)
class PayoffGroup:
    """The outcome of :func:`payoff_group`."""

    orbits: tuple[np.ndarray, ...]
    """Per seat: for each action, the smallest action of its orbit (a representative)."""
    generators: tuple[tuple[np.ndarray, ...], ...]
    """The verified symmetries found, each one permutation per seat."""
    colours: tuple[np.ndarray, ...]
    """Per seat: each action's label-free colour (uint64), equal within an orbit."""
    complete: bool
    """False when the search ran out of its budget (the group may then be larger)."""
    refinements: int
    """Refinement passes the search used."""
    budget: int
    """Its bound in refinement passes."""

    def describe_joint(self, joint: Sequence[int]) -> tuple[int, ...]:
        """Return the label-free name of a joint action: its seats' colours."""
        return tuple(int(self.colours[k][int(a)]) for k, a in enumerate(joint))


def payoff_group(table: np.ndarray, tolerance: float, budget: int = SEARCH_BUDGET) -> PayoffGroup:
    """
    Search the group of per-seat action permutations that preserve a payoff table.

    Rewards within ``tolerance`` count as equal. Candidates come from individualisation and
    refinement: to test whether some symmetry maps action x of seat k to action y, colour x
    and y specially in two copies of the refined colouring, refine both, compare their colour
    multisets, and branch on the actions of the first non-singleton cell until the colourings
    are discrete; a discrete pair defines one permutation per seat, which is kept only when it
    leaves every entry of the table unchanged. The pairs tried are those inside one colour cell,
    skipping pairs already joined by the symmetries found, so the orbits come out exact when
    the search completes. Exhaustive backtracking, bounded by ``budget`` refinement passes; the
    exchange of x and y in every seat where they share a colour is tried first.

    :param table: payoff array, one axis per seat.
    :param tolerance: absolute reward tolerance.
    :param budget: refinement passes allowed.
    :returns: orbits, generators, label-free colours and whether the search completed.
    """
    table = np.asarray(table, dtype=float)
    flat = table.ravel()
    order = np.argsort(flat, kind='stable')
    breaks = np.r_[True, np.diff(flat[order]) > tolerance]
    key = np.empty(flat.size, dtype=np.int64)
    key[order] = np.cumsum(breaks) - 1
    n, shape = table.ndim, table.shape
    refiner = _Refiner(table, key, budget)
    start = [np.zeros(m, dtype=np.uint64) for m in shape]
    parent = [np.arange(m) for m in shape]
    generators: list[tuple[np.ndarray, ...]] = []

    def find(k: int, x: int) -> int:
        while parent[k][x] != x:
            parent[k][x] = parent[k][parent[k][x]]
            x = parent[k][x]
        return int(x)

    def invariant(perm: tuple[np.ndarray, ...]) -> bool:
        moved = table
        for k in range(n):
            moved = np.take(moved, perm[k], axis=k)
        return bool(np.abs(moved - table).max() <= tolerance)

    def extend(ca: list[np.ndarray], cb: list[np.ndarray], depth: int):  # noqa: ANN202
        ca, cb = refiner.refine(ca), refiner.refine(cb)
        if not _same_multisets(ca, cb):
            return None
        for k in range(n):
            values, counts = np.unique(ca[k], return_counts=True)
            if counts.max() > 1:
                colour = values[np.argmax(counts > 1)]
                x = int(np.flatnonzero(ca[k] == colour)[0])
                for y in np.flatnonzero(cb[k] == colour):
                    found = extend(_individualise(ca, k, x, depth),
                                   _individualise(cb, k, int(y), depth), depth + 1)
                    if found is not None:
                        return found
                return None
        perm = []
        for k in range(n):
            where_b = {int(c): j for j, c in enumerate(cb[k])}
            perm.append(np.array([where_b[int(c)] for c in ca[k]], dtype=np.int64))
        perm = tuple(perm)
        return perm if invariant(perm) else None

    def swap(colours: list[np.ndarray], x: int, y: int):  # noqa: ANN202
        # The cheapest candidate first: exchange x and y in every seat where both exist with
        # one colour (a location swapped for every robot, a lever for every player).
        perm = []
        for j in range(n):
            p = np.arange(shape[j])
            if max(x, y) < shape[j] and colours[j][x] == colours[j][y]:
                p[[x, y]] = p[[y, x]]
            perm.append(p)
        perm = tuple(perm)
        return perm if invariant(perm) else None

    complete = True
    colours = refiner.refine(start, bounded=False)
    try:
        for k in range(n):
            for colour in np.unique(colours[k]):
                remaining = [int(x) for x in np.flatnonzero(colours[k] == colour)]
                while len(remaining) > 1:
                    x = remaining[0]
                    for y in remaining[1:]:
                        if find(k, y) == find(k, x):
                            continue
                        perm = swap(colours, x, y)
                        if perm is None:
                            perm = extend(_individualise(colours, k, x, 0),
                                          _individualise(colours, k, y, 0), 1)
                        if perm is None:
                            continue
                        generators.append(perm)
                        for j in range(n):
                            for z in range(shape[j]):
                                a, b = find(j, z), find(j, int(perm[j][z]))
                                if a != b:
                                    parent[j][max(a, b)] = min(a, b)
                    remaining = [y for y in remaining[1:] if find(k, y) != find(k, x)]
    except _Cut:
        complete = False
    orbits = tuple(np.array([find(k, x) for x in range(shape[k])], dtype=np.int64)
                   for k in range(n))
    for arr in orbits:
        arr.setflags(write=False)
    return PayoffGroup(orbits, tuple(generators), tuple(colours), complete, refiner.used,
                       budget)


def _classes_to_orbits(classes: Sequence[np.ndarray], m: int) -> np.ndarray:
    rep = np.arange(m)
    for c in classes:
        rep[np.asarray(c)] = int(np.min(c))
    rep.setflags(write=False)
    return rep


@dataclasses.dataclass(frozen=True, eq=False)
class SymmetrySet:
    """A set Phi of symmetries and a vectorised way to apply random members of it."""

    source: str
    """'exact' (computed from the game), 'verified' (found by a learner from its samples) or
    'given' (listed in the file)."""
    method: str
    """'location rule', 'payoff search' or 'listed'."""
    n_actions: tuple[int, ...]
    """Actions per seat."""
    orbits: tuple[np.ndarray, ...]
    """For groups: per seat, each action's orbit representative (empty for 'given')."""
    permutations: np.ndarray
    """For 'given': shape (k, m), the listed permutations with the identity first."""
    labels: tuple[tuple[int, ...], ...]
    """Per seat action labels, for descriptions."""
    group: PayoffGroup | None = None
    """The payoff search's result (None for the location rule and 'given')."""

    @classmethod
    def location_rule(cls, game: LocationGame) -> 'SymmetrySet':
        """Build a location graph's group by the location rule (module docstring)."""
        m = game.n_actions[0]
        rep = _classes_to_orbits(game.interchangeable_classes(), m)
        return cls('exact', 'location rule', game.n_actions, (rep,) * game.n_players,
                   np.arange(m)[None, :], game.action_labels)

    @classmethod
    def searched(cls, game: Game, table: np.ndarray | None = None, source: str = 'exact',
                 budget: int = SEARCH_BUDGET) -> 'SymmetrySet':
        """
        Build the group found by :func:`payoff_group`.

        :param game: the game (for its shape, tolerance and labels).
        :param table: the payoff table to search (default: the game's own; a learner passes
            the rewards it sampled).
        :param source: 'exact' or 'verified'.
        :param budget: the search's bound in refinement passes.
        """
        table = game.payoff if table is None else np.asarray(table, dtype=float)
        if table.shape != game.n_actions:
            raise GameError(f'{game.name}: a table of shape {table.shape} is not a payoff of '
                            f'shape {game.n_actions}')
        found = payoff_group(table, game.tolerance, budget)
        return cls(source, 'payoff search', game.n_actions, found.orbits,
                   np.empty((0, 0), dtype=np.int64), game.action_labels, found)

    @classmethod
    def exact(cls, game: Game, budget: int = SEARCH_BUDGET) -> 'SymmetrySet':
        """Build the exact group: the location rule for graphs, else the payoff search."""
        if isinstance(game, LocationGame):
            return cls.location_rule(game)
        return cls.searched(game, budget=budget)

    @classmethod
    def given(cls, game: Game) -> 'SymmetrySet':
        """
        Build the set of the symmetries listed with the game, plus the identity.

        :raises GameError: if the game lists none.
        """
        if not game.given_symmetries:
            raise GameError(f'{game.name}: no symmetries are given in its file; use the exact '
                            "symmetries (symmetries='exact') instead")
        m = game.n_actions[0]
        perms = [np.arange(m)] + [p for p in game.given_symmetries
                                  if not np.array_equal(p, np.arange(m))]
        return cls('given', 'listed', game.n_actions, (), np.vstack(perms), game.action_labels)

    @classmethod
    def from_source(cls, game: Game, source: str) -> 'SymmetrySet':
        """Build the set named by ``source`` ('exact' or 'given')."""
        if source == 'exact':
            return cls.exact(game)
        if source == 'given':
            return cls.given(game)
        raise GameError(f'unknown symmetry source {source!r}; expected one of {SOURCES}')

    @property
    def complete(self) -> bool:
        """Return False when a payoff search was cut short by its budget."""
        return self.group is None or self.group.complete

    @property
    def trivial(self) -> bool:
        """Return True when Phi holds only the identity (OP then learns exactly like SP)."""
        if self.source == 'given':
            return len(self.permutations) == 1
        return all(np.array_equal(rep, np.arange(rep.size)) for rep in self.orbits)

    def orbit_classes(self, seat: int) -> list[np.ndarray]:
        """Return the orbits (size >= 2) of a seat's actions, each sorted."""
        rep = self.orbits[seat]
        return [np.flatnonzero(rep == r) for r in np.unique(rep) if np.sum(rep == r) > 1]

    def describe(self) -> str:
        """Return a one-line description for reports, e.g. "exact (location rule): {3,5}"."""
        if self.source == 'given':
            return f'given: {len(self.permutations) - 1} permutation(s) plus the identity'
        head = f'{self.source} ({self.method}'
        if self.group is not None:
            g = self.group
            head += (f', {"complete" if g.complete else "CUT SHORT"} after {g.refinements} '
                     f'refinement passes, {len(g.generators)} generator(s)')
        head += ')'
        per_seat = []
        for k in range(len(self.n_actions)):
            classes = self.orbit_classes(k)
            labels = self.labels[k]
            per_seat.append(' '.join('{' + ','.join(str(labels[x]) for x in c) + '}'
                                     for c in classes) or 'none')
        if len(set(per_seat)) == 1:
            body = per_seat[0] if per_seat[0] != 'none' else 'none (identity only)'
            body = f'orbits {body}' if self.method == 'payoff search' else body
        else:
            body = '; '.join(f'seat {k} orbits {s}' for k, s in enumerate(per_seat))
        tail = '' if self.complete else '; the search was cut short, the group may be larger'
        return f'{head}: {body}{tail}'

    @functools.cached_property
    def _lookup(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per seat (members, start, size): action a's orbit is members[start[a]:+size[a]]."""
        out = []
        for rep in self.orbits:
            order = np.argsort(rep, kind='stable')
            ranked = rep[order]
            first = np.r_[True, ranked[1:] != ranked[:-1]]
            starts = np.flatnonzero(first)
            sizes = np.diff(np.r_[starts, rep.size])
            group = np.cumsum(first) - 1
            start = np.empty(rep.size, dtype=np.int64)
            size = np.empty(rep.size, dtype=np.int64)
            start[order] = starts[group]
            size[order] = sizes[group]
            out.append((order.astype(np.int64), start, size))
        return out

    def permute(self, actions: np.ndarray, seat: int, rng: np.random.Generator) -> np.ndarray:
        """
        phi_seat(a) for each entry of ``actions`` (one seat's actions), each phi drawn alone.

        :param actions: integer array of the seat's actions, any shape.
        :param seat: the seat the actions belong to.
        :param rng: the random generator to draw from.
        :returns: an array of the same shape.
        """
        actions = np.asarray(actions, dtype=np.int64)
        if self.source == 'given':
            idx = rng.integers(0, len(self.permutations), size=actions.shape)
            return self.permutations[idx, actions]
        members, start, size = self._lookup[seat]
        draw = (rng.random(actions.shape) * size[actions]).astype(np.int64)
        return members[start[actions] + draw]

    @functools.cached_property
    def averaging(self) -> tuple[np.ndarray, ...]:
        """
        Per seat the matrix M with M[x, y] = P(phi(x) = y) for phi drawn as OP draws it.

        For groups M averages uniformly over each orbit; for 'given' it is the mean of the
        listed permutation matrices.
        """
        out = []
        for k, m in enumerate(self.n_actions):
            mat = np.zeros((m, m))
            if self.source == 'given':
                for perm in self.permutations:
                    mat[np.arange(m), perm] += 1.0 / len(self.permutations)
            else:
                rep = self.orbits[k]
                same = rep[:, None] == rep[None, :]
                mat = same / same.sum(axis=1, keepdims=True)
            mat.setflags(write=False)
            out.append(mat)
        return tuple(out)

    def partner_outcomes(self, game: Game) -> np.ndarray:
        """Per flat joint action, how many partner actions OP's draw can produce (>= 1)."""
        support = [np.count_nonzero(mat, axis=1) for mat in self.averaging]
        total = np.ones(game.size, dtype=np.int64)
        for k in range(1, game.n_players):
            total *= support[k][game.digits[:, k]]
        return total
