"""The ROS 2 mode from the ROS side: `brace-service --protocol ros2` behind a Zenoh router (the
`router` example, the zenoh library's router mode), spoken to with payloads that the `rosbags`
package writes and reads (its Jazzy typestore: an encoder independent of the service's) and
rmw_zenoh's attachment. Every process is started here on free loopback ports and stopped by its
PID."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import zenoh
import zenoh.ext as zext

from brace_harness.plants.factory import make_plant
from brace_harness.robot import PhysicalRobot
from brace_harness.scenario import Scenario
from brace_harness.shells.ros2 import FLOAT64_MULTI_ARRAY, JOINT_STATE, Ros2Shell, attachment, read_attachment, topic_key, typestore
from brace_harness.shells.zenoh_service import client_config
from conftest import free_port
from test_couplings import builtin, shortened

#: What the Jazzy type descriptions hash to (REP 2011), as rosbags computes them.
HASHES = {JOINT_STATE: "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e",
          FLOAT64_MULTI_ARRAY: "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"}


def start(command: list[str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as f:
        return subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT, start_new_session=True)


def stop(p: subprocess.Popen[bytes]) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


class Stack:
    """A router and a ROS 2 service behind it, and a client session of the router."""

    def __init__(self, release_bin: Path, repo: Path, work: Path, scenario: str = "heavy-lift", method: str = "proposed-descent") -> None:
        self.session: Any = None
        self.router: subprocess.Popen[bytes] | None = None
        self.service: subprocess.Popen[bytes] | None = None
        try:
            self._start(release_bin, repo, work, scenario, method)
        except BaseException:
            self.close()  # nothing left running when the start fails halfway
            raise

    def _start(self, release_bin: Path, repo: Path, work: Path, scenario: str, method: str) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.router = start([str(release_bin / "examples" / "router"), "--listen", self.endpoint], work / "router.log")
        conf = work / "service.json5"
        conf.write_text(json.dumps({"connect": {"endpoints": [self.endpoint]}}))
        self.service = start([str(release_bin / "brace-service"), "--scenario", str(repo / "robots" / "scenarios" / f"{scenario}.toml"),
                              "--method", method, "--robot-id", "sawyer", "--protocol", "ros2", "--zenoh-config", str(conf),
                              "--watchdog-ms", "60000"], work / "service.log")
        deadline = time.monotonic() + 30
        while self.session is None:
            try:
                self.session = zenoh.open(client_config(self.endpoint))
            except Exception:
                assert time.monotonic() < deadline, "no router within 30 s"
                time.sleep(0.1)
        self.config: dict[str, Any] = {}
        while not self.config:
            assert time.monotonic() < deadline, f"no config within 30 s: {(work / 'service.log').read_text()}"
            for reply in self.session.get("brace/sawyer/config", timeout=1.0):
                if reply.ok is not None:
                    self.config = json.loads(reply.ok.payload.to_bytes())


    def close(self) -> None:
        """Stops what was started (also when the start failed halfway)."""
        if self.session is not None:
            self.session.close()
            self.session = None
        for p in (self.service, self.router):
            if p is not None:
                stop(p)


@pytest.fixture
def stack(release_bin: Path, repo: Path, tmp_path: Path) -> Iterator[Stack]:
    s = Stack(release_bin, repo, tmp_path)
    try:
        yield s
    finally:
        s.close()
        assert s.service is not None and s.router is not None
        assert s.service.poll() is not None and s.router.poll() is not None, "both stopped by their PIDs"


def joint_state(types: Any, stamp_ns: int, names: list[str], q: list[float], qd: list[float]) -> bytes:
    msg = types.types[JOINT_STATE](
        header=types.types["std_msgs/msg/Header"](stamp=types.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="base"),
        name=names, position=np.array(q, dtype=np.float64), velocity=np.array(qd, dtype=np.float64), effort=np.zeros(len(names)))
    return bytes(types.serialize_cdr(msg, JOINT_STATE))


def test_type_hashes_and_keys_are_rosbags(stack: Stack) -> None:
    types = typestore()
    ros = stack.config["ros2"]
    for ros_type, want in HASHES.items():
        assert types.hash_rihs01(ros_type) == want
    assert ros["joint_states"]["key_expr"] == topic_key(0, "/joint_states", JOINT_STATE, types.hash_rihs01(JOINT_STATE))
    assert ros["commands"]["key_expr"] == topic_key(0, "/effort_controller/commands", FLOAT64_MULTI_ARRAY, types.hash_rihs01(FLOAT64_MULTI_ARRAY))
    assert ros["joint_states"]["type_hash"] == HASHES[JOINT_STATE]
    # The graph: node, subscription, publisher tokens of /brace_controller, read through the router.
    tokens = [str(r.ok.key_expr) for r in stack.session.liveliness().get("@ros2_lv/**", timeout=5.0) if r.ok is not None]
    zid = stack.config["session_id"]
    assert f"@ros2_lv/0/{zid}/0/0/NN/%/%/brace_controller" in tokens, tokens
    for kind, topic, ros_type in (("MS", "%joint_states", JOINT_STATE), ("MP", "%effort_controller%commands", FLOAT64_MULTI_ARRAY)):
        want = f"/{kind}/%/%/brace_controller/{topic}/{ros_type.replace('/msg/', '::msg::dds_::')}_/{HASHES[ros_type]}/"
        assert any(want in t and t.startswith(f"@ros2_lv/0/{zid}/0/") for t in tokens), (want, tokens)
    # Our attachment bytes are zenoh-ext's serialization of (int64, int64, [u8; 16]).
    gid = bytes(range(16))
    assert attachment(3, -5, gid) == bytes(zext.z_serialize((zext.Int64(3), zext.Int64(-5), [zext.UInt8(b) for b in gid])).to_bytes())


def test_rosbags_payloads_in_and_out_and_bad_messages_refused(stack: Stack) -> None:
    types = typestore()
    ros = stack.config["ros2"]
    joints = stack.config["joints"]
    starts = {v["name"]: v["start"] for v in stack.config["variables"]}
    q0 = [starts[f"q.{j}"] for j in joints]
    got: list[tuple[bytes, bytes]] = []
    statuses: list[dict[str, Any]] = []
    commands = stack.session.declare_subscriber(ros["commands"]["key_expr"], lambda s: got.append((s.payload.to_bytes(), s.attachment.to_bytes())))
    status = stack.session.declare_subscriber("brace/sawyer/status", lambda s: statuses.append(json.loads(s.payload.to_bytes())))
    publisher = stack.session.declare_publisher(ros["joint_states"]["key_expr"])
    for reply in stack.session.get("brace/sawyer/config", timeout=5.0):  # the declarations have arrived
        assert reply.ok is not None

    def wait(what: str, until: Any, within: float = 10.0) -> None:
        deadline = time.monotonic() + within
        while not until():
            assert time.monotonic() < deadline, f"{what} within {within} s; statuses: {statuses[-3:]}"
            time.sleep(0.005)

    # A broadcaster's message: every joint of the robot (a head and a gripper too), its own order.
    names = ["head_pan", *reversed(joints), "gripper"]
    q = [0.1, *reversed(q0), 0.02]
    qd = [0.0] * len(names)
    seq = 0
    encodings = [None, zenoh.Encoding.APPLICATION_CDR, zenoh.Encoding.ZENOH_BYTES]
    for k in range(6):
        seq += 1
        payload = joint_state(types, 10**9 + k * 10**6, names, q, qd)
        kwargs: dict[str, Any] = {"attachment": attachment(seq, time.time_ns(), bytes(16))}
        if encodings[k % 3] is not None:
            kwargs["encoding"] = encodings[k % 3]
        publisher.put(payload + (b"\0" * (k % 2) * 4), **kwargs)
        wait(f"command {k}", lambda k=k: len(got) == k + 1)
    service_gid = bytes.fromhex(ros["commands"]["publisher_gid"])
    for i, (payload, att) in enumerate(got):
        msg = types.deserialize_cdr(payload, FLOAT64_MULTI_ARRAY)
        assert [(d.label, d.size, d.stride) for d in msg.layout.dim] == [("joints", len(joints), len(joints))]
        assert msg.layout.data_offset == 0 and len(msg.data) == len(joints) and np.all(np.isfinite(msg.data))
        n, stamp, gid = read_attachment(att)
        assert (n, gid) == (i + 1, service_gid), "sequence numbers from 1; the GID the config reply names"
        assert abs(stamp - time.time_ns()) < 60e9
    assert np.abs(types.deserialize_cdr(got[0][0], FLOAT64_MULTI_ARRAY).data).max() > 1.0, "the arm holds a payload: real torques"

    # Bad ROS messages: no command, an error in status naming the field; the service keeps serving.
    good = joint_state(types, 2 * 10**9, names, q, qd)
    missing = joint_state(types, 2 * 10**9, [n for n in names if n != joints[2]], [x for n, x in zip(names, q, strict=True) if n != joints[2]], qd[:-1])
    nan_q = list(q)
    nan_q[names.index(joints[4])] = float("nan")
    # A ROS 2 publisher of another version of JointState: its key (never read by the service) and
    # its graph token, as every rmw_zenoh publisher declares one (how the service finds it).
    wrong_hash = stack.session.declare_publisher(ros["joint_states"]["key_expr"].replace(HASHES[JOINT_STATE], "RIHS01_" + "0" * 64))
    talker_token = (f"@ros2_lv/0/{stack.session.zid()}/0/1/MP/%/%/talker/%joint_states/sensor_msgs::msg::dds_::JointState_/"
                    f"RIHS01_{'0' * 64}/::,10:,:,:,,")
    tokens: list[Any] = []
    for reply in stack.session.get("brace/sawyer/config", timeout=5.0):
        assert reply.ok is not None
    cases = [
        ("payload", lambda: publisher.put(good[:3], attachment=attachment(100, 0, bytes(16)))),
        ("name", lambda: publisher.put(good[:45], attachment=attachment(101, 0, bytes(16)))),
        ("attachment", lambda: publisher.put(good)),
        ("attachment", lambda: publisher.put(good, attachment=b"\0" * 40)),
        ("name", lambda: publisher.put(missing, attachment=attachment(102, 0, bytes(16)))),
        (f"position[{names.index(joints[4])}]", lambda: publisher.put(joint_state(types, 2 * 10**9, names, nan_q, qd), attachment=attachment(103, 0, bytes(16)))),
        ("key_expr", lambda: (wrong_hash.put(good, attachment=attachment(104, 0, bytes(16))),
                              tokens.append(stack.session.liveliness().declare_token(talker_token)))),
    ]
    for field, send in cases:
        before, seen = len(got), len(statuses)
        send()
        wait(f"an error naming {field}", lambda field=field, seen=seen: any(
            s["state"] == "error" and str((s.get("last_error") or {}).get("field", "")).startswith(field) for s in statuses[seen:]))
        assert len(got) == before, f"{field}: no command for a refused message"
    last = statuses[-1]["last_error"]
    assert "another version" in last["message"] and HASHES[JOINT_STATE] in last["message"] and "publisher /talker" in last["message"], last
    publisher.put(good, attachment=attachment(200, 0, bytes(16)))
    wait("the next good state answered", lambda: len(got) == 7)
    for obj in (commands, status, publisher, wrong_hash, *tokens):
        obj.undeclare()


@pytest.mark.parametrize("name,method", [("blasting-b", "proposed"), ("heavy-lift", "proposed-descent")])
def test_closed_loop_over_ros_messages_equals_brace_simulate(repo: Path, release_bin: Path, tmp_path: Path, name: str, method: str) -> None:
    """MuJoCo in lock-step over pub/sub, ROS messages both ways (rosbags' CDR, through a router):
    every recorded torque equals `brace simulate`'s to 1e-9."""
    path = shortened(repo, tmp_path, name, 3.0)
    scenario = Scenario.load(path)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    _, ref = builtin(release_bin, path, method, tmp_path / "builtin")
    plant, _ = make_plant("mujoco", scenario, release_bin / "brace", tmp_path, states=3)
    steps = int(round(scenario.timing.duration * scenario.timing.control_rate))
    every = int(round(scenario.timing.control_rate / scenario.timing.record_rate))
    taus: list[np.ndarray] = []
    with Ros2Shell.open(scenario, robot, method, None, True, release_bin, 20.0, tmp_path / "ros2") as shell:
        q0, _ = shell.start()
        assert np.allclose(q0, [ref[f"q.{j}"][0] for j in robot.joint_names], atol=1e-12)

        def controller(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            tau = shell.step(k, t, q, qd).tau
            taus.append(tau.copy())
            return tau

        plant.run(q0, np.zeros_like(q0), steps, controller)
        processes = list(shell.processes)
        assert shell.foreign_commands == 0
    assert all(p.poll() is not None for p in processes), "router and service stopped by their PIDs"
    recorded = np.array(taus)[::every]
    want = np.column_stack([ref[f"tau.{j}"] for j in robot.joint_names])[: len(recorded)]
    assert len(recorded) == len(want) > 10
    worst = float(np.max(np.abs(recorded - want) / np.maximum(1.0, np.abs(want))))
    assert worst < 1e-9, f"{name} {method}: ROS torques differ from brace simulate's by {worst:.3g} (relative)"
    assert np.max(np.abs(want)) > 1.0


def test_plant_notices_a_killed_service_and_applies_no_command(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """SIGKILL the service mid-run: the waiting step ends on the service's vanished liveliness
    token (not the 20 s timeout) with that message, and returns no command."""
    from brace_harness.shells.base import ShellError

    scenario = Scenario.load(repo / "robots" / "scenarios" / "heavy-lift.toml")
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    with Ros2Shell.open(scenario, robot, "proposed-descent", None, True, release_bin, 20.0, tmp_path) as shell:
        q0, _ = shell.start()
        for k in range(20):
            shell.step(k, k * shell.dt, q0, np.zeros_like(q0))
        service = shell.processes[1]
        assert "brace-service" in str(service.args[0])
        service.send_signal(signal.SIGKILL)
        service.wait(timeout=10)
        killed = time.monotonic()
        with pytest.raises(ShellError, match="liveliness token brace/heavy-lift/alive went away"):
            for k in range(20, 40):
                shell.step(k, k * shell.dt, q0, np.zeros_like(q0))
        assert time.monotonic() - killed < 15.0, "noticed through the token, within the Zenoh lease, not the step timeout"
