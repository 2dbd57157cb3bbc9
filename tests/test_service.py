"""The Zenoh service driven by the eclipse-zenoh Python client (pinned to the crate's 1.10).

`brace simulate` records every control step of a short blasting-b run (virtual joints included);
a Python client then replays the recorded joint states to `brace-service` through `step` and
through pub/sub, in JSON and in zenoh-ext serialization, and must get the library's torques back.
Replaying the states of a closed-loop run reproduces it exactly: the service is deterministic and
its own state (controller memory, virtual joints) depends only on the states it is given.
"""

from __future__ import annotations

import csv
import json
import queue
import re
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pytest
import zenoh
import zenoh.ext as zext

from service_proc import running_service

SCENARIO = "blasting-b"
METHOD = "proposed"
ROBOT = "arm"
PREFIX = f"brace/{ROBOT}"
DURATION_S = 2.0
TOL = 1e-9


@dataclass
class Run:
    """One recorded control step."""

    stamp_ns: int
    names: list[str]
    position: list[float]
    velocity: list[float]
    tau: list[float]


def short_scenario(repo: Path, out: Path) -> Path:
    """The scenario with a 2 s duration and every control step recorded."""
    text = (repo / "robots" / "scenarios" / f"{SCENARIO}.toml").read_text()
    text = re.sub(r"(?m)^duration = .*$", f"duration = {DURATION_S}", text)
    text = re.sub(r"(?m)^record_rate = .*$", "record_rate = 1000.0", text)
    text = re.sub(r'(?m)^robot = "\.\./(.*)"$', lambda m: f'robot = "{(repo / "robots" / m.group(1)).as_posix()}"', text)
    path = out / f"{SCENARIO}-short.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def recorded(release_bin: Path, repo: Path, tmp_path_factory: pytest.TempPathFactory) -> list[Run]:
    out = tmp_path_factory.mktemp("sim")
    scenario = short_scenario(repo, out)
    subprocess.run(
        [str(release_bin / "brace"), "simulate", str(scenario), "--method", METHOD, "--out", str(out / "run"), "--no-plots"],
        check=True, capture_output=True, timeout=120,
    )
    with open(out / "run" / "timeseries.csv") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], rows[1:]
    # The inputs are the physical joints only: `q.<joint>`, `qd.<joint>`.
    physical = [h[2:] for h in header if h.startswith("q.")]
    col = {h: i for i, h in enumerate(header)}
    runs = []
    for row in data:
        t = float(row[0])
        runs.append(Run(
            stamp_ns=round(t * 1e9),
            names=physical,
            position=[float(row[col[f"q.{j}"]]) for j in physical],
            velocity=[float(row[col[f"qd.{j}"]]) for j in physical],
            tau=[float(row[col[f"tau.{j}"]]) for j in physical],
        ))
    assert len(runs) == round(DURATION_S * 1000)
    return runs


def session_config(port: int) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return conf


@pytest.fixture
def service(release_bin: Path, repo: Path) -> Iterator[int]:
    """A brace-service on a free loopback port; stopped by SIGTERM (exit code 0) at the end."""
    args = ["--scenario", str(repo / "robots" / "scenarios" / f"{SCENARIO}.toml"), "--method", METHOD, "--robot-id", ROBOT]
    with running_service(release_bin, args) as port:
        yield port


@pytest.fixture
def session(service: int) -> Iterator[zenoh.Session]:
    s = zenoh.open(session_config(service))
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in s.get(f"{PREFIX}/config", timeout=2.0)):
            break
        time.sleep(0.05)
    else:
        pytest.fail("the service's config queryable did not answer")
    yield s
    s.close()


def state_json(run: Run, seq: int) -> bytes:
    return json.dumps({"stamp_ns": run.stamp_ns, "seq": seq, "name": run.names,
                       "position": run.position, "velocity": run.velocity}).encode()


def state_zext(run: Run, seq: int) -> zenoh.ZBytes:
    # Integers are typed: a plain Python int would go on the wire as an i32.
    return zext.z_serialize((zext.Int64(run.stamp_ns), zext.UInt64(seq), run.names, run.position, run.velocity, []))


