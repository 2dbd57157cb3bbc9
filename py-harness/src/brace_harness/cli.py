"""`python -m brace_harness`: the controller (FMU, Zenoh service or ROS 2 node) on a MuJoCo or exudyn plant.

    run SCENARIO --via fmu|fmu3|zenoh|ros2 --plant mujoco|mujoco-real|exudyn --method M --out DIR
    compare SCENARIO --out DIR [--methods a,b] [--runs fmu:mujoco,fmu:exudyn,zenoh:mujoco,ros2:mujoco]

`--via ros2`: `brace-service --protocol ros2` behind a Zenoh router (--start-service starts both;
--connect names a running router), lock-step over ROS messages (pub/sub): `--mode` may only be
lockstep-pubsub, its default for ros2. Its commands carry only the torques, so its timeseries has
t, q.*, qd.*, tau.* and the summary's figures that need another output are null (`unavailable`
in summary.json says which).

Plants: `mujoco` (the built-in plant's scheme, MuJoCo's Euler), `exudyn` (generalized-alpha) and
`mujoco-real` (the Sawyer as MuJoCo Menagerie models it: implicitfast, mechanical stops at the
joint limits, its head on right_l0); each with the scenario's `[actuators]` and `[plant]`.

`run` writes what `brace simulate` writes (timeseries.csv, summary.json, plots) plus run.json;
`compare` runs the built-in simulation (`brace simulate`) and every coupling x plant per method,
prints one table and writes comparison.json and overlaid plots per method.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from .binaries import BinaryError, find, run as run_program
from .coupling import RunResult, run_coupled, write_run
from .plants.base import PlantError
from .plants.factory import KINDS, make_plant
from .plots import all_plots
from .results import format_table, read_timeseries, write_json
from .robot import PhysicalRobot, RobotError
from .scenario import Scenario, ScenarioError
from .shells.base import Shell, ShellError

METHODS = ("mke", "mke-damped", "proposed", "proposed-descent")
VIAS = ("fmu", "fmu3", "zenoh", "ros2")
#: `--mode` left out: the Zenoh coupling's `step` queries; ros2 has only lock-step over pub/sub.
ZENOH_MODE = "lockstep"
ROS2_MODE = "lockstep-pubsub"


def coupling_option_error(args: argparse.Namespace, vias: list[str]) -> str | None:
    """What is wrong with the Zenoh/ROS 2 options for these couplings (None when nothing): a
    `--mode` the coupling does not have, a Zenoh-only option given to ros2."""
    if "ros2" in vias:
        if args.mode not in (None, ROS2_MODE):
            return (f"--mode {args.mode}: --via ros2 couples in lock-step over pub/sub only "
                    "(--mode lockstep-pubsub, its default; leave --mode out)")
        for option, value in (("--key-prefix", args.key_prefix), ("--zenoh-config", args.zenoh_config)):
            if value is not None:
                return f"{option}: not an option of --via ros2 (the ROS 2 node's keys are rmw_zenoh's; the sessions use the router's endpoint)"
    return None


def pack_fmu(brace_bin: Path | None, scenario: Path, out: Path, method: str = "proposed", fmi_version: int = 2) -> Path:
    """`brace fmu SCENARIO --output FILE --method M --fmi-version V`: the FMU of the scenario,
    packed into the output folder (the FMU library is found next to `brace`)."""
    brace = find("brace", brace_bin)
    out.parent.mkdir(parents=True, exist_ok=True)
    run_program([str(brace), "fmu", str(scenario), "--output", str(out), "--method", method, "--fmi-version", str(fmi_version)], timeout=300)
    if not out.is_file():
        raise BinaryError(f"`brace fmu` wrote no {out}")
    return out


def open_shell(args: argparse.Namespace, via: str, scenario: Scenario, robot: PhysicalRobot, method: str, out: Path, stack: ExitStack) -> Shell:
    duration = scenario.timing.duration if args.duration is None else min(args.duration, scenario.timing.duration)
    if via == "fmu":
        from .shells.fmu import FmuShell

        fmu = Path(args.fmu) if args.fmu else pack_fmu(args.brace_bin, scenario.file, out / f"{scenario.name}.fmu", method)
        return stack.enter_context(FmuShell(fmu, robot, method, scenario.timing.control_rate, duration))
    if via == "fmu3":
        from .shells.fmu3 import Fmu3Shell

        fmu3 = Path(args.fmu3) if getattr(args, "fmu3", None) else pack_fmu(args.brace_bin, scenario.file, out / f"{scenario.name}-fmi3.fmu", method, 3)
        return stack.enter_context(Fmu3Shell(fmu3, robot, method, scenario.timing.control_rate, duration))
    if via == "ros2":
        from .shells.ros2 import Ros2Shell

        # --connect is the router's endpoint; --start-service starts a router and the ROS 2 service.
        return stack.enter_context(
            Ros2Shell.open(scenario, robot, method, connect=args.connect, start_service=args.start_service, brace_bin=args.brace_bin,
                           timeout=args.timeout, work=out)
        )
    from .shells.zenoh_service import ZenohShell

    return stack.enter_context(
        ZenohShell.open(
            scenario=scenario,
            robot=robot,
            method=method,
            connect=args.connect,
            start_service=args.start_service,
            brace_bin=args.brace_bin,
            mode=args.mode or ZENOH_MODE,
            timeout=args.timeout,
            work=out,
            key_prefix=args.key_prefix,
            zenoh_config=args.zenoh_config,
        )
    )


def one_run(args: argparse.Namespace, scenario: Scenario, via: str, plant_kind: str, method: str, out: Path, work: Path) -> RunResult:
    brace = find("brace", args.brace_bin)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    with ExitStack() as stack:
        # The shell first (a missing FMU or service is the quicker error), then the checked plant.
        shell = open_shell(args, via, scenario, robot, method, out, stack)
        plant, report = make_plant(plant_kind, scenario, brace, work, states=args.check_states)
        print(report, file=sys.stderr)
        return run_coupled(scenario, plant, shell, method, duration=args.duration, check=report)


def cmd_run(args: argparse.Namespace) -> None:
    scenario = Scenario.load(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="brace-harness-") as work:
        result = one_run(args, scenario, args.via, args.plant, args.method, out, Path(work))
    write_run(out, scenario, result, plots=not args.no_plots)
    label = f"{args.method} ({args.via} x {args.plant})"
    print(format_table(f"scenario {scenario.name}: {scenario.description}", [(label, result.summary)], None))
    i = result.info
    print(f"wall {i['wall_time_s']:.2f} s for {i['simulated_s']:.2f} s simulated: plant {i['plant_time_s']:.2f} s, shell {i['shell_time_s']:.2f} s, glue {i['glue_time_s']:.2f} s")
    print(f"wrote {out}")


def builtin(args: argparse.Namespace, scenario: Scenario, method: str, out: Path) -> dict[str, Any]:
    """`brace simulate` (the built-in plant) for one method; its summary."""
    brace = find("brace", args.brace_bin)
    run_program([str(brace), "simulate", str(scenario.file), "--method", method, "--out", str(out), "--no-plots"], timeout=600)
    return json.loads((out / "summary.json").read_text())


def cmd_compare(args: argparse.Namespace) -> None:
    scenario = Scenario.load(args.scenario)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    methods = list(dict.fromkeys(args.methods.split(","))) if args.methods else ["mke-damped", "proposed"]
    for m in methods:
        if m not in METHODS:
            raise ScenarioError(f"--methods: unknown method '{m}' (expected {', '.join(METHODS)})")
    runs = []
    for item in args.runs.split(","):
        via, _, plant = item.partition(":")
        if via not in VIAS or plant not in KINDS:
            raise ScenarioError(f"--runs: '{item}' is not COUPLING:PLANT with COUPLING in {VIAS} and PLANT in {KINDS}")
        runs.append((via, plant))
    if args.duration is not None and args.duration < scenario.timing.duration:
        raise ScenarioError("compare runs whole scenarios (the built-in run has no --duration); leave --duration out")
    comparison: dict[str, dict[str, Any]] = {}
    rows: list[tuple[str, dict[str, Any]]] = []
    failures: list[str] = []
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    with tempfile.TemporaryDirectory(prefix="brace-harness-") as work:
        if args.via_fmu_once and any(v == "fmu" for v, _ in runs) and not args.fmu:
            args.fmu = str(pack_fmu(args.brace_bin, scenario.file, out / f"{scenario.name}.fmu"))
        if args.via_fmu_once and any(v == "fmu3" for v, _ in runs) and not getattr(args, "fmu3", None):
            args.fmu3 = str(pack_fmu(args.brace_bin, scenario.file, out / f"{scenario.name}-fmi3.fmu", fmi_version=3))
        for method in methods:
            series = []
            base_dir = out / method / "builtin"
            summary = builtin(args, scenario, method, base_dir)
            comparison.setdefault(method, {})["builtin"] = summary
            rows.append((f"{method} built-in", summary))
            series.append(("built-in", read_timeseries(base_dir / "timeseries.csv")))
            for via, plant in runs:
                label = f"{via}:{plant}"
                run_dir = out / method / f"{via}-{plant}"
                try:
                    result = one_run(args, scenario, via, plant, method, run_dir, Path(work))
                except (ShellError, PlantError, BinaryError) as e:
                    failures.append(f"{method} {label}: {e}")
                    continue
                write_run(run_dir, scenario, result, plots=False)
                comparison[method][label] = result.summary
                rows.append((f"{method} {label}", result.summary))
                series.append((label, read_timeseries(run_dir / "timeseries.csv")))
            if not args.no_plots:
                all_plots(out / method, f"{scenario.name} {method}", robot, series)
    write_json(out / "comparison.json", comparison)
    baseline = comparison.get("mke-damped", {}).get("builtin", {}).get("mean_sum_abs_tau")
    print(format_table(f"scenario {scenario.name}: {scenario.description}", rows, baseline))
    print()
    print(pivot_table(comparison, [f"{v}:{p}" for v, p in runs]))
    print(f"wrote {out}")
    if failures:
        raise ShellError(f"{len(failures)} run(s) failed (the others were written):\n  " + "\n  ".join(failures))


LABELS = {"builtin": "built-in", "fmu:mujoco": "MuJoCo via FMU", "zenoh:mujoco": "MuJoCo via Zenoh", "fmu:exudyn": "exudyn via FMU", "zenoh:exudyn": "exudyn via Zenoh",
          "fmu:mujoco-real": "MuJoCo real via FMU", "zenoh:mujoco-real": "MuJoCo real via Zenoh",
          "fmu3:mujoco": "MuJoCo via FMU 3.0", "fmu3:mujoco-real": "MuJoCo real via FMU 3.0", "fmu3:exudyn": "exudyn via FMU 3.0",
          "ros2:mujoco": "MuJoCo via ROS 2", "ros2:mujoco-real": "MuJoCo real via ROS 2", "ros2:exudyn": "exudyn via ROS 2"}


def pivot_table(comparison: dict[str, dict[str, Any]], runs: list[str]) -> str:
    """mean sum|tau| per method (rows) and plant/coupling (columns), with the ratio to the built-in run."""
    columns = ["builtin", *runs]
    width = 24
    lines = ["mean sum|tau| (N m), ratio to the built-in run in brackets", f"{'method':<18}" + "".join(f"{LABELS.get(c, c):>{width}}" for c in columns)]
    for method, by_run in comparison.items():
        base = by_run.get("builtin", {}).get("mean_sum_abs_tau")
        cells = []
        for c in columns:
            v = by_run.get(c, {}).get("mean_sum_abs_tau")
            if v is None:
                cells.append(f"{'failed':>{width}}")
            elif c == "builtin" or not base:
                cells.append(f"{v:>{width}.3f}")
            else:
                cells.append(f"{f'{v:.3f} ({v / base:.4f})':>{width}}")
        lines.append(f"{method:<18}" + "".join(cells))
    return "\n".join(lines)


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m brace_harness", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)

    def common(q: argparse.ArgumentParser) -> None:
        q.add_argument("scenario", help="scenario file (TOML), e.g. robots/scenarios/blasting-b.toml")
        q.add_argument("--out", required=True, help="output folder (created)")
        q.add_argument("--fmu", help="FMU file (default: pack one with `brace fmu` into the output folder)")
        q.add_argument("--fmu3", help="FMI 3.0 FMU file for --via fmu3 (default: pack one with `brace fmu --fmi-version 3`)")
        q.add_argument("--connect", help="endpoint of a running brace-service, e.g. tcp/127.0.0.1:7447 (--via ros2: of the Zenoh router the ROS 2 service is behind)")
        q.add_argument("--start-service", action="store_true",
                       help="start brace-service for the run and stop it afterwards (--via ros2: a Zenoh router and brace-service --protocol ros2)")
        q.add_argument("--key-prefix", help="the service's key prefix (default brace/<scenario name>, what --start-service uses; not for --via ros2)")
        q.add_argument("--brace-bin", type=Path, help="folder with brace and brace-service (default: PATH)")
        q.add_argument("--zenoh-config", help="json5 Zenoh settings for both sessions (with --start-service the service gets it too; with --connect start the service with the same file); "
                       "'default' for Zenoh's defaults; default: the low-latency preset zenoh-lowlatency.json5 with --start-service, Zenoh's defaults with --connect; "
                       "not for --via ros2")
        q.add_argument("--mode", choices=("lockstep", "lockstep-pubsub", "free"), default=None,
                       help="Zenoh coupling: lock-step `step` queries (the default), lock-step over state/command pub/sub, or free-running against the wall clock; "
                       "--via ros2: lockstep-pubsub only (its default)")
        q.add_argument("--timeout", type=float, default=10.0, help="seconds to wait for the service (default 10)")
        q.add_argument("--duration", type=float, help="simulate only the first S seconds")
        q.add_argument("--check-states", type=int, default=20, help="random states of the plant check against brace inspect (default 20)")
        q.add_argument("--no-plots", action="store_true", help="skip the PNG plots")

    r = sub.add_parser("run", help="one coupled run")
    common(r)
    r.add_argument("--via", choices=VIAS, required=True, help="the controller's shell: FMI 2.0 FMU, FMI 3.0 FMU, Zenoh service, ROS 2 node (rmw_zenoh)")
    r.add_argument("--plant", choices=KINDS, required=True)
    r.add_argument("--method", choices=METHODS, required=True)
    c = sub.add_parser("compare", help="built-in and coupled runs side by side")
    common(c)
    c.add_argument("--methods", help="comma-separated methods (default mke-damped,proposed)")
    c.add_argument("--runs", default="fmu:mujoco,fmu:exudyn,zenoh:mujoco",
                   help=f"comma-separated COUPLING:PLANT, COUPLING one of {', '.join(VIAS)} (default fmu:mujoco,fmu:exudyn,zenoh:mujoco)")
    c.set_defaults(via_fmu_once=True)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.check_states < 1 or args.check_states > 10000:
        print("error: --check-states: expected 1 to 10000", file=sys.stderr)
        return 2
    if args.duration is not None and not args.duration > 0:
        print("error: --duration: expected a positive number of seconds", file=sys.stderr)
        return 2
    vias = [args.via] if args.command == "run" else [item.partition(":")[0] for item in args.runs.split(",")]
    problem = coupling_option_error(args, vias)
    if problem is not None:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    try:
        if args.command == "run":
            cmd_run(args)
        else:
            cmd_compare(args)
    except (ShellError, PlantError, BinaryError, ScenarioError, RobotError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    return 0
