"""The ROS 2 mode across hosts, as rmw_zenoh is deployed: a Zenoh router, `brace-service
--protocol ros2` and the plant, each in its own Linux network namespace, linked by veth pairs on a
private subnet (10.213.1.0/24 router-service, 10.213.2.0/24 router-plant) that the test creates
and removes itself, also on failure. Then the faults, each timed on CLOCK_MONOTONIC (one clock for
every namespace) from what the other side sees:

- the plant's link goes down and comes back: the service's status turns stale within two
  watchdog periods, no command is published from old data, it resumes on the next state;
- the service is killed (SIGKILL) and restarted: its liveliness tokens disappear (within the
  Zenoh lease), the plant sees it, and the restarted service serves from the plant's next state;
- the router is restarted: service and plant reconnect by themselves;
- the service's host drops off the network without closing its connection: its tokens go when
  the router's lease for it expires, and come back with its link.

Needs root (CI runs as root) and iproute2's `ip`. Processes run under `ip netns exec` (which
execs the program: the PID we hold is the program's) and are stopped by that PID.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from brace_harness.scenario import Scenario
from test_couplings import builtin, shortened

WATCHDOG_MS = 200
#: The measured times, for docs/performance.md (printed with -s, and written next to the logs).
MEASURED: dict[str, float] = {}

pytestmark = pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None, reason="needs root and iproute2 (network namespaces)")


def ip(*args: str) -> None:
    done = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if done.returncode != 0:
        raise RuntimeError(f"ip {' '.join(args)}: {done.stderr.strip()}")


class Hosts:
    """Three namespaces (router, service, plant) and two veth links, removed in `remove`."""

    def __init__(self) -> None:
        tag = f"brc{os.getpid() % 100000}"
        self.ns = {h: f"{tag}{h}" for h in ("r", "s", "p")}
        self.created: list[str] = []
        self.link_to_router = {"s": f"{tag}sr", "p": f"{tag}pr"}
        self.addr = {"rs": "10.213.1.1", "s": "10.213.1.2", "rp": "10.213.2.1", "p": "10.213.2.2"}
        try:
            for ns in self.ns.values():
                ip("netns", "add", ns)
                self.created.append(ns)
                ip("-n", ns, "link", "set", "lo", "up")
            for h, subnet in (("s", "10.213.1"), ("p", "10.213.2")):
                router_end, host_end = f"{tag}r{h}", self.link_to_router[h]
                ip("link", "add", router_end, "netns", self.ns["r"], "type", "veth", "peer", "name", host_end, "netns", self.ns[h])
                ip("-n", self.ns["r"], "addr", "add", f"{subnet}.1/24", "dev", router_end)
                ip("-n", self.ns[h], "addr", "add", f"{subnet}.2/24", "dev", host_end)
                ip("-n", self.ns["r"], "link", "set", router_end, "up")
                ip("-n", self.ns[h], "link", "set", host_end, "up")
        except BaseException:
            self.remove()
            raise

    def remove(self) -> None:
        for ns in self.created:  # removing a namespace removes its ends of the veth pairs
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=30)
        self.created = []

    def run(self, host: str, command: list[str], log: Path) -> subprocess.Popen[bytes]:
        with log.open("wb") as f:
            return subprocess.Popen(["ip", "netns", "exec", self.ns[host], *command], stdin=subprocess.DEVNULL, stdout=f,
                                    stderr=subprocess.STDOUT, start_new_session=True)

    def link(self, host: str, up: bool) -> None:
        ip("-n", self.ns[host], "link", "set", self.link_to_router[host], "up" if up else "down")


class Procs:
    def __init__(self) -> None:
        self.all: list[subprocess.Popen[bytes]] = []

    def add(self, p: subprocess.Popen[bytes]) -> subprocess.Popen[bytes]:
        self.all.append(p)
        return p

    def stop(self, p: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> None:
        if p.poll() is None:
            p.send_signal(sig)
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(timeout=10)

    def stop_all(self) -> None:
        for p in reversed(self.all):
            self.stop(p)


@pytest.fixture
def hosts(tmp_path: Path) -> Iterator[tuple[Hosts, Procs]]:
    h = Hosts()
    procs = Procs()
    try:
        yield h, procs
    finally:
        procs.stop_all()
        h.remove()
        (tmp_path / "measured.json").write_text(json.dumps(MEASURED, indent=1))
        print("measured:", json.dumps(MEASURED))
    names = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, timeout=30).stdout
    assert not any(ns in names for ns in h.ns.values()), "every namespace removed"


def events(log: Path) -> list[dict[str, Any]]:
    if not log.exists():
        return []
    out = []
    for line in log.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            pass  # a line being written
    return out


def wait_event(log: Path, what: str, pred: Any, after: float, within: float) -> dict[str, Any]:
    deadline = time.monotonic() + within
    while True:
        for e in events(log):
            if e["t"] >= after and pred(e):
                return e
        if time.monotonic() > deadline:
            tail = [e for e in events(log) if e["t"] >= after][-5:]
            raise AssertionError(f"{what}: not seen within {within} s; last events {tail}")
        time.sleep(0.01)


def start_router(h: Hosts, procs: Procs, release_bin: Path, tmp: Path, n: int) -> subprocess.Popen[bytes]:
    a = h.addr
    return procs.add(h.run("r", [str(release_bin / "examples" / "router"), "--listen", f"tcp/{a['rs']}:7447", "--listen", f"tcp/{a['rp']}:7447",
                                 "--listen", "tcp/127.0.0.1:7447"], tmp / f"router-{n}.log"))


def start_service(h: Hosts, procs: Procs, release_bin: Path, repo: Path, tmp: Path, n: int, scenario: Path, method: str,
                  watchdog_ms: int, robot: str = "sawyer") -> subprocess.Popen[bytes]:
    conf = tmp / "service.json5"
    conf.write_text(json.dumps({"connect": {"endpoints": [f"tcp/{h.addr['rs']}:7447"]}}))
    return procs.add(h.run("s", [str(release_bin / "brace-service"), "--scenario", str(scenario), "--method", method, "--robot-id", robot,
                                 "--protocol", "ros2", "--zenoh-config", str(conf), "--watchdog-ms", str(watchdog_ms)], tmp / f"service-{n}.log"))


def peer(h: Hosts, procs: Procs, host: str, tmp: Path, *args: str) -> subprocess.Popen[bytes]:
    script = Path(__file__).resolve().parent / "ros2_peer.py"
    return procs.add(h.run(host, [sys.executable, str(script), *args], tmp / f"peer-{host}-{args[0]}.log"))


def test_closed_loop_across_three_namespaces(hosts: tuple[Hosts, Procs], repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """MuJoCo in the plant's namespace, the service in its own, the router between: lock-step over
    ROS messages equals brace simulate's torques to 1e-9."""
    h, procs = hosts
    path = shortened(repo, tmp_path, "blasting-b", 1.5)
    _, ref = builtin(release_bin, path, "proposed", tmp_path / "builtin")
    start_router(h, procs, release_bin, tmp_path, 0)
    # The robot id the harness derives from the scenario's name.
    start_service(h, procs, release_bin, repo, tmp_path, 0, path, "proposed", 60000, robot="blasting-b")
    out = tmp_path / "taus.npy"
    loop = peer(h, procs, "p", tmp_path, "loop", "--connect", f"tcp/{h.addr['rp']}:7447", "--scenario", str(path), "--method", "proposed",
                "--brace-bin", str(release_bin), "--work", str(tmp_path / "plant"), "--steps", "1500", "--out", str(out))
    started = time.monotonic()
    assert loop.wait(timeout=300) == 0, (tmp_path / "peer-p-loop.log").read_text()[-2000:]
    MEASURED["loop_1500_steps_s"] = time.monotonic() - started
    taus = np.load(out)
    timing = Scenario.load(path).timing
    names = [c[4:] for c in ref if c.startswith("tau.")]
    assert len(taus) == 1500
    recorded = taus[:: int(round(timing.control_rate / timing.record_rate))]
    want = np.column_stack([ref[f"tau.{j}"] for j in names])[: len(recorded)]
    worst = float(np.max(np.abs(recorded - want) / np.maximum(1.0, np.abs(want))))
    assert len(recorded) > 10 and worst < 1e-9, f"across namespaces: torques differ from brace simulate's by {worst:.3g}"


