"""The harness's precompiled zenoh-ext codec against eclipse-zenoh's own `zenoh.ext`
serialization: the same bytes for states, the same values for commands (docs/protocol.md
layouts, `qd_virtual` last, behind the safety name lists), and a clear refusal of a command of
other joints, other counts or the earlier layout."""

from __future__ import annotations

import math
import random

import pytest
from zenoh.ext import Int64, UInt64, z_serialize

from brace_harness.shells.zenoh_codec import CommandLayoutError, LockstepCodec, leb128, names_block

NAMES = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]


def test_leb128_and_names_match_zenoh_ext() -> None:
    for value in (0, 1, 127, 128, 300, 16383, 16384, 70000):
        # A byte string is serialized as its length (LEB128), then the bytes.
        assert z_serialize(b"x" * value).to_bytes() == leb128(value) + b"x" * value
    assert leb128(300) == bytes([0xAC, 0x02])
    with pytest.raises(ValueError):
        leb128(-1)
    names = ["a", "joint_with_a_long_name" * 7, "ü"]
    assert names_block(names) == z_serialize(names).to_bytes()


def test_state_bytes_equal_zenoh_ext() -> None:
    import numpy as np

    rng = random.Random(7)
    codec = LockstepCodec(NAMES, 3)
    for k in (0, 1, 12345, 2**40):
        q = np.array([rng.uniform(-3, 3) for _ in NAMES])
        qd = np.array([rng.uniform(-1e3, 1e3) for _ in NAMES])
        q[0] = -0.0
        stamp = 1_000_000_000 + k * 1_000_000
        ours = codec.state(stamp, k, q, qd)
        theirs = z_serialize((Int64(stamp), UInt64(k), NAMES, [float(v) for v in q], [float(v) for v in qd], [])).to_bytes()
        assert ours == theirs


def command(names: list[str], effort: list[float], tau_r: list[float], scalars: list[float], qv: list[float], seq: int = 42,
            saturated: list[str] | None = None, rate_limited: list[str] | None = None, qdv: list[float] | None = None) -> bytes:
    qdv = [0.25 * x for x in qv] if qdv is None else qdv
    return z_serialize((Int64(-5), UInt64(seq), names, effort, tau_r, *scalars, qv, saturated or [], rate_limited or [], qdv)).to_bytes()


def test_command_values_equal_zenoh_ext() -> None:
    rng = random.Random(3)
    for nv in (0, 3):
        codec = LockstepCodec(NAMES, nv)
        effort = [rng.uniform(-500, 500) for _ in NAMES]
        tau_r = [rng.uniform(-500, 500) for _ in NAMES]
        scalars = [rng.uniform(0, 10) for _ in range(7)]
        qv = [rng.uniform(-1, 1) for _ in range(nv)]
        qdv = [rng.uniform(-2, 2) for _ in range(nv)]
        # Safety lists empty (the usual case) and not (their strings are skipped to reach qd_virtual).
        for saturated, rate_limited in (([], []), (["joint1"], ["joint2"]), ([], NAMES), (["joint_with_a_long_name" * 5], [])):
            stamp, seq, values = codec.command(command(NAMES, effort, tau_r, scalars, qv, saturated=saturated, rate_limited=rate_limited, qdv=qdv))
            assert (stamp, seq) == (-5, 42)
            # effort, tau_R, the six scalars of ShellOutput (not singularity_damping), q_virtual, qd_virtual
            assert list(values) == effort + tau_r + scalars[:6] + qv + qdv
            assert all(isinstance(v, float) and math.isfinite(v) for v in values)


def test_command_of_other_layout_is_refused() -> None:
    codec = LockstepCodec(NAMES, 3)
    six = [1.0] * 6
    good = command(NAMES, six, six, [0.0] * 7, [0.0] * 3)
    codec.command(good)
    with pytest.raises(CommandLayoutError):
        codec.command(command(NAMES[::-1], six, six, [0.0] * 7, [0.0] * 3))  # other joint order
    with pytest.raises(CommandLayoutError):
        codec.command(command(NAMES, six[:5], six, [0.0] * 7, [0.0] * 3))  # five efforts
    with pytest.raises(CommandLayoutError):
        codec.command(command(NAMES, six, six, [0.0] * 7, [0.0] * 2))  # two virtual joints
    with pytest.raises(CommandLayoutError):
        codec.command(command(NAMES, six, six, [0.0] * 7, [0.0] * 3, qdv=[0.0] * 2))  # two virtual velocities
    with pytest.raises(CommandLayoutError):
        # the layout before qd_virtual was appended
        codec.command(z_serialize((Int64(-5), UInt64(42), NAMES, six, six, *([0.0] * 7), [0.0] * 3, [], [])).to_bytes())
    with pytest.raises(CommandLayoutError):
        codec.command(good + b"\x00")  # trailing bytes
    with pytest.raises(CommandLayoutError):
        codec.command(good[:40])  # truncated
    with pytest.raises(ValueError):
        LockstepCodec([f"j{i}" for i in range(200)], 0)
