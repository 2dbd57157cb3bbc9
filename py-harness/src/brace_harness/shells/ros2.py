"""The ROS 2 coupling: `brace-service --protocol ros2` behind a Zenoh router, spoken to as a ROS 2
stack on rmw_zenoh speaks to it (docs/ros2.md).

The plant publishes `sensor_msgs/msg/JointState` on the joint-state topic's rmw_zenoh key and reads
`std_msgs/msg/Float64MultiArray` from the command topic's, CDR payloads written and read by the
`rosbags` package (its Jazzy typestore; an encoder independent of the service's), each sample with
rmw_zenoh's attachment (int64 sequence number from 1, int64 source timestamp in ns, 16-byte GID).
The keys' type hashes are rosbags' `hash_rihs01` of the types: they must equal the ones the service
announces in its config reply, or the shell refuses to start.

Lock-step over pub/sub only: the state of `t_k` (header stamp `1 s + k dt`) is published, then the
plant waits (at most the timeout) for the command from the service's publisher (the GID its config
reply names) that answers it: the service numbers its commands from 1, one per accepted state, so
the answer to the k-th state is command k + 1. A refused state (an `error` status naming its
sequence number) or a watchdog event stops the run with the service's message. The command carries
only the torques: the shell's outputs are `tau.<joint>`.

`start_service`: the shell starts a Zenoh router (the `router` example program, the zenoh library's
router mode) on a free loopback port and `brace-service --protocol ros2` connected to it, and
stops both by their PIDs when it closes; the plant's session is a client of the router. Otherwise
`connect` names a running router with the service behind it: on loopback (`tcp/127.0.0.1:PORT`) or
at a private IPv4 address (10/8, 172.16/12, 192.168/16: another host of a lab network), never a
public one.

The service's liveliness token (`brace/<robot>/alive`) is watched: when it goes away (the service
stopped, crashed or became unreachable for its Zenoh lease), the step waiting for a command stops
the run with that message instead of waiting out the timeout, and no command is applied.
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..binaries import BinaryError, find, stop
from ..outputs import OutputLayout, ShellOutput
from ..robot import PhysicalRobot
from ..scenario import Scenario
from ..spatial import Mat
from .base import Shell, ShellError
from .zenoh_service import PUBSUB_WATCHDOG_MS, STAMP0_NS, free_port, release, robot_id

JOINT_STATE = "sensor_msgs/msg/JointState"
FLOAT64_MULTI_ARRAY = "std_msgs/msg/Float64MultiArray"


def dds_name(ros_type: str) -> str:
    """`sensor_msgs/msg/JointState` -> `sensor_msgs::msg::dds_::JointState_` (rmw_zenoh's key chunk)."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    """rmw_zenoh's data key: `<domain>/<topic without its leading '/'>/<DDS type>/<RIHS01 hash>`."""
    return f"{domain}/{topic.strip('/')}/{dds_name(ros_type)}/{type_hash}"


def attachment(seq: int, stamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's attachment: the zenoh-ext serialization of (int64 sequence number, int64 source
    timestamp ns, [u8; 16] GID): 8 + 8 bytes little endian, the array's length (16), its bytes."""
    return seq.to_bytes(8, "little", signed=True) + stamp_ns.to_bytes(8, "little", signed=True) + bytes([16]) + bytes(gid)


def router_config(endpoint: str):  # type: ignore[no-untyped-def]
    """A client session of the router at `endpoint`: loopback or a private IPv4 address only;
    multicast scouting and gossip off; reconnecting every 250 ms to 1 s after a lost link."""
    import ipaddress
    import re

    import zenoh

    m = re.fullmatch(r"tcp/([0-9.]+|localhost):(\d{1,5})", endpoint)
    host = m.group(1) if m else ""
    try:
        private = host == "localhost" or ipaddress.IPv4Address(host).is_loopback or ipaddress.IPv4Address(host).is_private
    except ValueError:
        private = False
    if not m or not private:
        raise ShellError(f"--connect {endpoint}: expected tcp/<loopback or private IPv4 address>:PORT (a router on this machine or a lab network)")
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("connect/retry", '{ period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2 }')
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return conf


def read_attachment(raw: bytes) -> tuple[int, int, bytes]:
    """(sequence number, source timestamp ns, GID) of an rmw_zenoh attachment."""
    if len(raw) != 33 or raw[16] != 16:
        raise ValueError(f"{len(raw)} bytes: not rmw_zenoh's 33-byte attachment")
    return int.from_bytes(raw[:8], "little", signed=True), int.from_bytes(raw[8:16], "little", signed=True), raw[17:]


class Ros2Shell(Shell):
    kind = "ros2"

    def __init__(self) -> None:
        super().__init__()
        self.processes: list[subprocess.Popen[bytes]] = []
        self.logs: list[Path] = []
        self.session: Any = None
        self.router_endpoint = ""
        #: Commands from another publisher than the service's (ignored).
        self.foreign_commands = 0

    @classmethod
    def open(cls, scenario: Scenario, robot: PhysicalRobot, method: str, connect: str | None, start_service: bool,
             brace_bin: Path | None, timeout: float, work: Path, domain: int = 0) -> Ros2Shell:
        import zenoh

        shell = cls()
        try:
            shell.robot = robot
            shell.timeout = timeout
            shell.dt = 1.0 / scenario.timing.control_rate
            shell.period_ns = round(shell.dt * 1e9)
            shell.prefix = f"brace/{robot_id(scenario)}"
            shell.types = typestore()
            if start_service:
                if connect:
                    raise ShellError("give either --connect ROUTER (a running router with the service behind it) or --start-service, not both")
                port = free_port()
                connect = f"tcp/127.0.0.1:{port}"
                shell._start_router(brace_bin, connect, work)
                shell._start_service(scenario, method, brace_bin, connect, work, domain)
            elif not connect:
                raise ShellError("--via ros2 needs --connect ROUTER (the Zenoh router the service is behind) or --start-service")
            shell.router_endpoint = connect
            shell._connect(zenoh, method, domain)
        except BaseException:
            shell.close()
            raise
        return shell

    # -- processes -----------------------------------------------------------------------
    def _spawn(self, command: list[str], name: str, work: Path) -> subprocess.Popen[bytes]:
        work.mkdir(parents=True, exist_ok=True)
        log_path = work / f"{name}.log"
        with log_path.open("wb") as log:
            process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        self.processes.append(process)
        self.logs.append(log_path)
        return process

    def _start_router(self, brace_bin: Path | None, endpoint: str, work: Path) -> None:
        try:
            exe = find("router", brace_bin)
        except BinaryError:
            if brace_bin is None:
                raise
            exe = find("router", Path(brace_bin) / "examples")  # cargo puts examples there
        self._spawn([str(exe), "--listen", endpoint], "router", work)

    def _start_service(self, scenario: Scenario, method: str, brace_bin: Path | None, router: str, work: Path, domain: int) -> None:
        exe = find("brace-service", brace_bin)
        work.mkdir(parents=True, exist_ok=True)
        conf = work / "ros2-service.json5"
        conf.write_text(json.dumps({"connect": {"endpoints": [router]}}))
        self._spawn([str(exe), "--scenario", str(scenario.file), "--method", method, "--robot-id", robot_id(scenario),
                     "--protocol", "ros2", "--ros-domain-id", str(domain), "--zenoh-config", str(conf),
                     "--watchdog-ms", str(PUBSUB_WATCHDOG_MS)], "brace-service-ros2", work)

    def _logs(self) -> str:
        said = []
        for p in self.logs:
            if p.exists():
                lines = p.read_text(errors="replace").strip().splitlines()
                if lines:
                    said.append(f"{p.stem} said: " + " | ".join(lines[-4:]))
        return ("; " + "; ".join(said)) if said else ""

    def _exited(self) -> str:
        gone = [p for p in self.processes if p.poll() is not None]
        return "".join(f" ({Path(str(p.args[0])).name} exited with status {p.returncode})" for p in gone) + (self._logs() if gone else "")

    # -- opening -------------------------------------------------------------------------
    def _connect(self, zenoh: Any, method: str, domain: int) -> None:
        deadline = time.monotonic() + self.timeout
        while self.session is None:
            try:
                self.session = zenoh.open(router_config(self.router_endpoint))
            except Exception as e:
                if time.monotonic() > deadline or self._exited():
                    raise ShellError(f"no Zenoh router at {self.router_endpoint} within {self.timeout:.0f} s ({e}){self._exited()}") from None
                time.sleep(0.1)
        config = None
        while config is None:
            if time.monotonic() > deadline or self._exited():
                raise ShellError(f"no ROS 2 brace-service answered {self.prefix}/config behind {self.router_endpoint} within {self.timeout:.0f} s{self._exited()}")
            config = self._get_config()
            if config is None:
                time.sleep(0.1)
        self.config = config
        ros = config.get("ros2")
        if config.get("protocol") != "ros2" or not isinstance(ros, dict):
            raise ShellError(f"the service on {self.prefix} runs protocol {config.get('protocol')!r}, not ros2")
        joints = list(config.get("joints", []))
        if joints != self.robot.joint_names:
            raise ShellError(f"the service controls joints {joints}, the plant has {self.robot.joint_names}")
        if config.get("method") != method:
            raise ShellError(f"the service runs method '{config.get('method')}', not '{method}'")
        # The keys from rosbags' own type hashes: they must be the service's.
        states_key = topic_key(int(ros["domain_id"]), ros["joint_states"]["topic"], JOINT_STATE, self.types.hash_rihs01(JOINT_STATE))
        commands_key = topic_key(int(ros["domain_id"]), ros["commands"]["topic"], FLOAT64_MULTI_ARRAY, self.types.hash_rihs01(FLOAT64_MULTI_ARRAY))
        for what, ours, theirs in (("joint-state", states_key, ros["joint_states"]["key_expr"]), ("command", commands_key, ros["commands"]["key_expr"])):
            if ours != theirs:
                raise ShellError(f"the {what} key from rosbags' type hash, {ours}, is not the service's {theirs}")
        if list(ros["commands"].get("joints", [])) != joints:
            raise ShellError(f"the command's data order {ros['commands'].get('joints')} is not the chain order {joints}")
        self.service_gid = bytes.fromhex(ros["commands"]["publisher_gid"])
        starts = {v["name"]: v.get("start") for v in config.get("variables", []) if isinstance(v, dict) and "name" in v}
        self._start = np.array([float(starts[f"q.{j}"]) for j in joints])
        virtual = list(config.get("virtual_joints", []))
        self._start_virtual = np.array([float(starts.get(f"q_virtual.{j}") or 0.0) for j in virtual])
        self.outputs = OutputLayout.torques_only(joints, virtual)
        self.our_gid = bytes(range(16))
        self.seq = 0
        self.answered = 0
        self.lock = threading.Condition()
        self.answer: tuple[int, Any] | None = None
        self.problem: str | None = None

        def on_command(sample: Any) -> None:
            try:
                seq, _, gid = read_attachment(bytes(sample.attachment.to_bytes()) if sample.attachment is not None else b"")
            except ValueError:
                gid, seq = b"", -1
            if gid != self.service_gid:
                self.foreign_commands += 1
                return
            with self.lock:
                self.answer = (seq, sample.payload.to_bytes())
                self.lock.notify_all()

        def on_status(sample: Any) -> None:
            try:
                st = json.loads(sample.payload.to_bytes())
            except ValueError:
                return
            error = st.get("last_error") or {}
            problem = None
            if st.get("state") == "stale":
                problem = f"the service's watchdog fired (no state for {st.get('watchdog_timeout_ms')} ms)"
            elif st.get("state") == "error" and isinstance(error, dict) and error.get("seq") == self.seq and self.seq > 0:
                problem = f"the service refused it: field {error.get('field')}: {error.get('message')}"
            if problem is not None:
                with self.lock:
                    self.problem = problem
                    self.lock.notify_all()

        def on_alive(sample: Any) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                with self.lock:
                    self.problem = f"the service's liveliness token {self.prefix}/alive went away (brace-service stopped, crashed or is unreachable)"
                    self.lock.notify_all()

        self.subscribers = [self.session.declare_subscriber(commands_key, on_command),
                            self.session.declare_subscriber(f"{self.prefix}/status", on_status)]
        # history: the token that exists now is announced (a PUT), so that its DELETE comes.
        self.alive = self.session.liveliness().declare_subscriber(f"{self.prefix}/alive", on_alive, history=True)
        self.publisher = self.session.declare_publisher(states_key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        # A query after the declarations: once answered, the service has seen them.
        if self._get_config() is None:
            raise ShellError(f"the service did not answer {self.prefix}/config again")
        self.JointState = self.types.types[JOINT_STATE]
        self.Header = self.types.types["std_msgs/msg/Header"]
        self.Time = self.types.types["builtin_interfaces/msg/Time"]
        self.names = list(joints)
        self.empty = np.zeros(0)

    def _get_config(self) -> dict[str, Any] | None:
        import zenoh

        for reply in self.session.get(f"{self.prefix}/config", timeout=1.0, encoding=zenoh.Encoding.APPLICATION_JSON):
            if reply.ok is None:
                raise ShellError(f"{self.prefix}/config: error reply: {reply.err.payload.to_bytes().decode(errors='replace')}")
            try:
                return dict(json.loads(reply.ok.payload.to_bytes()))
            except ValueError as e:
                raise ShellError(f"{self.prefix}/config: not JSON: {e}") from None
        return None

    def start(self) -> tuple[Mat, Mat]:
        return self._start.copy(), self._start_virtual.copy()

    # -- one period ----------------------------------------------------------------------
    def state_payload(self, k: int, q: Mat, qd: Mat) -> bytes:
        stamp = STAMP0_NS + k * self.period_ns
        msg = self.JointState(header=self.Header(stamp=self.Time(sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000), frame_id=""),
                              name=self.names, position=np.asarray(q, dtype=np.float64), velocity=np.asarray(qd, dtype=np.float64), effort=self.empty)
        return bytes(self.types.serialize_cdr(msg, JOINT_STATE))

    def step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        started = time.perf_counter()
        try:
            payload = self.state_payload(k, q, qd)
            self.seq += 1
            want = self.answered + 1
            with self.lock:
                self.answer = None
            self.publisher.put(payload, attachment=attachment(self.seq, time.time_ns(), self.our_gid))
            deadline = time.monotonic() + self.timeout
            with self.lock:
                while (self.answer is None or self.answer[0] < want) and self.problem is None:
                    left = deadline - time.monotonic()
                    if left <= 0:
                        raise ShellError(f"step at t = {t:.4f} s (state {k}): no Float64MultiArray from the service within {self.timeout:.0f} s{self._exited()}")
                    self.lock.wait(left)
                if self.problem is not None:
                    raise ShellError(f"step at t = {t:.4f} s (state {k}): {self.problem}")
                seq, raw = self.answer  # type: ignore[misc]
            if seq != want:
                raise ShellError(f"step at t = {t:.4f} s (state {k}): the service's command {seq} came, expected {want} (one per state)")
            self.answered = seq
            msg = self.types.deserialize_cdr(bytes(raw), FLOAT64_MULTI_ARRAY)
            dims = [(d.label, d.size, d.stride) for d in msg.layout.dim]
            n = len(self.names)
            if dims != [("joints", n, n)] or len(msg.data) != n:
                raise ShellError(f"step at t = {t:.4f} s: the command's layout {dims} with {len(msg.data)} values is not one dimension 'joints' of {n}")
            return ShellOutput(np.array(msg.data, dtype=float), self.outputs)
        finally:
            self.shell_seconds += time.perf_counter() - started

    def report(self) -> dict[str, Any]:
        return {"ros2_router": self.router_endpoint, "foreign_commands": self.foreign_commands,
                "ros2_outputs": "tau only (a Float64MultiArray carries the torques)"}

    # -- closing -------------------------------------------------------------------------
    def close(self) -> None:
        release(self, ("subscribers", "publisher", "alive"))
        # The service first, then the router it connects to.
        for p in reversed(self.processes):
            stop(p)
        self.processes = []
