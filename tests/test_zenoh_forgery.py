"""On the open config any process can publish on the service's keys. The harness takes commands,
step replies and statuses only from the session its service's `config` reply names (the
attachment's `source`), and refuses to start when two sessions answer `config` on its prefix.
An outsider session (eclipse-zenoh, a client of the same service) forges them here."""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pytest
import zenoh
import zenoh.ext as zext

from brace_harness.robot import PhysicalRobot
from brace_harness.scenario import Scenario
from brace_harness.shells.base import ShellError
from brace_harness.shells.zenoh_service import PUBSUB_WATCHDOG_MS, ZenohShell, client_config
from service_proc import running_service
from test_couplings import shortened


@contextmanager
def outsider(port: int) -> Iterator[zenoh.Session]:
    """A client session of the service at `port`, closed however the test ends (an open session
    with callbacks would keep the interpreter from exiting)."""
    session = zenoh.open(client_config(f"tcp/127.0.0.1:{port}"))
    try:
        yield session
    finally:
        session.close()


def answers(port: int, key: str, count: int, within: float = 10.0) -> None:
    """Waits until `count` sessions answer `key` to a third session: the outsider's declaration
    has reached the service."""
    with outsider(port) as probe:
        deadline = time.monotonic() + within
        while time.monotonic() < deadline:
            if len(list(probe.get(key, timeout=1.0, target=zenoh.QueryTarget.ALL, consolidation=zenoh.ConsolidationMode.NONE))) >= count:
                return
            time.sleep(0.05)
    raise AssertionError(f"{key}: fewer than {count} sessions answer within {within:.0f} s")


