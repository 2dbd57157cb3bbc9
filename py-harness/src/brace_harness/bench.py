"""`python -m brace_harness.bench`: wall time per simulated second of each coupling x plant at the
scenario's control rate (1 kHz in our scenarios), split into the time inside the plant (MuJoCo
or exudyn calls), inside the shell (FMI calls, Zenoh round trips) and the rest (Python glue:
the loop, recording); and the free-running Zenoh coupling over a wall-clock span: missed periods
(each held an older command), latency percentiles and where a period's time goes, hop by hop
(pacing error, put call, state -> command round trip and the service's share of it, the loop's
wake-up, plant and glue). All figures of one invocation come from the same run on the same machine.

    python -m brace_harness.bench robots/scenarios/blasting-b.toml --brace-bin target/release \\
        [--seconds 5] [--free-seconds 60] [--method proposed] [--zenoh-config FILE|default] [--json out.json]

Zenoh lock-step runs twice: through `step` queries (the default coupling) and over the
`state`/`command` pub/sub (`--mode lockstep-pubsub`). The Zenoh runs use the low-latency session preset (zenoh-lowlatency.json5, both sides) unless
--zenoh-config says otherwise; their shell time is split into the round trip (Zenoh both ways and
the service's controller step) and the Python encoding and decoding of the payloads.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from .binaries import BinaryError, find
from .cli import pack_fmu
from .coupling import run_coupled
from .plants.base import PlantError
from .plants.factory import make_plant
from .robot import PhysicalRobot
from .scenario import Scenario
from .shells.base import ShellError


def bench(args: argparse.Namespace) -> dict[str, Any]:
    scenario = Scenario.load(args.scenario)
    brace = find("brace", args.brace_bin)
    robot = PhysicalRobot.from_urdf(scenario.robot, scenario.base, scenario.task_frame)
    results: dict[str, Any] = {"scenario": scenario.name, "method": args.method, "control_rate_hz": scenario.timing.control_rate, "runs": {}}
    with tempfile.TemporaryDirectory(prefix="brace-bench-") as tmp:
        work = Path(tmp)
        fmu = pack_fmu(args.brace_bin, scenario.file, work / "bench.fmu")
        plants = {kind: make_plant(kind, scenario, brace, work, states=5)[0] for kind in ("mujoco", "exudyn")}
        combos = [] if args.only_free else [("fmu", "mujoco"), ("fmu", "exudyn"), ("lockstep", "mujoco"), ("lockstep", "exudyn"),
                                             ("lockstep-pubsub", "mujoco"), ("lockstep-pubsub", "exudyn")]
        for via, kind in combos:
            with ExitStack() as stack:
                if via == "fmu":
                    from .shells.fmu import FmuShell

                    shell = stack.enter_context(FmuShell(fmu, robot, args.method, scenario.timing.control_rate, args.seconds))
                else:
                    from .shells.zenoh_service import ZenohShell

                    shell = stack.enter_context(ZenohShell.open(scenario, robot, args.method, None, True, args.brace_bin, via, 10.0, work, zenoh_config=args.zenoh_config))
                r = run_coupled(scenario, plants[kind], shell, args.method, duration=args.seconds)
            i = r.info
            s = i["simulated_s"]
            row = {k: i[f"{k}_time_s"] / s for k in ("wall", "plant", "shell", "glue")}
            row["real_time_factor"] = 1.0 / row["wall"]
            split = ""
            if via != "fmu":
                # The shell's time: encoding and decoding in Python, the rest the round trip.
                row["codec"] = i["codec_time_s"] / s
                row["round_trip"] = row["shell"] - row["codec"]
                row["zenoh_config"] = i["zenoh_config"]
                split = f" (round trip {row['round_trip']:.3f}, encode+decode {row['codec']:.3f})"
            results["runs"][f"zenoh-{via}:{kind}" if via != "fmu" else f"{via}:{kind}"] = row
            label = {"fmu": "fmu", "lockstep": "zenoh lock-step", "lockstep-pubsub": "zenoh lock-step pub/sub"}[via]
            print(f"{label:<23} x {kind:<7} wall {row['wall']:.3f} s per simulated s "
                  f"({row['real_time_factor']:.1f}x real time): plant {row['plant']:.3f}, shell {row['shell']:.3f}{split}, glue {row['glue']:.3f}", flush=True)
        if args.free_seconds > 0:
            from .shells.zenoh_service import ZenohShell

            with ZenohShell.open(scenario, robot, args.method, None, True, args.brace_bin, "free", 10.0, work, zenoh_config=args.zenoh_config) as shell:
                r = run_coupled(scenario, plants["mujoco"], shell, args.method, duration=args.free_seconds, extend=True)
            i = r.info
            results["free_running"] = {k: i[k] for k in ("simulated_s", "wall_time_s", "periods", "missed_periods", "missed_fraction", "held_commands", "late_commands",
                                                         "schedule_slips", "latency_ms", "hops_us", "zenoh_config")}
            lat = i["latency_ms"]
            slips = i["schedule_slips"]
            print(f"zenoh free-running x mujoco over {i['simulated_s']:.0f} s: {i['missed_periods']} of {i['periods']} periods missed (each held an older command, marked), "
                  f"{i['late_commands']} answers late ({100 * i['missed_fraction']:.3f} %); schedule slips {slips['count']} ({slips['total_ms']:.1f} ms); "
                  f"latency ms p50 {lat.get('p50', float('nan')):.3f}, p90 {lat.get('p90', float('nan')):.3f}, "
                  f"p99 {lat.get('p99', float('nan')):.3f}, p99.9 {lat.get('p99.9', float('nan')):.3f}, max {lat['max']:.3f}", flush=True)
            for name, h in i["hops_us"].items():
                if h:
                    print(f"  {name:<26} us median {h['median']:9.1f}  p99 {h['p99']:9.1f}  max {h['max']:9.1f}", flush=True)
    return results


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m brace_harness.bench", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenario")
    p.add_argument("--brace-bin", type=Path)
    p.add_argument("--method", default="proposed")
    p.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per lock-step run (default 5)")
    p.add_argument("--free-seconds", type=float, default=60.0, help="wall-clock seconds of the free-running run (default 60; 0 skips)")
    p.add_argument("--only-free", action="store_true", help="only the free-running run")
    p.add_argument("--zenoh-config", help="json5 Zenoh settings of both sessions, or 'default' for Zenoh's defaults (default: the harness's low-latency preset, zenoh-lowlatency.json5)")
    p.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = p.parse_args(argv)
    try:
        results = bench(args)
    except (ShellError, PlantError, BinaryError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