def test_faults_link_down_service_killed_router_restarted(hosts: tuple[Hosts, Procs], repo: Path, release_bin: Path, tmp_path: Path) -> None:
    h, procs = hosts
    scenario = repo / "robots" / "scenarios" / "heavy-lift.toml"
    start_router(h, procs, release_bin, tmp_path, 0)
    service = start_service(h, procs, release_bin, repo, tmp_path, 0, scenario, "proposed-descent", WATCHDOG_MS)
    obs, plant = tmp_path / "observer.jsonl", tmp_path / "plant.jsonl"
    peer(h, procs, "r", tmp_path, "observe", "--connect", "tcp/127.0.0.1:7447", "--log", str(obs))
    wait_event(obs, "observer ready", lambda e: e["event"] == "ready", 0, 60)
    peer(h, procs, "p", tmp_path, "publish", "--connect", f"tcp/{h.addr['rp']}:7447", "--log", str(plant), "--rate", "100")
    t0 = time.monotonic()
    wait_event(plant, "the plant's first command", lambda e: e["event"] == "command", 0, 60)
    wait_event(obs, "commands seen at the router", lambda e: e["event"] == "command", t0, 30)
    wait_event(obs, "status running", lambda e: e["event"] == "status" and e["state"] == "running", 0, 30)

    # 1. The plant's link goes down: stale within two watchdog periods, nothing published from old data.
    down = time.monotonic()
    h.link("p", False)
    stale = wait_event(obs, "status stale", lambda e: e["event"] == "status" and e["state"] == "stale", down, 10)
    MEASURED["link_down_to_stale_s"] = stale["t"] - down
    assert stale["t"] - down < 2 * WATCHDOG_MS / 1000, f"stale {stale['t'] - down:.3f} s after the link went down"
    time.sleep(1.0)
    up = time.monotonic()
    late = [e for e in events(obs) if e["event"] == "command" and stale["t"] < e["t"] < up]
    assert not late, f"{len(late)} commands published while stale"
    h.link("p", True)
    resumed = wait_event(obs, "commands again after the link came back", lambda e: e["event"] == "command", up, 30)
    MEASURED["link_up_to_command_s"] = resumed["t"] - up
    wait_event(obs, "status running again", lambda e: e["event"] == "status" and e["state"] == "running", up, 30)

    # 2. SIGKILL the service: its tokens vanish (the router sees the TCP link close); the plant sees it.
    killed = time.monotonic()
    service.send_signal(signal.SIGKILL)
    service.wait(timeout=10)
    gone = wait_event(obs, "the ROS node token deleted", lambda e: e["event"] == "ros2_token" and "DELETE" in e["kind"] and "/NN/" in e["key"], killed, 30)
    MEASURED["kill_to_node_token_gone_s"] = gone["t"] - killed
    lost = wait_event(plant, "the plant sees the service's alive token go", lambda e: e["event"] == "alive" and "DELETE" in e["kind"], killed, 30)
    MEASURED["kill_to_plant_notices_s"] = lost["t"] - killed
    assert gone["t"] - killed < 10.0 and lost["t"] - killed < 10.0, "within the Zenoh lease (10 s)"
    restarted = time.monotonic()
    service = start_service(h, procs, release_bin, repo, tmp_path, 1, scenario, "proposed-descent", WATCHDOG_MS)
    served = wait_event(plant, "a command from the restarted service", lambda e: e["event"] == "command", restarted, 60)
    MEASURED["restart_to_first_command_s"] = served["t"] - restarted

    # 3. The router restarts: the service and the plant reconnect by themselves.
    router = procs.all[0]
    procs.stop(router, signal.SIGKILL)
    down = time.monotonic()
    time.sleep(0.5)
    back = time.monotonic()
    start_router(h, procs, release_bin, tmp_path, 1)
    again = wait_event(plant, "a command after the router restart", lambda e: e["event"] == "command", back, 60)
    MEASURED["router_restart_to_command_s"] = again["t"] - back
    MEASURED["router_down_s"] = back - down
    assert service.poll() is None, "the service kept running through the router's restart"

    # 4. The service's host drops off the network (no FIN, no RST): the router lets the session go
    # after Zenoh's lease (10 s by default), and the tokens go with it; it reconnects when back.
    cut = time.monotonic()
    h.link("s", False)
    expired = wait_event(obs, "the node token expired", lambda e: e["event"] == "ros2_token" and "DELETE" in e["kind"] and "/NN/" in e["key"], cut, 30)
    MEASURED["service_link_down_to_token_gone_s"] = expired["t"] - cut
    assert 5.0 < expired["t"] - cut < 20.0, "the lease (10 s), not at once: nothing told the router"
    h.link("s", True)
    healed = time.monotonic()
    wait_event(obs, "the node token back", lambda e: e["event"] == "ros2_token" and "PUT" in e["kind"] and "/NN/" in e["key"], healed, 30)
    served = wait_event(plant, "commands after the service's link came back", lambda e: e["event"] == "command", healed, 30)
    MEASURED["service_link_up_to_command_s"] = served["t"] - healed
