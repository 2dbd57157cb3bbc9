"""A ROS-side peer for tests/test_ros2_netns.py, run inside a network namespace (`ip netns exec`):

- `loop`: a MuJoCo plant in lock-step over ROS messages with the service behind the router
  (the harness's Ros2Shell), `--steps` control periods; writes every torque to `--out` (.npy).
- `publish`: a JointState publisher at `--rate` Hz (stamps from the monotonic clock), logging each
  command it receives and the service's liveliness (`brace/<robot>/alive`) as JSON lines.
- `observe`: logs every status, command and liveliness change it sees as JSON lines.

Every line has `t`, CLOCK_MONOTONIC seconds (one clock for every namespace of the machine), so the
test can time what each side saw against what it did. Runs until SIGTERM (or `--steps`)."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

#: Session settings of the test's peers: client of the router; reconnect quickly after a lost link.
RETRY = {"timeout_ms": -1, "exit_on_failure": False, "retry": {"period_init_ms": 250, "period_max_ms": 1000, "period_increase_factor": 2}}


def session(endpoint: str) -> Any:
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    for k, v in RETRY.items():
        conf.insert_json5(f"connect/{k}", json.dumps(v))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    return zenoh.open(conf)


class Log:
    def __init__(self, path: Path) -> None:
        self.file = path.open("a", buffering=1)
        self.lock = threading.Lock()

    def __call__(self, event: str, **fields: Any) -> None:
        with self.lock:
            self.file.write(json.dumps({"t": time.monotonic(), "event": event, **fields}) + "\n")


def wait_for_stop() -> threading.Event:
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    return stop


def keys(s: Any, prefix: str, within: float = 60.0) -> dict[str, Any]:
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        for reply in s.get(f"{prefix}/config", timeout=1.0):
            if reply.ok is not None:
                return dict(json.loads(reply.ok.payload.to_bytes()))
        time.sleep(0.1)
    raise SystemExit(f"no {prefix}/config within {within} s")


def loop(args: argparse.Namespace) -> None:
    from brace_harness.plants.factory import make_plant
    from brace_harness.robot import PhysicalRobot
    from brace_harness.scenario import Scenario
    from brace_harness.shells.ros2 import Ros2Shell

    scenario = Scenario.load(Path(args.scenario))
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    plant, _ = make_plant("mujoco", scenario, Path(args.brace_bin) / "brace", Path(args.work), states=2)
    taus: list[np.ndarray] = []
    with Ros2Shell.open(scenario, robot, args.method, args.connect, False, Path(args.brace_bin), 30.0, Path(args.work)) as shell:
        q0, _ = shell.start()

        def controller(k: int, t: float, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
            tau = shell.step(k, t, q, qd).tau
            taus.append(tau.copy())
            return tau

        plant.run(q0, np.zeros_like(q0), args.steps, controller)
    np.save(args.out, np.array(taus))


def publish(args: argparse.Namespace) -> None:
    from brace_harness.shells.ros2 import JOINT_STATE, attachment, typestore

    log = Log(Path(args.log))
    stop = wait_for_stop()
    s = session(args.connect)
    config = keys(s, args.prefix)
    ros, joints = config["ros2"], config["joints"]
    starts = {v["name"]: v["start"] for v in config["variables"]}
    q0 = np.array([starts[f"q.{j}"] for j in joints], dtype=np.float64)
    types = typestore()
    JointState, Header, Time = (types.types[n] for n in (JOINT_STATE, "std_msgs/msg/Header", "builtin_interfaces/msg/Time"))
    s.declare_subscriber(ros["commands"]["key_expr"], lambda sample: log("command", seq=int.from_bytes(bytes(sample.attachment.to_bytes())[:8], "little")))
    s.liveliness().declare_subscriber(f"{args.prefix}/alive", lambda sample: log("alive", kind=str(sample.kind)), history=True)
    pub = s.declare_publisher(ros["joint_states"]["key_expr"])
    log("ready")
    period, seq, tick = 1.0 / args.rate, 0, time.monotonic()
    while not stop.is_set():
        seq += 1
        stamp = time.monotonic_ns()
        msg = JointState(header=Header(stamp=Time(sec=stamp // 10**9, nanosec=stamp % 10**9), frame_id=""), name=joints, position=q0,
                         velocity=np.zeros(len(joints)), effort=np.zeros(0))
        pub.put(bytes(types.serialize_cdr(msg, JOINT_STATE)), attachment=attachment(seq, time.time_ns(), bytes(16)))
        tick += period
        stop.wait(max(0.0, tick - time.monotonic()))
    s.close()


def observe(args: argparse.Namespace) -> None:
    log = Log(Path(args.log))
    stop = wait_for_stop()
    s = session(args.connect)

    def on_status(sample: Any) -> None:
        st = json.loads(sample.payload.to_bytes())
        log("status", state=st.get("state"), error=(st.get("last_error") or {}).get("field"), sent=(st.get("counters") or {}).get("commands_sent"))

    s.declare_subscriber(f"{args.prefix}/status", on_status)
    s.declare_subscriber(args.commands, lambda sample: log("command"))
    s.liveliness().declare_subscriber("@ros2_lv/**", lambda sample: log("ros2_token", kind=str(sample.kind), key=str(sample.key_expr)))
    s.liveliness().declare_subscriber(f"{args.prefix}/alive", lambda sample: log("alive", kind=str(sample.kind)))
    log("ready")
    stop.wait()
    s.close()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("mode", choices=("loop", "publish", "observe"))
    p.add_argument("--connect", required=True)
    p.add_argument("--prefix", default="brace/sawyer")
    p.add_argument("--scenario")
    p.add_argument("--method", default="proposed")
    p.add_argument("--brace-bin")
    p.add_argument("--work", default=".")
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--out")
    p.add_argument("--rate", type=float, default=100.0)
    p.add_argument("--log")
    p.add_argument("--commands", default="0/effort_controller/commands/**")
    args = p.parse_args()
    {"loop": loop, "publish": publish, "observe": observe}[args.mode](args)


if __name__ == "__main__":
    sys.exit(main())
