"""The lock-step hot path's payloads in zenoh-ext serialization (docs/protocol.md), written and
read with precompiled `struct` layouts for one fixed set of joints instead of the generic
`zenoh.ext.z_serialize` / `z_deserialize` (which walk Python type hints at every call).

The format: integers and floats little-endian, `bool` one byte, a sequence or a string prefixed by
its length as a LEB128 varint, a tuple field after field. The joint names are the same in every
state and command of a session, so their serialized block is built once; lengths below 128 take
one varint byte (the service accepts at most 64 joints).

    state:   (Int64 stamp_ns, UInt64 seq, list[str] name, list[float] position, list[float] velocity,
              list[float] wrench = [])
    command: the tuple of the service's `config` reply (`"command"`, see command_spec.py), e.g.
             (Int64 stamp_ns, UInt64 seq, list[str] name, list[float] effort, list[float] tau_R,
              float h, ..., list[float] virtual_limit_excursion, list[str] saturated,
              list[str] rate_limited, str status)

The command decoder is compiled from the field list: runs of fixed-size fields (numbers, lists of
one known length) become one `struct` each, whose list counts are checked; name lists of
per-joint Booleans (usually empty: one zero byte) become 0.0/1.0 per joint; an enumeration string
its item number. It yields the output vector in the order of `CommandSpec.output_names`; a
payload that does not fit raises `CommandLayoutError`, and `decode_generic` (zenoh.ext's own
decoder) then reads it to say what differs.

tests/test_zenoh_codec.py checks both directions against `zenoh.ext` byte for byte and value for value.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import Any

from ..spatial import Mat
from .command_spec import HEAD, CommandField, CommandSpec

#: Joints per payload that keep every length in one LEB128 byte.
MAX_JOINTS = 127
#: struct format of each fixed-size zenoh-ext type.
FORMATS = {"Int8": "b", "Int16": "h", "Int32": "i", "Int64": "q", "UInt8": "B", "UInt16": "H", "UInt32": "I", "UInt64": "Q",
           "Float32": "f", "float": "d", "bool": "?"}

#: One decoding step: reads from `payload` at an offset, appends outputs, returns the next offset.
Segment = Callable[[bytes, int, list[float]], int]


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
    """A command that is not the layout this codec was compiled for (other joints, other counts),
    or a field list the fast decoder cannot compile."""


class CommandDecodeError(ValueError):
    """A command that zenoh.ext's generic decoder cannot read as the described layout either."""


def _getter(positions: list[int]) -> Callable[[tuple[Any, ...]], tuple[Any, ...]]:
    """`values -> tuple(values[i] for i in positions)`, precompiled."""
    if len(positions) == 1:
        only = positions[0]
        return lambda values: (values[only],)
    from operator import itemgetter

    return itemgetter(*positions)  # type: ignore[return-value]


def _read_short(payload: bytes, at: int, what: str) -> tuple[bytes, int]:
    """A string of at most 127 bytes at `at` (one length byte): its bytes and the next offset."""
    length = payload[at]
    if length > 127:
        raise CommandLayoutError(f"{what}: a string of 128 bytes or more")
    end = at + 1 + length
    return payload[at + 1 : end], end


class _Fixed:
    """A run of fixed-size fields read by one struct: checks the list counts, takes the outputs."""

    def __init__(self) -> None:
        self.format = "<"
        self.slots = 0  # values the struct unpacks so far
        self.counts: list[tuple[int, int]] = []  # (slot, expected list length)
        self.take: list[int] = []  # slots that are outputs
        self.fields: list[str] = []

    def add(self, field: CommandField) -> None:
        self.fields.append(field.name)
        if field.type.startswith("list["):
            assert field.joints is not None
            n = len(field.joints)
            self.counts.append((self.slots, n))
            self.format += f"B{n}{FORMATS[field.type[5:-1]]}"
            first = self.slots + 1
            self.slots += 1 + n
            if field.variable is not None:
                self.take += range(first, first + n)
        else:
            self.format += FORMATS[field.type]
            if field.variable is not None:
                self.take.append(self.slots)
            self.slots += 1

    def compile(self) -> Segment:
        layout = struct.Struct(self.format)
        size = layout.size
        count_of = _getter([s for s, _ in self.counts]) if self.counts else None
        expected = tuple(n for _, n in self.counts)
        take = _getter(self.take) if self.take else None
        what = ", ".join(self.fields)

        def read(payload: bytes, at: int, out: list[float]) -> int:
            values = layout.unpack_from(payload, at)
            if count_of is not None and count_of(values) != expected:
                raise CommandLayoutError(f"other list lengths in {what}")
            if take is not None:
                out.extend(take(values))
            return at + size

        return read


