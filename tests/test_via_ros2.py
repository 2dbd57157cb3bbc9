"""`python -m brace_harness run ... --via ros2`: the harness's command line through the ROS 2 node
(`brace-service --protocol ros2` behind a Zenoh router, both started by `--start-service` and
stopped by their PIDs). Its commands carry only the torques (`OutputLayout.torques_only`): the
run's files are written end to end, the figures that need another output are null (never NaN),
and the recorded torques are those of `--via zenoh --mode lockstep` and of `brace simulate`.
Bad option combinations are refused by name before anything starts. No timing assertions."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from brace_harness.results import SAFETY_KEYS, read_timeseries
from test_couplings import builtin, shortened

SCENARIO, SECONDS, METHOD = "blasting-b", 1.5, "proposed"
#: The summary's figures a torques-only shell cannot give.
NULL_FIGURES = ("max_position_error_m", "max_orientation_error_rad", "max_null_space_velocity", *SAFETY_KEYS)


def harness(repo: Path, release_bin: Path, *args: str, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "brace_harness", *args, "--brace-bin", str(release_bin), "--check-states", "3"],
                          cwd=repo, capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


def strict_json(path: Path) -> Any:
    """The file's JSON; NaN or Infinity in it is an error."""
    def refuse(name: str) -> None:
        raise AssertionError(f"{path.name}: {name} in it")

    return json.loads(path.read_text(), parse_constant=refuse)


def command_lines() -> list[str]:
    """Every running process's command line (space-joined)."""
    lines = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit():
            try:
                raw = (proc / "cmdline").read_bytes()
            except OSError:
                continue
            if raw:
                lines.append(raw.replace(b"\0", b" ").decode(errors="replace"))
    return lines


def assert_nothing_left(*marks: str) -> None:
    left = [c for c in command_lines() if any(m in c for m in marks) and ("brace-service" in c or "router" in c)]
    assert not left, f"processes left running: {left}"


