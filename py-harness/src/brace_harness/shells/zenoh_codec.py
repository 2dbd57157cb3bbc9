"""The lock-step hot path's payloads in zenoh-ext serialization (docs/protocol.md), written and
read with precompiled `struct` layouts for one fixed set of joints instead of the generic
`zenoh.ext.z_serialize` / `z_deserialize` (which walk Python type hints at every call).

The format: integers and floats little-endian (`Int64`, `UInt64`, `f64`), a sequence or a string
prefixed by its length as a LEB128 varint, a tuple field after field. The joint names are the same
in every state and command of a session, so their serialized block is built once; lengths below
128 take one varint byte (the service accepts at most 64 joints).

    state:   (Int64 stamp_ns, UInt64 seq, list[str] name, list[float] position, list[float] velocity,
              list[float] wrench = [])
    command: (Int64 stamp_ns, UInt64 seq, list[str] name, list[float] effort, list[float] tau_R,
              float h, sum_abs_tau, position_error, orientation_error, null_space_velocity,
              min_singular_value, singularity_damping, list[float] q_virtual, list[str] saturated,
              list[str] rate_limited, list[float] qd_virtual)

`saturated` and `rate_limited` are empty unless the service's safety layer acts (one zero byte
each); when they are not, their strings are skipped to find `qd_virtual`.

tests/test_zenoh_codec.py checks both against `zenoh.ext` byte for byte and value for value.
"""

from __future__ import annotations

import struct
from operator import itemgetter

from ..spatial import Mat

#: Joints per payload that keep every length in one LEB128 byte.
MAX_JOINTS = 127


def leb128(value: int) -> bytes:
    """Unsigned LEB128: 7 bits per byte, least significant first, high bit = more bytes follow."""
    if value < 0:
        raise ValueError(f"LEB128 of a negative number {value}")
    out = bytearray()
    while True:
        byte = value & 0x7F
        value >>= 7
        if value:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def names_block(names: list[str]) -> bytes:
    """`list[str]` in zenoh-ext serialization."""
    out = bytearray(leb128(len(names)))
    for name in names:
        raw = name.encode()
        out += leb128(len(raw)) + raw
    return bytes(out)


class CommandLayoutError(ValueError):
    """A command that is not the fixed layout this codec expects (other joints, other counts)."""


class LockstepCodec:
    """States out and commands in for `n` physical joints (names fixed) and `nv` virtual joints."""

    def __init__(self, joint_names: list[str], n_virtual: int) -> None:
        n = len(joint_names)
        if n > MAX_JOINTS or n_virtual > MAX_JOINTS:
            raise ValueError(f"{n} joints and {n_virtual} virtual joints: at most {MAX_JOINTS} each")
        self.n, self.nv = n, n_virtual
        self._header = struct.Struct("<qQ")
        self._names = names_block(joint_names)
        # position (n), velocity (n), wrench (empty)
        self._state_body = struct.Struct(f"<B{n}dB{n}dB")
        # effort (n), tau_R (n), 7 scalars, q_virtual (nv)
        self._command_body = struct.Struct(f"<B{n}dB{n}d7dB{n_virtual}d")
        # qd_virtual (nv), after the two name lists
        self._command_tail = struct.Struct(f"<B{n_virtual}d")
        self._body_at = self._header.size + len(self._names)
        self._lists_at = self._body_at + self._command_body.size
        # From the command body's values to ShellOutput's order: effort, tau_R, the first six
        # scalars (singularity_damping is not an output of the FMU), q_virtual.
        idx = list(range(1, n + 1)) + list(range(n + 2, 2 * n + 2)) + list(range(2 * n + 2, 2 * n + 8)) + list(range(2 * n + 10, 2 * n + 10 + n_virtual))
        self._take = itemgetter(*idx)
        self._counts = (0, n + 1, 2 * n + 9)

    def state(self, stamp_ns: int, seq: int, q: Mat, qd: Mat) -> bytes:
        n = self.n
        return self._header.pack(stamp_ns, seq) + self._names + self._state_body.pack(n, *q.tolist(), n, *qd.tolist(), 0)

    def _skip_names(self, payload: bytes, at: int) -> int:
        """The offset after a `list[str]` at `at` (lengths in one LEB128 byte, as this layout has)."""
        count = payload[at]
        at += 1
        if count > 127:
            raise CommandLayoutError("a name list of 128 or more")
        for _ in range(count):
            length = payload[at]
            if length > 127:
                raise CommandLayoutError("a joint name of 128 bytes or more")
            at += 1 + length
        return at

    def command(self, payload: bytes) -> tuple[int, int, tuple[float, ...]]:
        """`(stamp_ns, seq, values)`: values = effort, tau_R, h, sum_abs_tau, position_error,
        orientation_error, null_space_velocity, min_singular_value, q_virtual, qd_virtual. Raises
        `CommandLayoutError` when the payload is not this layout (the caller then decodes it
        generically for a message naming what differs)."""
        at = self._body_at
        if len(payload) < self._lists_at + 2 + self._command_tail.size or payload[self._header.size : at] != self._names:
            raise CommandLayoutError("not the expected joints or too short")
        stamp, seq = self._header.unpack_from(payload, 0)
        body = self._command_body.unpack_from(payload, at)
        c0, c1, c2 = self._counts
        if body[c0] != self.n or body[c1] != self.n or body[c2] != self.nv:
            raise CommandLayoutError("other counts of efforts, tau_R or q_virtual")
        at = self._lists_at
        if payload[at] == 0 and payload[at + 1] == 0:
            at += 2
        else:
            try:
                at = self._skip_names(payload, self._skip_names(payload, at))
            except IndexError:
                raise CommandLayoutError("truncated in saturated or rate_limited") from None
        if len(payload) != at + self._command_tail.size:
            raise CommandLayoutError("not the expected size after rate_limited")
        tail = self._command_tail.unpack_from(payload, at)
        if tail[0] != self.nv:
            raise CommandLayoutError("another count of qd_virtual")
        return stamp, seq, self._take(body) + tail[1:]
