"""Finding and calling the project's programs (`brace`, `brace-service`): from `--brace-bin DIR`
when given, else from PATH. Every call has a timeout and its failure names the command."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any


class BinaryError(RuntimeError):
    """A program that is missing or failed."""


def find(program: str, brace_bin: Path | None) -> Path:
    if brace_bin is not None:
        path = Path(brace_bin) / program
        if not path.is_file():
            raise BinaryError(f"{program} not found in --brace-bin {brace_bin} (build it with `cargo build --release --workspace`)")
        return path
    found = shutil.which(program)
    if found is None:
        raise BinaryError(f"{program} is not on PATH; pass --brace-bin DIR (the folder with the release binaries, e.g. target/release)")
    return Path(found)


def stop(process: subprocess.Popen[bytes], timeout: float = 5.0) -> None:
    """Stops a process this program started, by its PID: SIGTERM, then SIGKILL after `timeout`."""
    import signal

    if process.poll() is None:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(timeout=timeout)


def run(args: list[str], timeout: float = 120.0) -> str:
    """Runs a program, returns its stdout; a non-zero exit or a timeout is a BinaryError with its stderr."""
    try:
        done = subprocess.run(args, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise BinaryError(f"`{' '.join(args)}` did not finish within {timeout:.0f} s") from None
    except OSError as e:
        raise BinaryError(f"cannot run `{args[0]}`: {e}") from None
    if done.returncode != 0:
        raise BinaryError(f"`{' '.join(args)}` failed (exit {done.returncode}): {done.stderr.strip()}")
    return done.stdout


def inspect_states(brace: Path, robot: Path, base: str, tip: str, states: list[dict[str, list[float]]], work: Path) -> list[dict[str, Any]]:
    """`brace inspect --json --states FILE` for a list of `{q, qd}`: one dict per state with
    `fk`, `jacobian`, `mass_matrix`, `coriolis`, `gravity`."""
    return _inspect(brace, ["--robot", str(robot), "--base", base, "--tip", tip], f"states-{tip}.json", states, work)


def inspect_scenario_states(brace: Path, scenario: Path, states: list[dict[str, list[float]]], work: Path) -> list[dict[str, Any]]:
    """`brace inspect --scenario FILE --json --states FILE`: the same for the scenario's controller
    model (its robot, base and task frame as the tip, with the `[actuators]` applied: the mass
    matrix holds the armature)."""
    return _inspect(brace, ["--scenario", str(scenario)], "states-scenario.json", states, work)


def _inspect(brace: Path, model: list[str], name: str, states: list[dict[str, list[float]]], work: Path) -> list[dict[str, Any]]:
    work.mkdir(parents=True, exist_ok=True)
    file = work / name
    file.write_text(json.dumps(states))
    out = run([str(brace), "inspect", *model, "--states", str(file), "--json"])
    try:
        result = json.loads(out)
    except json.JSONDecodeError as e:
        raise BinaryError(f"brace inspect printed no JSON list: {e}") from None
    if not isinstance(result, list) or len(result) != len(states):
        raise BinaryError(f"brace inspect returned {len(result) if isinstance(result, list) else 'no list'} states, expected {len(states)}")
    return result
