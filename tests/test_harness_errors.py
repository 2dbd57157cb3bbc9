"""The harness command line refuses what it cannot use with a clear message and a non-zero exit,
within its timeout, leaving nothing running: a missing or corrupt FMU, an absent service."""

from __future__ import annotations

import subprocess
import sys
import time
import zipfile
from pathlib import Path

from conftest import free_port

HEAVY = "robots/scenarios/heavy-lift.toml"


def harness(repo: Path, release_bin: Path, *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "brace_harness", *args, "--brace-bin", str(release_bin), "--check-states", "2", "--no-plots"],
        cwd=repo, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL,
    )


def test_a_bad_actuator_section_is_refused_naming_the_field(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """The plants model `[actuators]` and `[plant]`; a fact they cannot use is refused before any
    work, with the field named."""
    text = (repo / "robots" / "scenarios" / "heavy-lift-real.toml").read_text()
    text = text.replace('robot = "../sawyer.urdf"', f'robot = "{repo / "robots" / "sawyer.urdf"}"')
    old = "[actuators.right_j4]\narmature = 1.0"
    assert old in text
    scenario = tmp_path / "bad.toml"
    scenario.write_text(text.replace(old, "[actuators.right_j4]\narmature = -1.0"))
    done = harness(repo, release_bin, "run", str(scenario), "--via", "fmu", "--plant", "mujoco-real", "--method", "proposed", "--out", str(tmp_path / "o"))
    assert done.returncode == 1, done.stderr
    assert "field `actuators.right_j4.armature`: expected a finite number >= 0, got -1.0" in done.stderr, done.stderr
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_missing_fmu(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    done = harness(repo, release_bin, "run", HEAVY, "--via", "fmu", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--fmu", str(tmp_path / "none.fmu"))
    assert done.returncode == 1
    assert f"error: FMU file {tmp_path / 'none.fmu'} does not exist" in done.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_corrupt_fmus(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    junk = tmp_path / "junk.fmu"
    junk.write_bytes(b"not a zip at all")
    done = harness(repo, release_bin, "run", HEAVY, "--via", "fmu", "--plant", "exudyn", "--method", "proposed", "--out", str(tmp_path / "o"), "--fmu", str(junk))
    assert done.returncode == 1 and "is not an FMU (not a zip archive)" in done.stderr
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "no model description")
    done = harness(repo, release_bin, "run", HEAVY, "--via", "fmu", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--fmu", str(empty))
    assert done.returncode == 1 and "cannot read modelDescription.xml" in done.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_absent_service_is_an_error_within_the_timeout(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    port = free_port()
    started = time.monotonic()
    done = harness(repo, release_bin, "run", HEAVY, "--via", "zenoh", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--connect", f"tcp/127.0.0.1:{port}", "--timeout", "2")
    elapsed = time.monotonic() - started
    assert done.returncode == 1
    assert f"error: no Zenoh service at tcp/127.0.0.1:{port} within 2 s" in done.stderr
    assert elapsed < 30


def test_zenoh_config_file_is_checked(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    missing = tmp_path / "none.json5"
    done = harness(repo, release_bin, "run", HEAVY, "--via", "zenoh", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--start-service", "--zenoh-config", str(missing))
    assert done.returncode == 1 and f"--zenoh-config {missing}: no such file" in done.stderr, done.stderr
    bad = tmp_path / "bad.json5"
    bad.write_text("{ transport: { unicast: { lowlatency: 3 } } }")
    done = harness(repo, release_bin, "run", HEAVY, "--via", "zenoh", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--connect", f"tcp/127.0.0.1:{free_port()}", "--zenoh-config", str(bad), "--timeout", "2")
    assert done.returncode == 1 and f"--zenoh-config {bad}:" in done.stderr, done.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_zenoh_needs_an_endpoint_on_loopback(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    done = harness(repo, release_bin, "run", HEAVY, "--via", "zenoh", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"))
    assert done.returncode == 1 and "needs --connect ENDPOINT" in done.stderr
    done = harness(repo, release_bin, "run", HEAVY, "--via", "zenoh", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"), "--connect", "tcp/10.1.2.3:7447")
    assert done.returncode == 1 and "expected tcp/127.0.0.1:PORT" in done.stderr


def test_a_run_that_blows_up_is_a_clear_error_and_stops_the_service(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """Gains far beyond what a 100 Hz loop can hold: the service refuses the scenario when it loads
    it (the sampled task loop would diverge), the harness passes that on, exits 1, writes no summary
    and leaves no service running."""
    text = (repo / HEAVY).read_text()
    for old, new in (('robot = "../sawyer.urdf"', f'robot = "{repo / "robots" / "sawyer.urdf"}"'),
                     ("control_rate = 1000.0", "control_rate = 100.0"), ("plant_rate = 2000.0", "plant_rate = 100.0"),
                     ("record_rate = 100.0", "record_rate = 10.0"),
                     ("kp = [400.0, 400.0, 400.0, 400.0, 400.0, 400.0]", "kp = [1e6, 1e6, 1e6, 1e6, 1e6, 1e6]"),
                     ("kd = [40.0, 40.0, 40.0, 40.0, 40.0, 40.0]", "kd = [1e4, 1e4, 1e4, 1e4, 1e4, 1e4]")):
        assert old in text
        text = text.replace(old, new)
    scenario = tmp_path / "unstable.toml"
    scenario.write_text(text)
    done = harness(repo, release_bin, "run", str(scenario), "--via", "zenoh", "--start-service", "--plant", "mujoco", "--method", "proposed", "--out", str(tmp_path / "o"))
    assert done.returncode == 1
    assert "brace-service exited with status 1 before answering" in done.stderr, done.stderr
    assert "control_rate above 5000" in done.stderr, done.stderr
    assert not (tmp_path / "o" / "summary.json").exists()
    left = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout
    assert str(scenario) not in left, "the brace-service the harness started is stopped"
