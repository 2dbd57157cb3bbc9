"""The harness's precompiled zenoh-ext codec against eclipse-zenoh's own `zenoh.ext`
serialization: the same bytes for states; for commands (the layout a service's `config` reply
describes, here a fake one shaped like brace-service's), the same values from the fast decoder
and from zenoh.ext's generic one, and a clear refusal of a command of other joints, other counts
or unknown items. No service needed."""

from __future__ import annotations

import math
import random
from typing import Any

import numpy as np
import pytest
from zenoh.ext import Int64, UInt64, z_serialize

from brace_harness.outputs import OutputLayout
from brace_harness.shells.command_spec import CommandSpec, CommandSpecError
from brace_harness.shells.zenoh_codec import (
    CommandDecodeError,
    CommandDecoder,
    CommandLayoutError,
    StateEncoder,
    decode_generic,
    leb128,
    names_block,
)

NAMES = ["joint1", "joint2", "joint3", "joint4", "joint5", "joint6"]
VIRTUAL = ["virtual_joint7", "virtual_joint8", "virtual_joint9"]
SCALARS = ["h", "sum_abs_tau", "position_error", "orientation_error", "null_space_velocity", "min_singular_value", "singularity_damping"]


def fake_config(joints: list[str], virtual: list[str]) -> dict[str, Any]:
    """A config reply's keys the harness reads, with the command description of docs/protocol.md."""
    fields: list[dict[str, Any]] = [{"name": "stamp_ns", "type": "Int64"}, {"name": "seq", "type": "UInt64"}, {"name": "name", "type": "list[str]"},
                                    {"name": "effort", "variable": "tau", "type": "list[float]", "joints": "physical"},
                                    {"name": "tau_R", "variable": "tau_R", "type": "list[float]", "joints": "physical"}]
    fields += [{"name": s, "variable": s, "type": "float"} for s in SCALARS]
    fields += [{"name": v, "variable": v, "type": "list[float]", "joints": "virtual"} for v in ("q_virtual", "qd_virtual", "virtual_limit_excursion")]
    fields += [{"name": b, "variable": b, "type": "list[str]", "joints": "physical"} for b in ("saturated", "rate_limited")]
    fields.append({"name": "status", "variable": "status", "type": "str"})
    tuple_text = "(" + ", ".join(f"{f['type']} {f['name']}" for f in fields) + ")"
    return {"joints": joints, "virtual_joints": virtual, "command": {"tuple": tuple_text, "fields": fields},
            "variables": [{"name": "status", "type": {"enumeration": ["ok", "safety_active", "failed"]}}]}


def expected_names(joints: list[str], virtual: list[str]) -> list[str]:
    """The FMU's outputs, in modelDescription order (docs/interface.md)."""
    out = [f"tau.{j}" for j in joints] + [f"tau_R.{j}" for j in joints] + SCALARS
    for v in ("q_virtual", "qd_virtual", "virtual_limit_excursion"):
        out += [f"{v}.{j}" for j in virtual]
    return out + [f"saturated.{j}" for j in joints] + [f"rate_limited.{j}" for j in joints] + ["status"]


def command(names: list[str], effort: list[float], tau_r: list[float], scalars: list[float], virtual: list[list[float]],
            saturated: list[str], rate_limited: list[str], status: str, seq: int = 42) -> bytes:
    return z_serialize((Int64(-5), UInt64(seq), names, effort, tau_r, *scalars, *virtual, saturated, rate_limited, status)).to_bytes()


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
    rng = random.Random(7)
    encoder = StateEncoder(NAMES)
    for k in (0, 1, 12345, 2**40):
        q = np.array([rng.uniform(-3, 3) for _ in NAMES])
        qd = np.array([rng.uniform(-1e3, 1e3) for _ in NAMES])
        q[0] = -0.0
        stamp = 1_000_000_000 + k * 1_000_000
        ours = encoder.state(stamp, k, q, qd)
        theirs = z_serialize((Int64(stamp), UInt64(k), NAMES, [float(v) for v in q], [float(v) for v in qd], [])).to_bytes()
        assert ours == theirs
    with pytest.raises(ValueError):
        StateEncoder([f"j{i}" for i in range(200)])


@pytest.mark.parametrize("virtual", [[], VIRTUAL])
def test_output_names_are_the_fmus(virtual: list[str]) -> None:
    spec = CommandSpec.from_config(fake_config(NAMES, virtual))
    assert spec.output_names == expected_names(NAMES, virtual)
    layout = OutputLayout(spec.output_names, NAMES, virtual)
    assert layout.names[layout.tau] == [f"tau.{j}" for j in NAMES]
    assert layout.names[layout.q_virtual] == [f"q_virtual.{j}" for j in virtual]


