"""
Policy files: one JSON document per training run (never pickle).

Schema ``astop-policy`` version 1 (see docs/policy-format.md)::

    {
      "schema": "astop-policy", "schema_version": 1,
      "policy_id": "fig3-astop-s07", "algorithm": "ASTOP", "seed": 7,
      "hyperparameters": {...}, "iterations": 116, "decided": true,
      "game": {"kind": "location-graph", "name": "fig3", "fingerprint": "<sha256>",
               "n_actions": [4, 4], "scoring": "stated"},
      "joint_action": [0, 1],
      "seats": [{"seat": 0, "start": 0, "location": 2, "path": [0, 2]}, ...],
      "training_reward": {"raw": 0.8, "normalised": 0.8},
      "symmetries": null,
      "values": [{"joint_action": [0, 1], "locations": [2, 3], "q": 0.8, "count": 0,
                  "exact": true, "reward_normalised": 0.8, "class_size": 2}, ...]
    }

``joint_action`` holds per-seat action indices; for location graphs ``seats`` spells them out
as location ids with the flight path of each seat. ``values`` lists the committed joint action
first, then the other joint actions with the highest learned values Q (raw reward units, the
learner's estimate of the reward its learning step sees; ``exact`` when every draw of that
step was evaluated): the committed choice is their argmax, ties broken by the run's seeded
priority.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import pathlib
from typing import Any

from astop_policy.core.datafile import brief, load_json
from astop_policy.core.errors import PolicyFileError
from astop_policy.core.game import Game, LocationGame, SCORING_RULES
from astop_policy.core.graph import Graph, MAX_NODE_ID
from astop_policy.core.learners import ALGORITHMS, TrainResult
from astop_policy.core.outfile import write_new
import numpy as np

SCHEMA = 'astop-policy'
SCHEMA_VERSION = 1
TOP_VALUES = 8
#: Longest policy id or game name, characters.
MAX_NAME_CHARS = 200


def game_fingerprint(game: Game) -> str:
    """
    Return the graph's fingerprint for location games; sha256 of the payoff table otherwise.

    A location game under the 'colliders' rule is another game: its fingerprint is the sha256
    of the graph's fingerprint and the rule's name.
    """
    if isinstance(game, LocationGame):
        if game.scoring == 'stated':
            return game.graph.fingerprint
        return hashlib.sha256(f'{game.graph.fingerprint}:{game.scoring}'.encode()).hexdigest()
    digest = hashlib.sha256(repr(game.n_actions).encode())
    digest.update(np.ascontiguousarray(game.payoff, dtype='<f8').tobytes())
    return digest.hexdigest()


@dataclasses.dataclass(frozen=True)
class SeatChoice:
    """What one seat of a policy's joint action does on a location graph."""

    seat: int
    """Seat index (into the graph's agent list)."""
    start: int
    """Start node id of the seat."""
    location: int
    """Goal location id."""
    path: tuple[int, ...]
    """Node ids from start to goal (the path rule's cheapest admissible path)."""