#: zenoh.ext's Python type of each type name a command field may have.
ZENOH_TYPES: dict[str, Any] = {"Int64": zext.Int64, "UInt64": zext.UInt64, "float": float, "bool": bool, "str": str,
                               "list[float]": list[float], "list[str]": list[str]}


def config_of(session: zenoh.Session) -> dict[str, Any]:
    reply = next(r for r in session.get(f"{PREFIX}/config", timeout=5.0))
    assert reply.ok is not None, reply.err.payload.to_bytes()
    return json.loads(reply.ok.payload.to_bytes())


@dataclass
class CommandLayout:
    """The command message as the service's config reply describes it (key `command`)."""

    fields: list[dict[str, Any]]

    @property
    def names(self) -> list[str]:
        return [f["name"] for f in self.fields]

    @property
    def zenoh_type(self) -> Any:
        return tuple[tuple(ZENOH_TYPES[f["type"]] for f in self.fields)]  # type: ignore[misc]


@pytest.fixture
def layout(session: zenoh.Session) -> CommandLayout:
    return CommandLayout(config_of(session)["command"]["fields"])


def effort_of(sample: zenoh.Sample, layout: CommandLayout) -> tuple[int, list[float]]:
    """(seq, effort) of a command in either encoding."""
    if sample.encoding == zenoh.Encoding.ZENOH_SERIALIZED:
        fields = zext.z_deserialize(layout.zenoh_type, sample.payload)
        return int(fields[1]), list(fields[layout.names.index("effort")])
    assert sample.encoding == zenoh.Encoding.APPLICATION_JSON, str(sample.encoding)
    command = json.loads(sample.payload.to_bytes())
    return command["seq"], command["effort"]


def check(run: Run, seq: int, got_seq: int, effort: list[float]) -> None:
    assert got_seq == seq
    assert len(effort) == len(run.tau)
    worst = max(abs(a - b) for a, b in zip(effort, run.tau, strict=True))
    assert worst <= TOL, f"step {seq}: |service - simulate| = {worst:.3e} N m"


def test_client_version_matches_the_crate() -> None:
    assert version("eclipse-zenoh").startswith("1.10.")


def test_step_in_both_encodings_gives_the_library_torques(recorded: list[Run], session: zenoh.Session, layout: CommandLayout) -> None:
    for seq, run in enumerate(recorded):
        use_zext = seq % 2 == 1
        payload = state_zext(run, seq) if use_zext else state_json(run, seq)
        encoding = zenoh.Encoding.ZENOH_SERIALIZED if use_zext else zenoh.Encoding.APPLICATION_JSON
        replies = list(session.get(f"{PREFIX}/step", payload=payload, encoding=encoding, timeout=5.0))
        assert len(replies) == 1
        sample = replies[0].ok
        assert sample is not None, replies[0].err.payload.to_bytes()
        assert (sample.encoding == zenoh.Encoding.ZENOH_SERIALIZED) == use_zext, "the reply uses the query's encoding"
        seq_att, stamp_att, source = zext.z_deserialize(tuple[zext.UInt64, zext.Int64, str], sample.attachment)
        assert (int(seq_att), int(stamp_att)) == (seq, run.stamp_ns)
        assert source == config_of(session)["session_id"], "the reply names the service's session"
        got_seq, effort = effort_of(sample, layout)
        check(run, seq, got_seq, effort)


def test_pubsub_in_both_encodings_gives_the_library_torques(recorded: list[Run], session: zenoh.Session, layout: CommandLayout) -> None:
    commands: queue.Queue[zenoh.Sample] = queue.Queue()
    sub = session.declare_subscriber(f"{PREFIX}/command", lambda s: commands.put(s))
    # A round trip after declaring: the service knows the subscriber when the reply is back.
    assert any(r.ok is not None for r in session.get(f"{PREFIX}/config", timeout=5.0))
    pub = session.declare_publisher(f"{PREFIX}/state", express=True)
    half = len(recorded) // 2
    for seq, run in enumerate(recorded):
        if seq < half:
            pub.put(state_json(run, seq), encoding=zenoh.Encoding.APPLICATION_JSON)
        else:
            pub.put(state_zext(run, seq), encoding=zenoh.Encoding.ZENOH_SERIALIZED)
        sample = commands.get(timeout=5.0)
        got_seq, effort = effort_of(sample, layout)
        check(run, seq, got_seq, effort)
    time.sleep(0.2)
    assert commands.empty(), "exactly one command per state"
    sub.undeclare()


