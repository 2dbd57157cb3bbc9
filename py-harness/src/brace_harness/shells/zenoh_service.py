"""The Zenoh coupling: `brace-service` through the eclipse-zenoh client (docs/protocol.md).

Keys under the controller's prefix (default `brace/<robot id>`): `config` (JSON queryable: joints,
virtual joints, the variable table with start values, the command message's fields), `step`
(lock-step queryable: one state in, one command out), `state` (states in) and `command` (commands
out). The command's fields are the controller's outputs in the FMU's order (command_spec.py): the
shell's output names, so a run through the service records the FMU's columns.

- Lock-step (`mode="lockstep"`): one `step` query per control period with the state at `t_k`,
  stamped `k * dt` in integer nanoseconds (the service's trajectory clock is the stamp); the
  answer's torque is held over `[t_k, t_k + dt]`. Deterministic: the zero-delay loop of `brace
  simulate`.
- Lock-step over pub/sub (`mode="lockstep-pubsub"`): the state of `t_k` published on `state`, then
  the plant waits (at most the timeout) for the command answering it on `command`; the same
  deterministic loop as `lockstep`, through the service's pub/sub path (about 0.1 ms less per
  period than a Zenoh get/reply from Python). The service's watchdog watches pub/sub states, and
  its resume rule would shift the trajectory clock after a pause: the service the harness starts
  gets `--watchdog-ms 60000`, and a watchdog event seen in the service's status (an external
  service's own timeout) stops the run with an error. A refused state (an `error` status naming
  its seq) stops it at once.
- Free-running (`mode="free"`): the plant publishes its state on `state` at the control rate
  against the wall clock and waits for the answer to the state it just sent at most until 80 % of
  the period has passed. A period whose answer did not arrive by then is a *missed period*: the
  plant holds the newest command it has received (the answer to an earlier state, perhaps a late
  one), returned with `age` = how many periods older its state is, so the recording marks it
  (never age 0, never the answer to the new state). The first state's answer is awaited without a
  deadline (nothing to hold yet) and the wall clock starts when it comes. A loop that wakes more
  than 10 % of a period after its tick (the plant, Python or the machine stalled it) sends at once
  and slips the schedule by that much (counted in `schedule_slips`), instead of sending a burst of
  states whose deadlines have all passed. The run reports the latency (state published -> its
  command received, every answer, late ones included) percentiles, the missed periods, the late
  answers and, per hop, where a period's time goes (`hops_us`, see `FreeTrace`; the service's own
  share from its status windows).

The session is a client of the service's endpoint on 127.0.0.1, with multicast scouting and gossip
off. `--start-service` starts `brace-service` on a free loopback port and stops it (by its PID)
when the run ends; a service that does not answer `config` within the timeout is an error.
"""

from __future__ import annotations

import json
import math
import re
import socket
import subprocess
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..binaries import find, stop
from ..outputs import OutputLayout, OutputLayoutError, ShellOutput
from ..robot import PhysicalRobot
from ..scenario import Scenario
from ..spatial import Mat
from .base import Shell, ShellError
from .command_spec import CommandSpec, CommandSpecError
from .zenoh_codec import CommandDecodeError, CommandDecoder, CommandLayoutError, StateEncoder, decode_generic

STAMP0_NS = 1_000_000_000
MODES = ("lockstep", "lockstep-pubsub", "free")
#: The watchdog of a service started for pub/sub lock-step (the service's largest; the harness's
#: own timeout on an answer is shorter).
PUBSUB_WATCHDOG_MS = 60000
#: Length of the harness's own wake-up sample on `command` (session-local; commands are longer).
WAKE_LEN = 15
#: `ShellOutput.age` of a period that applied no command at all (free-running: the service was gone).
NO_COMMAND = -1


class FreeTrace:
    """Per-period timestamps of the free-running loop, in ns of one clock (perf_counter_ns,
    CLOCK_MONOTONIC on Linux, the clock of Rust's Instant in the service): how late the loop woke
    for each tick, each put call, each state's round trip to its command's callback, the
    callback -> loop wake-up of answers in time, the plant and glue between periods."""

    def __init__(self) -> None:
        self.pacing: list[int] = []
        self.put: list[int] = []
        self.round_trip: list[int] = []
        self.wake: list[int] = []
        self.plant: list[int] = []
        self.sent: dict[int, int] = {}  # seq -> put start, until its round trip is taken