@dataclasses.dataclass(frozen=True)
class Policy:
    """A loaded, validated policy file."""

    policy_id: str
    """Identifier, unique among the files of a study (e.g. 'fig3-astop-s07')."""
    algorithm: str
    """'SP', 'OP', 'ASTOP', 'VSOP' or 'RANDOM'."""
    seed: int
    """Seed of the training run."""
    game_kind: str
    """'location-graph' or 'normal-form'."""
    game_name: str
    """Name of the graph or game trained on."""
    fingerprint: str
    """Fingerprint of the graph or game trained on."""
    n_actions: tuple[int, ...]
    """Actions per seat of that game."""
    joint_action: tuple[int, ...]
    """The committed joint action, per-seat action indices."""
    seats: tuple[SeatChoice, ...]
    """Per seat location and path (location graphs only; empty otherwise)."""
    scoring: str
    """Collision rule of the location game trained on ('stated' when the file has none)."""
    document: dict[str, Any]
    """The whole JSON document as loaded."""

    @property
    def n_seats(self) -> int:
        """Return the number of seats of the joint action."""
        return len(self.joint_action)

    def choice(self, seat: int) -> SeatChoice:
        """
        Return the location and path this policy flies in ``seat``.

        :raises PolicyFileError: for a seat the policy does not have.
        """
        if not 0 <= seat < len(self.seats):
            raise PolicyFileError(f'policy {self.policy_id} has seats 0..{len(self.seats) - 1}, '
                                  f'not {seat}')
        return self.seats[seat]

    def check_game(self, game: Game, source: str = '') -> None:
        """
        Refuse a game other than the one the policy was trained on.

        :raises PolicyFileError: naming both fingerprints when they differ.
        """
        where = f'{source}: ' if source else ''
        have = game_fingerprint(game)
        if have != self.fingerprint:
            raise PolicyFileError(
                f'{where}policy {self.policy_id} was trained on {self.game_kind} '
                f"'{self.game_name}' (fingerprint {self.fingerprint[:12]}), not on "
                f"'{game.name}' (fingerprint {have[:12]})")


def policy_document(result: TrainResult, policy_id: str) -> dict[str, Any]:
    """Build the JSON document of a trained policy."""
    game = result.game
    cfg = result.config
    graph: Graph | None = game.graph if isinstance(game, LocationGame) else None
    joint = [int(a) for a in result.joint]
    seats = []
    if graph is not None:
        for k, a in enumerate(joint):
            path = graph.paths[k][a]
            seats.append({'seat': k, 'start': graph.agents[k], 'location': graph.locations[a],
                          'path': list(path.nodes)})
    visited = np.flatnonzero(np.isfinite(result.q))
    q = result.q[visited]
    ranked = [int(i) for i in visited[np.lexsort((visited, -q))] if i != result.action]
    values = []
    for idx in [result.action] + ranked[:TOP_VALUES - 1]:
        entry: dict[str, Any] = {'joint_action': [int(a) for a in game.digits[idx]]}
        if graph is not None:
            entry['locations'] = [graph.locations[int(a)] for a in game.digits[idx]]
        entry['q'] = float(result.q[idx])
        entry['count'] = int(result.counts[idx])
        entry['exact'] = bool(result.exact[idx])
        entry['reward_normalised'] = float(game.normalised(game.flat[idx]))
        if result.astop is not None:
            entry['class_size'] = int(result.astop.class_of(int(idx)).size)
        values.append(entry)
    raw = result.training_reward()
    return {
        'schema': SCHEMA,
        'schema_version': SCHEMA_VERSION,
        'policy_id': policy_id,
        'algorithm': cfg.algorithm,
        'seed': cfg.seed,
        'hyperparameters': cfg.hyperparameters(),
        'iterations': result.iterations,
        'decided': result.decided,
        'game': {'kind': 'location-graph' if graph is not None else 'normal-form',
                 'name': game.name, 'fingerprint': game_fingerprint(game),
                 'n_actions': list(game.n_actions),
                 **({'scoring': game.scoring} if graph is not None else {})},
        'joint_action': joint,
        'seats': seats,
        'training_reward': {'raw': raw, 'normalised': float(game.normalised(raw))},
        'symmetries': result.symmetry.describe() if result.symmetry is not None else None,
        'equivalence_classes': (len(result.astop.classes()) if result.astop is not None
                                else None),
        'values': values,
    }


def dumps(document: dict[str, Any]) -> str:
    """Canonical text of a policy document: same document, same bytes."""
    return json.dumps(document, indent=1, ensure_ascii=True, allow_nan=False) + '\n'