def test_command_description_matches_both_encodings(recorded: list[Run], session: zenoh.Session) -> None:
    """The config's `command` description: its tuple text lists the fields, the JSON command has
    exactly the fields' names, and the zenoh-ext command decodes as the described tuple with no
    byte left over (z_deserialize refuses trailing bytes)."""
    command = config_of(session)["command"]
    layout = CommandLayout(command["fields"])
    assert command["tuple"] == "(" + ", ".join(f"{f['type']} {f['name']}" for f in layout.fields) + ")"
    assert layout.names[:4] == ["stamp_ns", "seq", "name", "effort"]
    # A fresh clock (other tests step the same service), then two states with increasing stamps.
    assert all(r.ok is not None for r in session.get(f"{PREFIX}/reset", timeout=5.0))
    reply = next(iter(session.get(f"{PREFIX}/step", payload=state_json(recorded[0], 0), encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0)))
    assert reply.ok is not None, reply.err.payload.to_bytes()
    keys = list(json.loads(reply.ok.payload.to_bytes()))
    assert sorted(keys) == sorted(layout.names), "the JSON command has the described fields"
    run = recorded[1]
    reply = next(iter(session.get(f"{PREFIX}/step", payload=state_zext(run, 1), encoding=zenoh.Encoding.ZENOH_SERIALIZED, timeout=5.0)))
    assert reply.ok is not None, reply.err.payload.to_bytes()
    decoded = zext.z_deserialize(layout.zenoh_type, reply.ok.payload)
    by_name = dict(zip(layout.names, decoded, strict=True))
    assert by_name["name"] == run.names and by_name["status"] in ("ok", "safety_active", "failed")


def test_bad_state_gets_an_error_reply_naming_the_field(recorded: list[Run], session: zenoh.Session) -> None:
    run = recorded[0]
    bad = json.dumps({"stamp_ns": 1, "seq": 1, "name": run.names, "position": run.position[:-1], "velocity": run.velocity})
    replies = list(session.get(f"{PREFIX}/step", payload=bad, encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0))
    assert len(replies) == 1 and replies[0].err is not None
    body = json.loads(replies[0].err.payload.to_bytes())
    assert body["field"] == "position" and body["error"] == "step", body


def test_implausible_velocity_gets_an_error_reply_naming_its_entry(recorded: list[Run], session: zenoh.Session) -> None:
    """A finite but absurd velocity (it used to be answered `ok` with a null diagnostic and
    1e306 N m): refused, naming the payload entry and its plausible range, through step and
    pub/sub; no command is published."""
    run = recorded[0]
    velocity = list(run.velocity)
    velocity[-1] = 3.16e154
    bad = json.dumps({"stamp_ns": 1, "seq": 1, "name": run.names, "position": run.position, "velocity": velocity})
    replies = list(session.get(f"{PREFIX}/step", payload=bad, encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0))
    assert len(replies) == 1 and replies[0].err is not None
    body = json.loads(replies[0].err.payload.to_bytes())
    assert body["field"] == f"velocity[{len(velocity) - 1}]" and "outside its plausible range" in body["message"], body
    assert body["seq"] == 1
    commands: queue.Queue[zenoh.Sample] = queue.Queue()
    statuses: queue.Queue[dict[str, Any]] = queue.Queue()
    sub = session.declare_subscriber(f"{PREFIX}/command", lambda s: commands.put(s))
    status = session.declare_subscriber(f"{PREFIX}/status", lambda s: statuses.put(json.loads(s.payload.to_bytes())))
    assert any(r.ok is not None for r in session.get(f"{PREFIX}/config", timeout=5.0))
    session.put(f"{PREFIX}/state", bad, encoding=zenoh.Encoding.APPLICATION_JSON)
    deadline = time.monotonic() + 5.0
    error: dict[str, Any] = {}
    while time.monotonic() < deadline and not error:
        try:
            error = statuses.get(timeout=0.5).get("last_error") or {}
        except queue.Empty:
            pass
    assert error.get("field") == f"velocity[{len(velocity) - 1}]", error
    assert commands.empty(), "a command was published for a refused state"
    sub.undeclare()
    status.undeclare()