def _flags(field: CommandField) -> Segment:
    """A `list[str]` of the joints whose Boolean is set: 1.0 for those, 0.0 for the others."""
    assert field.joints is not None
    index = {j.encode(): i for i, j in enumerate(field.joints)}
    zeros = (0.0,) * len(index)
    name = field.name

    def read(payload: bytes, at: int, out: list[float]) -> int:
        count = payload[at]
        at += 1
        if count == 0:
            out.extend(zeros)
            return at
        if count > 127:
            raise CommandLayoutError(f"{name}: a list of 128 or more")
        flags = list(zeros)
        for _ in range(count):
            joint, at = _read_short(payload, at, name)
            i = index.get(joint)
            if i is None:
                raise CommandLayoutError(f"{name}: not a joint of this controller: {joint!r}")
            flags[i] = 1.0
        out.extend(flags)
        return at

    return read


def _enumeration(field: CommandField) -> Segment:
    """An enumeration item as a string: its 1-based number."""
    numbers = {item.encode(): float(i + 1) for i, item in enumerate(field.items)}
    name = field.name

    def read(payload: bytes, at: int, out: list[float]) -> int:
        item, at = _read_short(payload, at, name)
        number = numbers.get(item)
        if number is None:
            raise CommandLayoutError(f"{name}: not an item of {', '.join(field.items)}: {item!r}")
        out.append(number)
        return at

    return read


def _skip(field: CommandField) -> Segment:
    """A field the harness does not record and whose size varies: read over it."""
    kind, name = field.type, field.name
    if kind == "str":
        return lambda payload, at, out: _read_short(payload, at, name)[1]
    if kind == "list[str]":

        def skip_names(payload: bytes, at: int, out: list[float]) -> int:
            count = payload[at]
            if count > 127:
                raise CommandLayoutError(f"{name}: a list of 128 or more")
            at += 1
            for _ in range(count):
                at = _read_short(payload, at, name)[1]
            return at

        return skip_names
    size = struct.calcsize(FORMATS[kind[5:-1]])

    def skip_numbers(payload: bytes, at: int, out: list[float]) -> int:
        count = payload[at]
        if count > 127:
            raise CommandLayoutError(f"{name}: a list of 128 or more")
        return at + 1 + count * size

    return skip_numbers


def _fixed_size(field: CommandField) -> bool:
    if field.type in FORMATS:
        return True
    return field.type.startswith("list[") and field.type[5:-1] in FORMATS and field.joints is not None


def compile_command(fields: tuple[CommandField, ...]) -> list[Segment]:
    """The decoding steps of the fields after the head."""
    segments: list[Segment] = []
    run: _Fixed | None = None
    for field in fields:
        if _fixed_size(field):
            run = run or _Fixed()
            run.add(field)
            continue
        if run is not None:
            segments.append(run.compile())
            run = None
        if field.variable is None:
            segments.append(_skip(field))
        elif field.type == "list[str]":
            segments.append(_flags(field))
        elif field.type == "str":
            segments.append(_enumeration(field))
        else:
            raise CommandLayoutError(f"command field '{field.name}' ({field.type}): no fast decoder")
    if run is not None:
        segments.append(run.compile())
    return segments


class StateEncoder:
    """Joint states of the physical joints `joint_names` (fixed) in zenoh-ext serialization."""

    def __init__(self, joint_names: list[str]) -> None:
        n = len(joint_names)
        if n > MAX_JOINTS:
            raise ValueError(f"{n} joints: at most {MAX_JOINTS}")
        self.n = n
        self._header = struct.Struct("<qQ")
        self._names = names_block(joint_names)
        # position (n), velocity (n), wrench (empty)
        self._body = struct.Struct(f"<B{n}dB{n}dB")

    def state(self, stamp_ns: int, seq: int, q: Mat, qd: Mat) -> bytes:
        n = self.n
        return self._header.pack(stamp_ns, seq) + self._names + self._body.pack(n, *q.tolist(), n, *qd.tolist(), 0)