def save_policy(path: str | os.PathLike[str], result: TrainResult, policy_id: str,
                replace: bool = False) -> Policy:
    """
    Write a trained policy's file and return it as loaded back.

    :param replace: rewrite an existing file (``astop policies`` regenerates the shipped
        ones); by default an existing file, or a symlink where it goes, is an error.
    :raises PolicyFileError: if the file exists (without ``replace``) or cannot be written.
    """
    document = policy_document(result, policy_id)
    target = pathlib.Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PolicyFileError(f'{target.parent}: cannot create it ({exc.strerror})') from None
    if replace:
        try:
            target.write_text(dumps(document))
        except OSError as exc:
            raise PolicyFileError(f'{target}: cannot write policy file ({exc.strerror})'
                                  ) from None
    else:
        write_new(target, dumps(document), PolicyFileError)
    return policy_from_document(document, str(target))


def _get(doc: Any, key: str, kind: type | tuple[type, ...], source: str, where: str = '') -> Any:
    if not isinstance(doc, dict) or key not in doc:
        raise PolicyFileError(f"{source}: missing field '{where}{key}'")
    value = doc[key]
    if kind is int and isinstance(value, bool) or not isinstance(value, kind):
        names = kind.__name__ if isinstance(kind, type) else '/'.join(k.__name__ for k in kind)
        raise PolicyFileError(f"{source}: field '{where}{key}' must be {names}, "
                              f'got {type(value).__name__}')
    return value


def _int_list(values: Any, source: str, field: str) -> tuple[int, ...]:
    if not isinstance(values, list) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in values):
        raise PolicyFileError(f"{source}: field '{field}' must be a list of integers")
    return tuple(values)


def _node_ids(values: tuple[int, ...], source: str, field: str) -> tuple[int, ...]:
    """Refuse node ids that do not fit the int32 fields of Decision (location, path)."""
    for v in values:
        if not 0 <= v <= MAX_NODE_ID:
            raise PolicyFileError(f"{source}: field '{field}' holds {v}, not a node id in "
                                  f'0..{MAX_NODE_ID} (ids are int32 in messages)')
    return values


def _name(value: str, source: str, field: str) -> str:
    if not value:
        raise PolicyFileError(f"{source}: field '{field}' is empty")
    if len(value) > MAX_NAME_CHARS:
        raise PolicyFileError(f"{source}: field '{field}' has {len(value)} characters, more "
                              f'than the limit of {MAX_NAME_CHARS}')
    return value