def hop(ns: list[int]) -> dict[str, float]:
    """median, p99 and max in us (empty when nothing was measured)."""
    if not ns:
        return {}
    x = np.array(ns, dtype=float) * 1e-3
    return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def robot_id(scenario: Scenario) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "-", scenario.name) or "robot"


#: The session settings the harness uses on both sides when it starts the service itself
#: (lowlatency transport, QoS off; see the file).
LOWLATENCY_CONFIG = Path(__file__).resolve().parent.parent / "zenoh-lowlatency.json5"


def session_config_file(zenoh_config: Path | str | None, start_service: bool) -> Path | None:
    """The json5 file applied to both sessions: the given one; "default" for Zenoh's own defaults
    (no file); none given: the low-latency preset when the harness starts the service (it then
    sets both sides), Zenoh's defaults when it connects to a running one (whose settings it does
    not know)."""
    if zenoh_config is None:
        return LOWLATENCY_CONFIG if start_service else None
    if str(zenoh_config) == "default":
        return None
    path = Path(zenoh_config)
    if not path.is_file():
        raise ShellError(f"--zenoh-config {path}: no such file")
    return path


def client_config(endpoint: str, file: Path | None = None):  # type: ignore[no-untyped-def]
    """A client session of the service at `endpoint` (loopback only): `file`'s settings, then
    the endpoints and scouting forced to loopback-only, multicast scouting and gossip off."""
    import zenoh

    if not re.fullmatch(r"tcp/127\.0\.0\.1:\d{1,5}", endpoint) and not re.fullmatch(r"tcp/localhost:\d{1,5}", endpoint):
        raise ShellError(f"--connect {endpoint}: expected tcp/127.0.0.1:PORT (the harness talks to loopback services only)")
    if file is not None:
        try:
            conf = zenoh.Config.from_file(str(file))
        except Exception as e:
            raise ShellError(f"--zenoh-config {file}: {e}") from None
    else:
        conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return conf


def release(owner: Any, names: tuple[str, ...]) -> None:
    """Undeclares `owner`'s Zenoh entities named `names` (each one, or a list of them) and closes
    its `session`; each attribute is set to None, so that closing twice does nothing. Errors of a
    session already gone are ignored: closing must not fail."""
    for name in names:
        objs = getattr(owner, name, None)
        for obj in objs if isinstance(objs, list) else ([objs] if objs is not None else []):
            try:
                obj.undeclare()
            except Exception:
                pass
        setattr(owner, name, None)
    if getattr(owner, "session", None) is not None:
        try:
            owner.session.close()
        except Exception:
            pass
        owner.session = None