@pytest.mark.parametrize("virtual", [[], VIRTUAL])
def test_command_values_equal_zenoh_ext(virtual: list[str]) -> None:
    rng = random.Random(3)
    spec = CommandSpec.from_config(fake_config(NAMES, virtual))
    decoder = CommandDecoder(spec)
    nv = len(virtual)
    effort = [rng.uniform(-500, 500) for _ in NAMES]
    tau_r = [rng.uniform(-500, 500) for _ in NAMES]
    scalars = [rng.uniform(0, 10) for _ in SCALARS]
    vectors = [[rng.uniform(-2, 2) for _ in range(nv)] for _ in range(3)]
    # Safety lists empty (the usual case) and not; every status item.
    cases = (([], [], "ok", 1.0), (["joint1"], ["joint2"], "safety_active", 2.0), ([], NAMES, "failed", 3.0),
             (["joint6", "joint3"], [], "safety_active", 2.0))
    for saturated, rate_limited, status, number in cases:
        payload = command(NAMES, effort, tau_r, scalars, vectors, saturated, rate_limited, status)
        flags = [[1.0 if j in on else 0.0 for j in NAMES] for on in (saturated, rate_limited)]
        want = effort + tau_r + scalars + [x for v in vectors for x in v] + flags[0] + flags[1] + [number]
        fast = decoder.command(payload)
        assert fast == (-5, 42, want)
        assert decode_generic(spec, payload) == (-5, 42, want)
        assert all(isinstance(v, float) and math.isfinite(v) for v in fast[2])
        assert len(fast[2]) == len(spec.output_names)


def test_command_of_other_layout_is_refused() -> None:
    spec = CommandSpec.from_config(fake_config(NAMES, VIRTUAL))
    decoder = CommandDecoder(spec)
    six, seven, three = [1.0] * 6, [0.0] * 7, [[0.0] * 3] * 3
    good = command(NAMES, six, six, seven, three, [], [], "ok")
    decoder.command(good)
    bad = {
        "other joint order": command(NAMES[::-1], six, six, seven, three, [], [], "ok"),
        "five efforts": command(NAMES, six[:5], six, seven, three, [], [], "ok"),
        "two virtual joints": command(NAMES, six, six, seven, [[0.0] * 2] * 3, [], [], "ok"),
        "two virtual velocities": command(NAMES, six, six, seven, [[0.0] * 3, [0.0] * 2, [0.0] * 3], [], [], "ok"),
        "an unknown status": command(NAMES, six, six, seven, three, [], [], "stopped"),
        "a saturated joint of another robot": command(NAMES, six, six, seven, three, ["elbow"], [], "ok"),
        "no status": command(NAMES, six, six, seven, three, [], [], "ok")[:-3],
        "truncated": good[:40],
    }
    for what, payload in bad.items():
        with pytest.raises(CommandLayoutError):
            decoder.command(payload)
        with pytest.raises(CommandDecodeError):
            decode_generic(spec, payload)
        print(what, "ok")
    with pytest.raises(CommandLayoutError):
        decoder.command(good + b"\x00")  # trailing bytes


def test_fields_the_harness_does_not_record_are_skipped() -> None:
    """A field without a variable (any size) is read over; the outputs stay the same."""
    config = fake_config(NAMES, [])
    extra = [{"name": "note", "type": "str"}, {"name": "codes", "type": "list[Int32]"}, {"name": "flag", "type": "bool"},
             {"name": "labels", "type": "list[str]"}]
    config["command"]["fields"][5:5] = extra
    spec = CommandSpec.from_config(config)
    assert spec.output_names == expected_names(NAMES, [])
    from zenoh.ext import Int32

    effort = [float(i) for i in range(6)]
    payload = z_serialize((Int64(1), UInt64(2), NAMES, effort, effort, "hello", [Int32(4), Int32(-1)], True, ["a", "bc"],
                           *[0.5] * 7, [], [], [], ["joint2"], [], "ok")).to_bytes()
    want = effort + effort + [0.5] * 7 + [0.0, 1.0, 0.0, 0.0, 0.0, 0.0] + [0.0] * 6 + [1.0]
    assert CommandDecoder(spec).command(payload) == (1, 2, want)
    assert decode_generic(spec, payload) == (1, 2, want)


def test_unusable_descriptions_are_refused() -> None:
    with pytest.raises(CommandSpecError, match="no 'command'"):
        CommandSpec.from_config({"joints": NAMES, "virtual_joints": []})
    config = fake_config(NAMES, [])
    config["command"]["fields"][0] = {"name": "stamp_ns", "type": "UInt64"}
    with pytest.raises(CommandSpecError, match="stamp_ns"):
        CommandSpec.from_config(config)
    config = fake_config(NAMES, [])
    config["command"]["fields"][3]["type"] = "map[str, float]"
    with pytest.raises(CommandSpecError, match="type"):
        CommandSpec.from_config(config)
    config = fake_config(NAMES, [])
    config["command"]["fields"][3]["joints"] = "all"
    with pytest.raises(CommandSpecError, match="joints"):
        CommandSpec.from_config(config)
    config = fake_config(NAMES, [])
    del config["command"]["fields"][3]["joints"]
    with pytest.raises(CommandSpecError, match="list"):
        CommandSpec.from_config(config)