def test_reference_and_wrench_in_zenoh_ext_match_json(recorded: list[Run], release_bin: Path, repo: Path, tmp_path: Path) -> None:
    """A target pose and a measured wrench serialised by Python's zenoh.ext act exactly as the same
    values in JSON (the layouts of docs/protocol.md), and differ from not sending them."""
    scenario = (repo / "robots" / "scenarios" / f"{SCENARIO}.toml").as_posix()
    config = tmp_path / "service.toml"
    config.write_text(f'[[controller]]\nrobot_id = "{ROBOT}"\nscenario = "{scenario}"\nmethod = "{METHOD}"\n'
                      "use_external_reference = true\nuse_measured_wrench = true\n")
    position, quaternion, force = [0.45, 0.05, 0.35], [0.0, 1.0, 0.0, 0.0], [0.0, 5.0, -20.0]
    messages = {
        "json": ((json.dumps({"stamp_ns": 1, "position": position, "quaternion": quaternion}),
                  json.dumps({"stamp_ns": 1, "force": force})), zenoh.Encoding.APPLICATION_JSON),
        "zext": ((zext.z_serialize((zext.Int64(1), position, quaternion, [], [])),
                  zext.z_serialize((zext.Int64(1), force, []))), zenoh.Encoding.ZENOH_SERIALIZED),
        "zext, no force": ((zext.z_serialize((zext.Int64(1), position, quaternion, [0.0] * 6, [])),
                            zext.z_serialize((zext.Int64(1), [0.0] * 3, [0.0] * 3))), zenoh.Encoding.ZENOH_SERIALIZED),
    }
    run = recorded[0]
    results = {}
    with running_service(release_bin, ["--config", str(config)]) as port:
        s = zenoh.open(session_config(port))
        try:
            deadline = time.monotonic() + 20
            while not any(r.ok is not None for r in s.get(f"{PREFIX}/config", timeout=2.0)):
                assert time.monotonic() < deadline, "the service did not answer"
            for name, ((reference, wrench), encoding) in messages.items():
                assert all(r.ok is not None for r in s.get(f"{PREFIX}/reset", timeout=5.0))
                s.put(f"{PREFIX}/reference", reference, encoding=encoding)
                s.put(f"{PREFIX}/wrench", wrench, encoding=encoding)
                replies = list(s.get(f"{PREFIX}/step", payload=state_json(run, 1), encoding=zenoh.Encoding.APPLICATION_JSON, timeout=5.0))
                assert len(replies) == 1 and replies[0].ok is not None, replies[0].err.payload.to_bytes()
                results[name] = json.loads(replies[0].ok.payload.to_bytes())
        finally:
            s.close()
    a, b = results["json"], results["zext"]
    assert max(abs(x - y) for x, y in zip(a["effort"], b["effort"], strict=True)) <= 1e-12
    assert max(abs(x - y) for x, y in zip(a["tau_R"], b["tau_R"], strict=True)) <= 1e-12
    assert abs(a["position_error"] - b["position_error"]) <= 1e-12
    # The inputs were used: a zero measured wrench gives tau_R = 0, the 20.6 N one does not; the
    # target pose is away from where the arm is.
    assert all(abs(t) <= 1e-12 for t in results["zext, no force"]["tau_R"])
    assert any(abs(t) > 1.0 for t in b["tau_R"]) and b["position_error"] > 1e-3
    assert abs(results["zext, no force"]["position_error"] - b["position_error"]) <= 1e-12