def policy_from_document(doc: Any, source: str = '<policy>') -> Policy:
    """
    Validate a parsed policy document.

    :raises PolicyFileError: naming the field when anything is missing or inconsistent.
    """
    if not isinstance(doc, dict):
        raise PolicyFileError(f'{source}: a policy file must hold a JSON object')
    schema = doc.get('schema')
    if schema != SCHEMA:
        raise PolicyFileError(f'{source}: not an ASTOP policy file (schema {brief(schema)}, '
                              f"expected '{SCHEMA}')")
    version = doc.get('schema_version')
    if version != SCHEMA_VERSION:
        raise PolicyFileError(f'{source}: policy schema version {brief(version)} is not '
                              f'supported (this build reads version {SCHEMA_VERSION})')
    policy_id = _name(_get(doc, 'policy_id', str, source), source, 'policy_id')
    algorithm = _get(doc, 'algorithm', str, source)
    if algorithm not in ALGORITHMS:
        raise PolicyFileError(f"{source}: field 'algorithm' is {brief(algorithm)}, expected one "
                              f'of {ALGORITHMS}')
    seed = _get(doc, 'seed', int, source)
    _get(doc, 'hyperparameters', dict, source)
    game = _get(doc, 'game', dict, source)
    kind = _get(game, 'kind', str, source, 'game.')
    if kind not in ('location-graph', 'normal-form'):
        raise PolicyFileError(f"{source}: field 'game.kind' is {brief(kind)}, expected "
                              "'location-graph' or 'normal-form'")
    name = _name(_get(game, 'name', str, source, 'game.'), source, 'game.name')
    scoring = game.get('scoring', 'stated')
    if scoring not in SCORING_RULES or kind != 'location-graph' and 'scoring' in game:
        raise PolicyFileError(f"{source}: field 'game.scoring' is {brief(scoring)}; "
                              f'expected one of {SCORING_RULES} (location graphs only)')
    fingerprint = _get(game, 'fingerprint', str, source, 'game.')
    if len(fingerprint) != 64 or any(c not in '0123456789abcdef' for c in fingerprint):
        raise PolicyFileError(f"{source}: field 'game.fingerprint' is not a sha256 hex digest")
    n_actions = _int_list(_get(game, 'n_actions', list, source, 'game.'), source,
                          'game.n_actions')
    if not n_actions or min(n_actions) < 1:
        raise PolicyFileError(f"{source}: field 'game.n_actions' must list positive counts")
    joint = _int_list(_get(doc, 'joint_action', list, source), source, 'joint_action')
    if len(joint) != len(n_actions):
        raise PolicyFileError(f"{source}: field 'joint_action' has {len(joint)} seats but the "
                              f'game has {len(n_actions)}')
    for k, (a, m) in enumerate(zip(joint, n_actions)):
        if not 0 <= a < m:
            raise PolicyFileError(f"{source}: field 'joint_action[{k}]' = {a} is outside "
                                  f'0..{m - 1}')
    raw_seats = _get(doc, 'seats', list, source)
    seats = []
    if kind == 'location-graph':
        if len(raw_seats) != len(joint):
            raise PolicyFileError(f"{source}: field 'seats' must have one entry per seat "
                                  f'({len(joint)}), got {len(raw_seats)}')
        for k, item in enumerate(raw_seats):
            where = f'seats[{k}].'
            seat = _get(item, 'seat', int, source, where)
            if seat != k:
                raise PolicyFileError(f"{source}: field '{where}seat' is {seat}, expected {k}")
            start, location = _node_ids((_get(item, 'start', int, source, where),
                                         _get(item, 'location', int, source, where)),
                                        source, f'{where}start/location')
            path = _node_ids(_int_list(_get(item, 'path', list, source, where), source,
                                       where + 'path'), source, where + 'path')
            if len(path) < 2 or path[0] != start or path[-1] != location:
                raise PolicyFileError(f"{source}: field '{where}path' must run from the start "
                                      f'{start} to the location {location}, got '
                                      f'{brief(list(path))}')
            seats.append(SeatChoice(seat, start, location, path))
    reward = _get(doc, 'training_reward', dict, source)
    for key in ('raw', 'normalised'):
        value = _get(reward, key, (int, float), source, 'training_reward.')
        if isinstance(value, bool) or not math.isfinite(value):
            raise PolicyFileError(f"{source}: field 'training_reward.{key}' must be finite")
    _get(doc, 'values', list, source)
    return Policy(policy_id, algorithm, seed, kind, name, fingerprint, n_actions, joint,
                  tuple(seats), scoring, doc)


def load_policy(path: str | os.PathLike[str], game: Game | None = None) -> Policy:
    """
    Read and validate a policy file; with ``game``, also refuse one trained on another game.

    For a location game the seats' locations and paths are checked against the graph too.

    :raises PolicyFileError: for a missing, unreadable, corrupt, foreign or mismatched file.
    """
    source = str(path)
    policy = policy_from_document(load_json(path, 'policy file', PolicyFileError), source)
    if game is not None:
        policy.check_game(game, source)
        if isinstance(game, LocationGame):
            graph = game.graph
            for choice, a in zip(policy.seats, policy.joint_action):
                expected = graph.paths[choice.seat][a]
                if (choice.start != graph.agents[choice.seat]
                        or choice.location != graph.locations[a]
                        or choice.path != expected.nodes):
                    raise PolicyFileError(
                        f'{source}: seat {choice.seat} says location {choice.location} by '
                        f'path {brief(list(choice.path))}, but the graph gives location '
                        f'{graph.locations[a]} by path {brief(list(expected.nodes))}')
    return policy