class CommandDecoder:
    """Commands of the layout `spec` describes, compiled once; raises `CommandLayoutError` at
    construction for a field list it has no fast path for."""

    def __init__(self, spec: CommandSpec) -> None:
        if len(spec.joints) > MAX_JOINTS or len(spec.virtual_joints) > MAX_JOINTS:
            raise ValueError(f"{len(spec.joints)} joints and {len(spec.virtual_joints)} virtual joints: at most {MAX_JOINTS} each")
        self.spec = spec
        self._header = struct.Struct("<qQ")
        self._names = names_block(list(spec.joints))
        self._body_at = self._header.size + len(self._names)
        self._segments = compile_command(spec.fields[len(HEAD) :])

    def command(self, payload: bytes) -> tuple[int, int, list[float]]:
        """`(stamp_ns, seq, values)`: values in `spec.output_names` order. Raises
        `CommandLayoutError` when the payload is not this layout (the caller then decodes it
        generically for a message naming what differs)."""
        at = self._body_at
        if payload[self._header.size : at] != self._names:
            raise CommandLayoutError("not the expected joints or too short")
        stamp, seq = self._header.unpack_from(payload, 0)
        values: list[float] = []
        try:
            for segment in self._segments:
                at = segment(payload, at, values)
        except (IndexError, struct.error):
            raise CommandLayoutError("truncated") from None
        if at != len(payload):
            raise CommandLayoutError(f"{len(payload) - at} bytes more or less than the layout")
        return stamp, seq, values


def _zenoh_type(kind: str) -> Any:
    import zenoh.ext as zx

    if kind.startswith("list["):
        return list[_zenoh_type(kind[5:-1])]  # type: ignore[misc]
    return {"float": float, "bool": bool, "str": str}.get(kind) or getattr(zx, kind)


def _generic_values(field: CommandField, value: Any) -> list[float]:
    """One decoded field's outputs, with a message when it does not fit the description."""
    if field.variable is None:
        return []
    if field.joints is not None:
        entries = list(value)
        if field.type == "list[str]":
            unknown = [j for j in entries if j not in field.joints]
            if unknown:
                raise CommandDecodeError(f"field {field.name} names {unknown}, not joints of this controller ({', '.join(field.joints)})")
            return [1.0 if j in entries else 0.0 for j in field.joints]
        if len(entries) != len(field.joints):
            raise CommandDecodeError(f"field {field.name} carries {len(entries)} values for {len(field.joints)} joints")
        return [float(v) for v in entries]
    if field.type == "str":
        if value not in field.items:
            raise CommandDecodeError(f"field {field.name} is '{value}', not one of {', '.join(field.items)}")
        return [float(field.items.index(value) + 1)]
    return [float(value)]


def decode_generic(spec: CommandSpec, payload: Any) -> tuple[int, int, list[float]]:
    """zenoh.ext's decoder of the described tuple: `(stamp_ns, seq, values)` like
    `LockstepCodec.command`, or `CommandDecodeError` saying what differs."""
    from zenoh import ZBytes
    from zenoh.ext import z_deserialize

    if isinstance(payload, (bytes, bytearray)):
        payload = ZBytes(bytes(payload))
    layout = tuple[tuple(_zenoh_type(f.type) for f in spec.fields)]  # type: ignore[misc]
    try:
        decoded = z_deserialize(layout, payload)
    except Exception as e:
        raise CommandDecodeError(f"not the service's described layout {describe(spec)}: {e}") from None
    stamp, seq, names = decoded[0], decoded[1], decoded[2]
    if list(names) != list(spec.joints):
        raise CommandDecodeError(f"the command names joints {list(names)}, expected {list(spec.joints)}")
    values: list[float] = []
    for field, value in zip(spec.fields[len(HEAD) :], decoded[len(HEAD) :], strict=True):
        values += _generic_values(field, value)
    return int(stamp), int(seq), values


def describe(spec: CommandSpec) -> str:
    """The command tuple as text, `(Int64 stamp_ns, UInt64 seq, ...)`."""
    return "(" + ", ".join(f"{f.type} {f.name}" for f in spec.fields) + ")"
