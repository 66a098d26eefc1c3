"""
Fast serialization of messages whose layout never changes, for the world's per-frame topics.

rclpy converts a Python message to its C struct and serializes it on every publish, which costs
13 us for a PoseStamped and 33 us for a TFMessage of three transforms on these machines, and
the world publishes several such messages at 100 Hz of sim time. A :class:`CdrTemplate` is one
message serialized once (CDR, as rmw does) with sentinel values in the fields that change; it
finds where the sentinels landed, and each frame writes the new values into a copy of those
bytes, which rclpy publishes as they are (3.7 us). Only fixed-size fields can change (numbers,
stamps); strings and sequence lengths stay as in the template, so the layout stays too.
"""

from __future__ import annotations

import functools
import struct
from typing import Any, Sequence

from rclpy.serialization import serialize_message

_FLOAT64 = struct.Struct('<d')
_STAMP = struct.Struct('<iI')


def _set(msg: Any, path: str, value: Any) -> None:  # noqa: ANN401
    *parents, last = path.split('.')
    node = functools.reduce(_child, parents, msg)
    setattr(node, last, value)


def _child(node: Any, name: str) -> Any:  # noqa: ANN401
    return node[int(name)] if name.isdigit() else getattr(node, name)


class CdrTemplate:
    """
    A message's CDR bytes with writable slots.

    :param msg: the message, with every field that does not change already set (frame ids,
        names, sequence lengths).
    :param doubles: paths of float64 fields that change, e.g. ``'poses.0.pose.position.x'``.
    :param stamps: paths of builtin_interfaces/Time fields that change, e.g. ``'header.stamp'``.
    :raises ValueError: when a sentinel cannot be found exactly once (the layout is not fixed).
    """

    def __init__(self, msg: Any, doubles: Sequence[str] = (),  # noqa: ANN401
                 stamps: Sequence[str] = ()) -> None:
        for k, path in enumerate(doubles):
            _set(msg, path, 1.0e300 * (1.0 + 0.001 * k))
        for k, path in enumerate(stamps):
            stamp = functools.reduce(_child, path.split('.'), msg)
            stamp.sec, stamp.nanosec = 0x6A5C0000 + k, 0x2B3C4D00 + k
        data = serialize_message(msg)
        self._buffer = bytearray(data)
        self._doubles = [self._find(data, _FLOAT64.pack(1.0e300 * (1.0 + 0.001 * k)), path)
                         for k, path in enumerate(doubles)]
        self._stamps = [self._find(data, _STAMP.pack(0x6A5C0000 + k, 0x2B3C4D00 + k), path)
                        for k, path in enumerate(stamps)]
        # Slots given one after the other that lie one after the other (a pose's position and
        # orientation) are written by one pack: (offset, first slot, its Struct).
        self._runs: list[tuple[int, int, struct.Struct]] = []
        k = 0
        while k < len(self._doubles):
            n = 1
            while (k + n < len(self._doubles)
                   and self._doubles[k + n] == self._doubles[k] + 8 * n):
                n += 1
            self._runs.append((self._doubles[k], k, struct.Struct(f'<{n}d')))
            k += n

    @staticmethod
    def _find(data: bytes, pattern: bytes, path: str) -> int:
        at = data.find(pattern)
        if at < 0 or data.find(pattern, at + 1) >= 0:
            raise ValueError(f'{path}: not found once in the serialized template')
        return at

    def write(self, doubles: Sequence[float], sec: int, nanosec: int) -> bytes:
        """
        Return the message's bytes with new values (in the order the paths were given).

        :param doubles: one value per double slot.
        :param sec: seconds of every stamp slot.
        :param nanosec: nanoseconds of every stamp slot.
        """
        buf = self._buffer
        for at, first, packer in self._runs:
            packer.pack_into(buf, at, *doubles[first:first + packer.size // 8])
        for at in self._stamps:
            _STAMP.pack_into(buf, at, sec, nanosec)
        return bytes(buf)