@pytest.fixture(scope="module")
def runs(repo: Path, release_bin: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """The shortened scenario run three ways: --via ros2, --via zenoh --mode lockstep, brace simulate."""
    tmp = tmp_path_factory.mktemp("via-ros2")
    path = shortened(repo, tmp, SCENARIO, SECONDS)
    common = ["run", str(path), "--start-service", "--plant", "mujoco", "--method", METHOD]
    ros2 = harness(repo, release_bin, *common, "--via", "ros2", "--out", str(tmp / "ros2"))
    assert ros2.returncode == 0, ros2.stderr
    router = strict_json(tmp / "ros2" / "run.json")["ros2_router"]
    assert_nothing_left(str(tmp), f"--listen {router}")
    zenoh = harness(repo, release_bin, *common, "--via", "zenoh", "--mode", "lockstep", "--no-plots", "--out", str(tmp / "zenoh"))
    assert zenoh.returncode == 0, zenoh.stderr
    assert_nothing_left(str(tmp), f"--listen {router}")
    ref_summary, ref_series = builtin(release_bin, path, METHOD, tmp / "builtin")
    return {"tmp": tmp, "ros2": tmp / "ros2", "zenoh": tmp / "zenoh", "stdout": ros2.stdout, "ref_summary": ref_summary, "ref_series": ref_series}


def test_ros2_run_writes_a_torques_only_run(runs: dict[str, Any]) -> None:
    out: Path = runs["ros2"]
    info = strict_json(out / "run.json")
    assert info["coupling"] == "ros2" and info["plant"] == "mujoco" and info["method"] == METHOD
    assert info["foreign_commands"] == 0
    summary = strict_json(out / "summary.json")
    ref = runs["ref_summary"]
    assert set(summary) >= set(ref), f"summary keys missing: {set(ref) - set(summary)}"
    assert summary["steps"] == ref["steps"] == round(SECONDS * 1000)
    for key in NULL_FIGURES:
        assert summary[key] is None, key
        assert key in summary["unavailable"], key
    # blasting-b's virtual joints: their limit verdicts need an output the ROS command lacks.
    assert "joint_limit_violations" in summary["unavailable"]
    for key in ("mean_sum_abs_tau", "integral_sum_abs_tau", "initial_sum_abs_tau", "final_sum_abs_tau", "max_torque_rate"):
        assert isinstance(summary[key], float) and math.isfinite(summary[key]), key
        # sum|tau| from the torques is the controller's own sum_abs_tau output (brace simulate's).
        assert abs(summary[key] - ref[key]) <= 1e-9 * max(1.0, abs(ref[key])), (key, summary[key], ref[key])
    assert summary["peak_abs_tau"] == pytest.approx(ref["peak_abs_tau"], rel=1e-9, abs=1e-9)
    assert [v["joint"] for v in summary["torque_limit_violations"]] == [v["joint"] for v in ref["torque_limit_violations"]]
    series = read_timeseries(out / "timeseries.csv")
    joints = [c[len("tau."):] for c in series if c.startswith("tau.")]
    assert joints, "tau columns"
    assert list(series) == ["t", *(f"q.{j}" for j in joints), *(f"qd.{j}" for j in joints), *(f"tau.{j}" for j in joints)]
    assert all(np.all(np.isfinite(v)) for v in series.values())
    for plot in ("sum_abs_tau.png", "joint_torques.png", "joint_angles.png"):
        assert (out / plot).stat().st_size > 0, plot
    assert f"{METHOD} (ros2 x mujoco)" in runs["stdout"]


def test_ros2_torques_equal_zenoh_lockstep_and_brace_simulate(runs: dict[str, Any]) -> None:
    ros2 = read_timeseries(runs["ros2"] / "timeseries.csv")
    zenoh = read_timeseries(runs["zenoh"] / "timeseries.csv")
    ref = runs["ref_series"]
    assert np.array_equal(ros2["t"], zenoh["t"]) and np.array_equal(ros2["t"], ref["t"])
    taus = [c for c in ros2 if c.startswith("tau.")]
    for other, what in ((zenoh, "--via zenoh --mode lockstep"), (ref, "brace simulate")):
        for c in taus + [c for c in ros2 if c.startswith(("q.", "qd."))]:
            worst = float(np.max(np.abs(ros2[c] - other[c])))
            assert worst <= 1e-9, f"{c}: ros2 differs from {what} by {worst:.3e}"
    assert max(float(np.max(np.abs(ros2[c]))) for c in taus) > 1.0, "the torques are not all near zero"


@pytest.mark.parametrize("extra,named", [
    (["--mode", "free"], "--mode free"),
    (["--mode", "lockstep"], "--mode lockstep"),
    (["--key-prefix", "brace/other"], "--key-prefix"),
    (["--zenoh-config", "default"], "--zenoh-config"),
])
def test_options_ros2_does_not_take_are_refused_by_name(repo: Path, release_bin: Path, tmp_path: Path, extra: list[str], named: str) -> None:
    path = shortened(repo, tmp_path, SCENARIO, 0.1)
    done = harness(repo, release_bin, "run", str(path), "--via", "ros2", "--start-service", "--plant", "mujoco", "--method", METHOD,
                   "--out", str(tmp_path / "o"), *extra, timeout=60)
    assert done.returncode != 0
    assert f"error: {named}" in done.stderr and "--via ros2" in done.stderr, done.stderr
    assert not (tmp_path / "o").exists(), "refused before anything ran"
    done = harness(repo, release_bin, "compare", str(path), "--runs", "zenoh:mujoco,ros2:mujoco", "--start-service",
                   "--out", str(tmp_path / "c"), *extra, timeout=60)
    assert done.returncode != 0 and f"error: {named}" in done.stderr, done.stderr
    assert not (tmp_path / "c").exists()
    assert_nothing_left(str(tmp_path))


def test_compare_with_a_ros2_run(repo: Path, release_bin: Path, tmp_path: Path) -> None:
    """`compare --runs zenoh:mujoco,ros2:mujoco`: the table (null figures as '-'), the pivot's
    'MuJoCo via ROS 2' column, comparison.json without NaN and the overlaid plots (the ROS 2 run
    has no sum_abs_tau or q_virtual columns)."""
    path = shortened(repo, tmp_path, SCENARIO, SECONDS)
    out = tmp_path / "c"
    done = harness(repo, release_bin, "compare", str(path), "--methods", METHOD, "--runs", "zenoh:mujoco,ros2:mujoco", "--start-service", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "MuJoCo via ROS 2" in done.stdout and "MuJoCo via Zenoh" in done.stdout, done.stdout
    assert "none (physical)" in done.stdout, done.stdout
    comparison = strict_json(out / "comparison.json")
    runs = comparison[METHOD]
    assert set(runs) == {"builtin", "zenoh:mujoco", "ros2:mujoco"}
    assert runs["ros2:mujoco"]["max_position_error_m"] is None and runs["zenoh:mujoco"]["max_position_error_m"] is not None
    base = runs["builtin"]["mean_sum_abs_tau"]
    assert abs(runs["ros2:mujoco"]["mean_sum_abs_tau"] - base) <= 1e-9 * base
    for plot in ("sum_abs_tau.png", "joint_torques.png", "joint_angles.png"):
        assert (out / METHOD / plot).stat().st_size > 0, plot
    router = strict_json(out / METHOD / "ros2-mujoco" / "run.json")["ros2_router"]
    assert_nothing_left(str(tmp_path), f"--listen {router}")