class ZenohShell(Shell):
    kind = "zenoh"
    #: Free-running pacing: the loop sleeps until this long before each tick (sleep overshoots by
    #: its 50 us timer slack and the wake-up) and spins the rest. Measured 2026-12-22: pacing error
    #: p99 under 1 us; sleeping to the tick instead (1 us timer slack) gave a p99 of 50-70 us and
    #: more periods lost to late wake-ups (docs/performance.md, "Free-running tail").
    SPIN_NS = 300_000

    def __init__(self) -> None:
        super().__init__()
        self.process: subprocess.Popen[bytes] | None = None
        self.session: Any = None
        self.log_path: Path | None = None
        self.config_file: Path | None = None
        #: Of shell_seconds in lock-step: encoding states and decoding commands (the rest is the
        #: Zenoh round trip, the service's controller step included).
        self.codec_seconds = 0.0
        self.latencies_ns: list[int] = []
        self.missed = 0
        self.periods = 0
        self.late_commands = 0
        #: Commands, step replies and statuses from another session than the service's (ignored).
        self.foreign_commands = 0
        #: The zenoh-ext serialization of the service's session id: the tail of its attachments.
        self.source_tail = b""

    # -- opening ---------------------------------------------------------------------------
    @classmethod
    def open(cls, scenario: Scenario, robot: PhysicalRobot, method: str, connect: str | None, start_service: bool,
             brace_bin: Path | None, mode: str, timeout: float, work: Path, key_prefix: str | None = None,
             zenoh_config: Path | str | None = None) -> ZenohShell:
        """`zenoh_config`: see `session_config_file` (the low-latency preset when the service is
        started here)."""
        import zenoh

        shell = cls()
        try:
            if mode not in MODES:
                raise ShellError(f"Zenoh mode '{mode}': expected one of {', '.join(MODES)}")
            shell.mode = mode
            shell.robot = robot
            shell.dt = 1.0 / scenario.timing.control_rate
            shell.timeout = timeout
            rid = robot_id(scenario)
            shell.prefix = key_prefix or f"brace/{rid}"
            shell.config_file = session_config_file(zenoh_config, start_service)
            if start_service:
                if connect:
                    raise ShellError("give either --connect ENDPOINT (a running service) or --start-service, not both")
                port = free_port()
                connect = f"tcp/127.0.0.1:{port}"
                exe = find("brace-service", brace_bin)
                work.mkdir(parents=True, exist_ok=True)
                shell.log_path = work / f"brace-service-{port}.log"
                log = shell.log_path.open("wb")
                command = [str(exe), "--scenario", str(scenario.file), "--method", method, "--robot-id", rid, "--listen", connect]
                if mode == "lockstep-pubsub":
                    command += ["--watchdog-ms", str(PUBSUB_WATCHDOG_MS)]
                if shell.config_file is not None:
                    command += ["--zenoh-config", str(shell.config_file)]
                shell.process = subprocess.Popen(
                    command,
                    stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                )
                log.close()
            elif not connect:
                raise ShellError("--via zenoh needs --connect ENDPOINT (a running brace-service) or --start-service")
            shell.endpoint = connect
            shell._connect(zenoh, method, timeout)
        except BaseException:
            shell.close()
            raise
        return shell

    def _service_log(self) -> str:
        if self.log_path is None or not self.log_path.exists():
            return ""
        text = self.log_path.read_text(errors="replace").strip().splitlines()
        return ("; brace-service said: " + " | ".join(text[-5:])) if text else ""

    def _connect(self, zenoh: Any, method: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        last_error = ""
        config = client_config(self.endpoint, self.config_file)
        while self.session is None:
            if self.process is not None and self.process.poll() is not None:
                raise ShellError(f"brace-service exited with status {self.process.returncode} before answering{self._service_log()}")
            try:
                self.session = zenoh.open(config)
            except Exception as e:  # nobody listening yet
                last_error = str(e)
                if time.monotonic() > deadline:
                    raise ShellError(f"no Zenoh service at {self.endpoint} within {timeout:.0f} s ({last_error}){self._service_log()}") from None
                time.sleep(0.1)
        reply = None
        while reply is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise ShellError(f"the service at {self.endpoint} did not answer {self.prefix}/config within {timeout:.0f} s (is the key prefix right?){self._service_log()}")
            reply = self._get_config(min(1.0, remaining))
            if reply is None and self.process is not None and self.process.poll() is not None:
                # The same words whichever wait saw the exit (the session may open before it).
                raise ShellError(f"brace-service exited with status {self.process.returncode} before answering{self._service_log()}")
        self.config = config = reply
        joints = list(config.get("joints", []))
        virtual = list(config.get("virtual_joints", []))
        if joints != self.robot.joint_names or virtual != self.robot.virtual_joints:
            raise ShellError(f"the service at {self.endpoint} controls joints {joints} + virtual {virtual}, the plant has {self.robot.joint_names} + virtual {self.robot.virtual_joints}")
        if config.get("method") != method:
            raise ShellError(f"the service at {self.endpoint} runs method '{config.get('method')}', not '{method}'")
        starts = {v["name"]: v.get("start") for v in config.get("variables", []) if isinstance(v, dict) and "name" in v}
        try:
            self._start = np.array([float(starts[f"q.{j}"]) for j in joints])
        except (KeyError, TypeError, ValueError):
            raise ShellError("the service's config reply carries no start values for q.<joint>") from None
        self._start_virtual = np.array([float(starts.get(f"q_virtual.{j}") or 0.0) for j in virtual])
        try:
            self.command_spec = CommandSpec.from_config(config)
            self.outputs = OutputLayout(self.command_spec.output_names, joints, virtual)
        except (CommandSpecError, OutputLayoutError) as e:
            raise ShellError(f"the service at {self.endpoint}: its command message: {e}") from None
        self.encoder = StateEncoder(joints)
        try:
            self.decoder: CommandDecoder | None = CommandDecoder(self.command_spec)
        except CommandLayoutError:
            self.decoder = None  # a field type without a fast decoder: zenoh.ext's for every command
        self._serialized = zenoh.Encoding.ZENOH_SERIALIZED
        self.period_ns = round(self.dt * 1e9)
        # One queryable answers each step with one reply: no consolidation, so the reply is handed
        # over when it arrives (the default, `Latest` for this selector, holds it until the
        # query's final message).
        # Every queryable on the key is asked (not Zenoh's best match): another session answering
        # there cannot take the service's place; its replies are passed over (`_ours`).
        self.querier = self.session.declare_querier(f"{self.prefix}/step", timeout=self.timeout, consolidation=zenoh.ConsolidationMode.NONE,
                                                    target=zenoh.QueryTarget.ALL)
        if self.mode == "free":
            self._setup_free()
        elif self.mode == "lockstep-pubsub":
            self._setup_pubsub()

    def _get_config(self, timeout: float) -> dict[str, Any] | None:
        """The service's config reply. Every reply is read: two sessions answering on this prefix
        (a second service, or a process answering in the service's place) are an error, not a
        choice of the first."""
        import zenoh
        import zenoh.ext as zext

        key = f"{self.prefix}/config"
        answers: dict[str, dict[str, Any]] = {}
        for reply in self.session.get(key, timeout=timeout, encoding=zenoh.Encoding.APPLICATION_JSON, target=zenoh.QueryTarget.ALL,
                                      consolidation=zenoh.ConsolidationMode.NONE):
            if reply.ok is None:
                raise ShellError(f"{key}: error reply: {reply.err.payload.to_bytes().decode(errors='replace')}")
            try:
                body = json.loads(reply.ok.payload.to_bytes())
                _, _, source = zext.z_deserialize(tuple[zext.UInt64, zext.Int64, str], reply.ok.attachment)
            except (json.JSONDecodeError, zext.ZDeserializeError, TypeError) as e:
                raise ShellError(f"{key}: reply is not a config reply with a source attachment: {e}") from None
            if body.get("session_id") != source:
                raise ShellError(f"{key}: a reply whose session_id {body.get('session_id')!r} is not its attachment's source {source!r}")
            answers[source] = body
        if len(answers) > 1:
            raise ShellError(f"{key}: {len(answers)} sessions answer ({', '.join(sorted(answers))}); expected one service on this prefix")
        if not answers:
            return None
        source, body = next(iter(answers.items()))
        self.source_tail = bytes(zext.z_serialize(source).to_bytes())
        return body

    def _ours(self, sample: Any) -> bool:
        """Whether a command, reply or status comes from the service's session; counts the others."""
        attachment = sample.attachment
        if attachment is not None and attachment.to_bytes()[16:] == self.source_tail:
            return True
        self.foreign_commands += 1
        return False

    def _get_json(self, key: str, timeout: float) -> dict[str, Any] | None:
        import zenoh

        for reply in self.session.get(key, timeout=timeout, encoding=zenoh.Encoding.APPLICATION_JSON):
            if reply.ok is not None:
                try:
                    return json.loads(reply.ok.payload.to_bytes())
                except json.JSONDecodeError as e:
                    raise ShellError(f"{key}: reply is not JSON: {e}") from None
            raise ShellError(f"{key}: error reply: {reply.err.payload.to_bytes().decode(errors='replace')}")
        return None

    def start(self) -> tuple[Mat, Mat]:
        return self._start.copy(), self._start_virtual.copy()

    # -- payloads --------------------------------------------------------------------------
    def _state(self, k: int, q: Mat, qd: Mat) -> bytes:
        return self.encoder.state(STAMP0_NS + k * self.period_ns, k, q, qd)

    def _command(self, payload: Any, k: int, t: float, raw: bytes | None = None) -> ShellOutput:
        data = payload.to_bytes() if raw is None else raw
        try:
            if self.decoder is None:
                raise CommandLayoutError("no fast decoder")
            _, seq, values = self.decoder.command(data)
        except CommandLayoutError:
            try:
                _, seq, values = decode_generic(self.command_spec, data)
            except CommandDecodeError as e:
                raise ShellError(f"step at t = {t:.4f} s: cannot decode the command: {e}") from None
        if seq != k:
            raise ShellError(f"step at t = {t:.4f} s: the command answers state {seq}, not {k}")
        return ShellOutput(np.array(values, dtype=float), self.outputs)

    # -- lock-step -------------------------------------------------------------------------
    def step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        if self.mode == "free":
            return self._free_step(k, t, q, qd)
        if self.mode == "lockstep-pubsub":
            return self._pubsub_step(k, t, q, qd)
        started = time.perf_counter()
        try:
            payload = self._state(k, q, qd)
            sent = time.perf_counter()
            for reply in self.querier.get(payload=payload, encoding=self._serialized):
                received = time.perf_counter()
                if reply.ok is not None and not self._ours(reply.ok):
                    continue  # another session answering the step key
                if reply.ok is None:
                    raise ShellError(f"step at t = {t:.4f} s (state {k}): the service refused it: {reply.err.payload.to_bytes().decode(errors='replace')}")
                out = self._command(reply.ok.payload, k, t)
                self.codec_seconds += (sent - started) + (time.perf_counter() - received)
                return out
        finally:
            self.shell_seconds += time.perf_counter() - started
        alive = "" if self.process is None or self.process.poll() is None else f" (brace-service exited with status {self.process.returncode}{self._service_log()})"
        raise ShellError(f"step at t = {t:.4f} s (state {k}): no answer from {self.prefix}/step within {self.timeout:.0f} s{alive}")

    # -- lock-step over pub/sub -------------------------------------------------------------
    def _setup_pubsub(self) -> None:
        import zenoh

        self.command_key = f"{self.prefix}/command"
        self.awaited = -1
        #: (seq, perf_counter when its state was published) while a step waits for its command;
        #: one attribute, so the timeout thread reads the seq and the start of the same wait.
        self.waiting: tuple[int, float] | None = None
        self.stale: dict[str, Any] | None = None
        self.refused: dict[str, Any] | None = None
        self.stale_baseline: int | None = None
        self.commands = self.session.declare_subscriber(self.command_key, zenoh.handlers.FifoChannel(64))

        def on_status(sample: Any) -> None:
            if not self._ours(sample):
                return
            try:
                st = json.loads(sample.payload.to_bytes())
                events = int((st.get("counters") or {}).get("stale_events", 0))
            except (ValueError, TypeError, AttributeError):
                return
            if self.stale_baseline is None:
                self.stale_baseline = events
            if st.get("state") == "stale" or events > self.stale_baseline:
                self.stale = st
                self._wake(self.awaited)
            error = st.get("last_error") or {}
            if st.get("state") == "error" and isinstance(error, dict) and error.get("seq") == self.awaited and self.awaited >= 0:
                self.refused = error
                self._wake(self.awaited)

        self.status_subscriber = self.session.declare_subscriber(f"{self.prefix}/status", on_status)
        self.publisher = self.session.declare_publisher(f"{self.prefix}/state", encoding=zenoh.Encoding.ZENOH_SERIALIZED,
                                                        congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        # A query after the declarations: once it is answered the service has seen them (one link,
        # declarations ahead of data), so the command of the first state finds our subscriber.
        if self._get_config(self.timeout) is None:
            raise ShellError(f"the service at {self.endpoint} did not answer {self.prefix}/config within {self.timeout:.0f} s")
        self.watch_stop = threading.Event()
        self.watcher = threading.Thread(target=self._watch, name="brace-harness-timeout", daemon=True)
        self.watcher.start()

    def _wake(self, k: int) -> None:
        """Ends a blocked wait for the command of state k: a session-local sample on `command`."""
        import zenoh

        try:
            self.session.put(self.command_key, b"wake" + k.to_bytes(11, "little", signed=True), allowed_destination=zenoh.Locality.SESSION_LOCAL)
        except Exception:
            pass

    def _watch(self) -> None:
        """Wakes a wait that has lasted longer than the timeout, with the seq of that wait: a wake
        that comes after its step got its command (and the next step began) names the old seq and
        is discarded, instead of ending the next step's wait at once. The thread writes nothing the
        step reads; it remembers which wait it woke, to wake each one once."""
        woken: tuple[int, float] | None = None
        while not self.watch_stop.wait(0.05):
            waiting = self.waiting
            if waiting is not None and waiting is not woken and time.perf_counter() - waiting[1] > self.timeout:
                woken = waiting
                self._wake(waiting[0])

    def _pubsub_step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        started = time.perf_counter()
        try:
            payload = self._state(k, q, qd)
            stamp = STAMP0_NS + k * self.period_ns
            self.awaited = k
            sent = time.perf_counter()
            self.waiting = (k, sent)
            self.publisher.put(payload)
            while True:
                sample = self.commands.recv()
                raw = sample.payload.to_bytes()
                if len(raw) == WAKE_LEN and sample.attachment is None:
                    if int.from_bytes(raw[4:], "little", signed=True) != k:
                        continue  # a late wake-up for an earlier state
                    self.waiting = None
                    if self.refused is not None:
                        e = self.refused
                        raise ShellError(f"step at t = {t:.4f} s (state {k}): the service refused it: field {e.get('field')}: {e.get('message')}")
                    if self.stale is not None:
                        raise ShellError(f"step at t = {t:.4f} s (state {k}): the service's watchdog fired (no state for {self.stale.get('watchdog_timeout_ms')} ms): "
                                         "its resume rule shifts the trajectory clock, so the run is no longer lock-step")
                    alive = "" if self.process is None or self.process.poll() is None else f" (brace-service exited with status {self.process.returncode}{self._service_log()})"
                    raise ShellError(f"step at t = {t:.4f} s (state {k}): no command on {self.command_key} within {self.timeout:.0f} s{alive}")
                # The answer to this state comes from the service's session and carries its seq and
                # its stamp (the first 16 bytes); any other command (another session's, an earlier
                # state's, late or repeated, or another publisher's state with the same seq) is
                # discarded and the wait goes on.
                if not self._ours(sample):
                    continue
                if len(raw) >= 16 and int.from_bytes(raw[8:16], "little") == k and int.from_bytes(raw[:8], "little", signed=True) == stamp:
                    break
            self.waiting = None
            received = time.perf_counter()
            if self.stale is not None:
                raise ShellError(f"step at t = {t:.4f} s (state {k}): the service's watchdog fired: its resume rule shifts the trajectory clock, so the run is no longer lock-step")
            out = self._command(None, k, t, raw)
            self.codec_seconds += (sent - started) + (time.perf_counter() - received)
            return out
        finally:
            self.shell_seconds += time.perf_counter() - started

    # -- free-running ----------------------------------------------------------------------
    def _setup_free(self) -> None:
        import zenoh

        self.holds_commands = True
        #: Guards what the callback thread and the loop share (awaited, answer, freshest, sent_ns).
        self.lock = threading.Lock()
        #: Released by the callback when the awaited answer is in (a binary semaphore: one wake-up,
        #: no Condition machinery); drained before each state is sent.
        self.arrived = threading.Lock()
        self.arrived.acquire()
        self.awaited = -1
        self.answer: Any = None  # the awaited state's command payload, once it came
        #: (seq, payload) of the newest command received, whichever state it answers: what the
        #: plant holds when a period's answer misses.
        self.freshest: tuple[int, Any] | None = None
        self.decoded: tuple[int, ShellOutput] | None = None  # the last held command, decoded
        self.sent_ns: dict[int, int] = {}  # seq -> perf_counter_ns when its state was published
        self.answered_ns: dict[int, int] = {}  # seq -> perf_counter_ns when its command came (bounded)
        self.held_periods = 0
        self.slips = 0
        self.slip_ns = 0
        self.trace = FreeTrace()
        self.service_windows: list[dict[str, Any]] = []
        #: The service's liveliness (`alive`): set when its token goes (stopped, killed, lost for
        #: its lease), cleared once a service answers `config` again; each outage recorded.
        self.service_lost = False
        self.service_back = False
        self.next_config_try = 0.0
        self.outages: list[dict[str, Any]] = []
        self.periods_without_service = 0

        def on_command(sample: Any) -> None:
            arrived = time.perf_counter_ns()
            if not self._ours(sample):
                return
            payload = sample.payload
            seq = self._seq_of(payload)
            with self.lock:
                sent = self.sent_ns.pop(seq, None)
                if sent is not None:  # every answer counts, late ones too
                    self.latencies_ns.append(arrived - sent)
                    self.answered_ns[seq] = arrived
                    if seq != self.awaited:
                        self.late_commands += 1
                if self.freshest is None or seq > self.freshest[0]:
                    self.freshest = (seq, payload)
                if seq == self.awaited and self.answer is None:
                    self.answer = payload
                    self.arrived.release()

        def on_status(sample: Any) -> None:
            # The service's own latency windows (state in its callback -> command handed to Zenoh).
            if not self._ours(sample):
                return
            try:
                st = json.loads(sample.payload.to_bytes())
                window = {"latency": dict(st["latency"]), "step": dict(st["step"])}
            except (ValueError, TypeError, KeyError, AttributeError):
                return
            if window["latency"].get("window"):
                self.service_windows.append(window)

        def on_alive(sample: Any) -> None:
            with self.lock:
                if sample.kind == zenoh.SampleKind.DELETE and not self.service_lost:
                    self.service_lost = True
                    self.freshest = None  # a command of a service that is gone is never held
                    self.decoded = None
                    self.outages.append({"lost_at_step": self.periods, "back_at_step": None, "periods": 0})
                elif sample.kind == zenoh.SampleKind.PUT and self.service_lost:
                    self.service_back = True

        self.subscriber = self.session.declare_subscriber(f"{self.prefix}/command", on_command)
        self.status_subscriber = self.session.declare_subscriber(f"{self.prefix}/status", on_status)
        # history: the token that exists now is announced (a PUT, ignored), so that its DELETE comes.
        self.alive_subscriber = self.session.liveliness().declare_subscriber(f"{self.prefix}/alive", on_alive, history=True)
        self.publisher = self.session.declare_publisher(f"{self.prefix}/state", encoding=zenoh.Encoding.ZENOH_SERIALIZED, congestion_control=zenoh.CongestionControl.DROP, express=True)
        self.clock0_ns: int | None = None
        self.last_end_ns: int | None = None

    def _seq_of(self, payload: Any) -> int:
        # The command starts with (Int64 stamp_ns, UInt64 seq): 8 + 8 little-endian bytes.
        return int.from_bytes(payload.to_bytes()[8:16], "little")

    def _wait_answer(self, k: int, deadline_ns: int) -> Any | None:
        """The command answering state k if it comes before `deadline_ns` (perf_counter_ns)."""
        while True:
            remaining = deadline_ns - time.perf_counter_ns()
            if remaining <= 0 or self.arrived.acquire(True, remaining * 1e-9):
                break
        with self.lock:
            got = self.answer if self.awaited == k else None
            self.awaited = -1  # a later answer to k is late: it no longer releases `arrived`
            return got

    def _free_step(self, k: int, t: float, q: Mat, qd: Mat) -> ShellOutput:
        entry = time.perf_counter_ns()
        tr = self.trace
        if self.last_end_ns is not None:
            tr.plant.append(entry - self.last_end_ns)
        first = self.clock0_ns is None
        tick = entry if first else self.clock0_ns + k * self.period_ns  # type: ignore[operator]
        if not first:
            # Pace: the state of t_k leaves at clock0 + k dt. Sleep (the GIL released) until
            # SPIN_NS before the tick, then spin the rest.
            remaining = tick - time.perf_counter_ns()
            if remaining > self.SPIN_NS:
                time.sleep((remaining - self.SPIN_NS) * 1e-9)
            while time.perf_counter_ns() < tick:
                pass
        wake = time.perf_counter_ns()
        late = wake - tick
        tr.pacing.append(late)
        if late > self.period_ns // 10 and not first:
            # The loop overran (the plant, Python or the machine stalled it): this state leaves
            # now and the schedule slips with it, instead of a burst of states whose deadlines
            # have all passed. Counted, not hidden.
            self.slips += 1
            self.slip_ns += late
            self.clock0_ns += late  # type: ignore[operator]
            tick = wake
        started = time.perf_counter()
        if self.service_lost:
            answer = self._without_service(k)
            if answer is not None:
                self.shell_seconds += time.perf_counter() - started
                self.last_end_ns = time.perf_counter_ns()
                return answer
        payload = self._state(k, q, qd)
        with self.lock:
            self.awaited = k
            self.answer = None
            self.arrived.acquire(False)  # drain a release that came after its wait had ended
            self.sent_ns[k] = time.perf_counter_ns()
            # Forget states whose answers never came (bounded memory over long runs).
            if len(self.sent_ns) > 1000:
                for old in sorted(self.sent_ns)[:-100]:
                    del self.sent_ns[old]
        put0 = time.perf_counter_ns()
        self.publisher.put(payload)
        put1 = time.perf_counter_ns()
        tr.put.append(put1 - put0)
        tr.sent[k] = put0
        if first:
            # The first state: nothing to hold yet, so its answer is awaited (bounded by the
            # timeout) and the wall clock starts when it has come: period 0 has no deadline.
            got = self._wait_answer(k, put1 + round(self.timeout * 1e9))
            if got is None:
                raise ShellError(f"no command on {self.prefix}/command within {self.timeout:.0f} s of the first state")
            self.clock0_ns = time.perf_counter_ns()
        else:
            got = self._wait_answer(k, tick + self.period_ns * 8 // 10)
        woke = time.perf_counter_ns()
        self.periods += 1
        if got is not None:
            answer = self._command(got, k, t)
            tr.wake.append(woke - self.answered_ns.get(k, woke))
        else:
            # Missed: the plant holds the newest command it has (the answer to an earlier state),
            # marked with its age; never reported as the answer to this state.
            self.missed += 1
            self.held_periods += 1
            with self.lock:
                freshest = self.freshest
            if freshest is None:
                # Nothing to hold: the service that answered is gone (a restarted one has not
                # answered yet). No command is applied, marked as such.
                self.periods_without_service += 1
                answer = ShellOutput(np.zeros(self.outputs.size), self.outputs, age=NO_COMMAND)
            else:
                seq, held = freshest
                if self.decoded is None or self.decoded[0] != seq:
                    self.decoded = (seq, self._command(held, seq, t))
                answer = ShellOutput(self.decoded[1].values, self.outputs, age=k - seq)
        if len(self.answered_ns) > 1000:
            with self.lock:
                for old in sorted(self.answered_ns)[:-100]:
                    tr.round_trip.append(self.answered_ns.pop(old) - tr.sent.pop(old, 0))
        self.shell_seconds += time.perf_counter() - started
        self.last_end_ns = time.perf_counter_ns()
        return answer

    def _without_service(self, k: int) -> ShellOutput | None:
        """A period while the service's token is gone: no state is sent and no command applied
        (zero torque, age NO_COMMAND), until a service answers `config` again (its new session id
        is then the one accepted); then None, and the period runs as usual."""
        now = time.monotonic()
        if self.service_back and now >= self.next_config_try:
            # A token is back: once its service answers config (asked at most every 0.1 s),
            # its session is the one whose commands are taken.
            self.next_config_try = now + 0.1
            if self._get_config(0.2) is not None:
                with self.lock:
                    self.service_lost = self.service_back = False
                    self.outages[-1]["back_at_step"] = k
                return None
        self.periods += 1
        self.periods_without_service += 1
        self.outages[-1]["periods"] += 1
        return ShellOutput(np.zeros(self.outputs.size), self.outputs, age=NO_COMMAND)

    def _config_label(self) -> str:
        return str(self.config_file) if self.config_file is not None else "zenoh defaults"

    def report(self) -> dict[str, Any]:
        if self.mode != "free":
            return {"zenoh_mode": self.mode, "zenoh_config": self._config_label(), "codec_time_s": self.codec_seconds,
                    "foreign_commands": self.foreign_commands}
        lat = np.array(self.latencies_ns, dtype=float) * 1e-6
        pct = {f"p{p}": float(np.percentile(lat, p)) for p in (50, 90, 99, 99.9)} if len(lat) else {}
        tr = self.trace
        with self.lock:
            tr.round_trip += [a - tr.sent[s] for s, a in self.answered_ns.items() if s in tr.sent]
        windows = self.service_windows

        def service(part: str) -> dict[str, float]:
            # Over the service's status windows (the last 1024 answers each): the median of their
            # medians, the largest p99 and max.
            ws = [w[part] for w in windows if w[part].get("window")]
            if not ws:
                return {}
            return {"median": float(np.median([w["median_us"] for w in ws])), "p99": float(max(w["p99_us"] for w in ws)),
                    "max": float(max(w["max_us"] for w in ws))}

        return {
            "zenoh_mode": "free",
            "zenoh_config": self._config_label(),
            "periods": self.periods,
            "missed_periods": self.missed,
            "missed_fraction": self.missed / self.periods if self.periods else math.nan,
            "held_periods": self.held_periods,
            # Periods with no command at all (the service's token was gone, or nothing to hold).
            "periods_without_service": self.periods_without_service,
            "service_outages": self.outages,
            "late_commands": self.late_commands,
            "foreign_commands": self.foreign_commands,
            "schedule_slips": {"count": self.slips, "total_ms": self.slip_ns * 1e-6},
            "latency_ms": {**pct, "max": float(lat.max()) if len(lat) else math.nan, "answered": int(len(lat))},
            # Where a period's time goes, per hop (us; median, p99, max; one CLOCK_MONOTONIC clock).
            "hops_us": {
                "pacing_error": hop(tr.pacing),
                "put_call": hop(tr.put),
                "state_to_command": hop(tr.round_trip),
                "service_state_to_command": service("latency"),
                "service_controller_step": service("step"),
                "command_to_loop_wake": hop(tr.wake),
                "plant_and_glue": hop(tr.plant),
            },
        }

    # -- closing ---------------------------------------------------------------------------
    def close(self) -> None:
        watcher = getattr(self, "watcher", None)
        if watcher is not None:
            self.watch_stop.set()
            watcher.join(timeout=5)
            self.watcher = None
        release(self, ("subscriber", "status_subscriber", "alive_subscriber", "commands", "publisher", "querier"))
        if self.process is not None:
            stop(self.process)
            self.process = None