def test_forged_commands_and_statuses_from_another_session_are_ignored(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """For every state the outsider puts a command with the same stamp and seq and 999 N m on
    every joint on `command` (as itself, and with an attachment naming another source), answers
    the `step` query (from its own session and from one in the harness's process), and puts a
    fake `stale` status. The harness's answers equal, bit for bit,
    those of a second service nobody attacks; every forgery is counted and none is used."""
    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    # The watchdog the harness gives a service it starts for lock-step over pub/sub: a loaded
    # machine may pause the plant longer than the default 100 ms, which is not the forgery's doing.
    args = ["--scenario", str(path), "--method", "proposed", "--robot-id", "arm6", "--watchdog-ms", str(PUBSUB_WATCHDOG_MS)]
    prefix = "brace/arm6"
    template: dict[str, bytes] = {}
    forged = {"commands": 0, "replies": 0}
    lock = threading.Lock()
    for mode in ("lockstep-pubsub", "lockstep"):
        with running_service(release_bin, args) as port, outsider(port) as evil, \
                ZenohShell.open(scenario, robot, "proposed", None, True, release_bin, "lockstep", 20.0, tmp_path) as clean:

            def on_state(sample: zenoh.Sample, evil: zenoh.Session = evil) -> None:
                # The state's (Int64 stamp_ns, UInt64 seq) lead its zenoh-ext payload; the forged
                # command has them, and 999 N m on every joint.
                head = sample.payload.to_bytes()[:16]
                with lock:
                    body = template.get("command")
                if body is None:
                    return
                raw = head + body[16:]
                evil.put(f"{prefix}/command", raw, encoding=zenoh.Encoding.ZENOH_SERIALIZED)
                fake = zext.z_serialize((zext.UInt64(0), zext.Int64(0), "00000000000000000000000000000bad"))
                evil.put(f"{prefix}/command", raw, encoding=zenoh.Encoding.ZENOH_SERIALIZED, attachment=fake)
                evil.put(f"{prefix}/status", json.dumps({"state": "stale", "counters": {"stale_events": 99}}),
                         encoding=zenoh.Encoding.APPLICATION_JSON)
                with lock:
                    forged["commands"] += 2

            def on_step(query: zenoh.Query) -> None:
                with lock:
                    body = template.get("command")
                    forged["replies"] += body is not None
                if body is not None and query.payload is not None:
                    query.reply(f"{prefix}/step", query.payload.to_bytes()[:16] + body[16:], encoding=zenoh.Encoding.ZENOH_SERIALIZED)

            states = evil.declare_subscriber(f"{prefix}/state", on_state)
            steps = evil.declare_queryable(f"{prefix}/step", on_step)
            endpoint = f"tcp/127.0.0.1:{port}"
            with ZenohShell.open(scenario, robot, "proposed", endpoint, False, release_bin, mode, 20.0, tmp_path, key_prefix=prefix) as attacked:
                # A forger in the harness's own process too: its replies come before any remote
                # one, so the harness surely meets them.
                local = attacked.session.declare_queryable(f"{prefix}/step", on_step) if mode == "lockstep" else None
                q0, qd = clean.start()[0], np.zeros(robot.nv)
                first = attacked.step(0, 0.0, q0, qd)
                assert np.array_equal(first.values, clean.step(0, 0.0, q0, qd).values)
                fields = attacked.config["command"]["fields"]
                assert [f["name"] for f in fields[:2]] == ["stamp_ns", "seq"], fields
                with lock:
                    template["command"] = forged_command(attacked, 999.0)
                for k in range(1, 120):
                    q = q0 + 1e-4 * k
                    a, b = attacked.step(k, k * 1e-3, q, qd), clean.step(k, k * 1e-3, q, qd)
                    assert np.array_equal(a.values, b.values), (mode, k)
                    assert np.all(np.abs(a.tau) < 999.0)
                assert attacked.foreign_commands > 0, (mode, "no forgery reached the harness")
                assert attacked.report()["foreign_commands"] == attacked.foreign_commands
                with lock:
                    template.clear()
                if local is not None:
                    local.undeclare()
            states.undeclare()
            steps.undeclare()
    assert forged["commands"] > 200 and forged["replies"] > 100, forged


def forged_command(shell: ZenohShell, effort: float) -> bytes:
    """A command in the service's zenoh-ext layout (stamp and seq 0) with every effort `effort`:
    the bytes of one real command with its effort list rewritten."""
    spec = shell.config["command"]["fields"]
    values: list[object] = []
    for field in spec:
        kind = field["type"]
        if field["name"] == "effort":
            values.append([effort] * len(shell.robot.joint_names))
        elif kind == "Int64":
            values.append(zext.Int64(0))
        elif kind == "UInt64":
            values.append(zext.UInt64(0))
        elif kind == "float":
            values.append(0.0)
        elif kind == "bool":
            values.append(False)
        elif kind == "str":
            values.append("ok")
        elif kind == "list[float]":
            values.append([0.0] * len(shell.robot.joint_names))
        else:
            values.append([])
    return bytes(zext.z_serialize(tuple(values)).to_bytes())


def test_two_sessions_answering_config_are_refused(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """A process answering `config` in the service's place (its own id in reply and attachment):
    the harness will not pick one of the two."""
    path = shortened(repo, tmp_path, "blasting-b", 2.0)
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    args = ["--scenario", str(path), "--method", "proposed", "--robot-id", "arm6"]
    with running_service(release_bin, args) as port, outsider(port) as evil:
        prefix = "brace/arm6"
        real = next(iter(evil.get(f"{prefix}/config", timeout=10.0))).ok
        assert real is not None
        body = json.loads(real.payload.to_bytes())
        me = str(evil.info.zid())
        body["session_id"] = me

        def on_config(query: zenoh.Query) -> None:
            query.reply(f"{prefix}/config", json.dumps(body), encoding=zenoh.Encoding.APPLICATION_JSON,
                        attachment=zext.z_serialize((zext.UInt64(0), zext.Int64(0), me)))

        impostor = evil.declare_queryable(f"{prefix}/config", on_config)
        answers(port, f"{prefix}/config", 2)
        with pytest.raises(ShellError, match="2 sessions answer"):
            ZenohShell.open(scenario, robot, "proposed", f"tcp/127.0.0.1:{port}", False, release_bin, "lockstep", 10.0, tmp_path,
                            key_prefix=prefix)
        impostor.undeclare()
