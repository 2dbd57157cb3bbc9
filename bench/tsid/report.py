"""The TSID bench's table: TSID's and Brace's runs of one compare.sh run, side by side.

    python bench/tsid/report.py variant SOURCE OUT [--force FX FY FZ] [--name-suffix S]
        writes a copy of scenario SOURCE with every control step recorded (record_rate =
        control_rate) and, with --force, another [wrench] force
    python bench/tsid/report.py table OUT_DIR
        reads OUT_DIR/{tsid,brace-builtin,brace-mujoco-real,brace-bench}/... (compare.sh's layout),
        prints the table and writes OUT_DIR/results.json

Brace's figures come from its own timeseries.csv recorded at every control step and computed
with the same code as TSID's (common.figures): mean sum|tau| over the control steps, RMS of the
position error over them, time with any |tau| at its force range, time with any joint at or past
a position limit (at the control steps). The maxima of the errors are summary.json's (they also
count the final state); the script checks that its mean sum|tau| equals summary.json's.
Step times: TSID's QP step (run_tsid.py) and Brace's runtime step on the built-in plant
(`brace bench --scenario`, `<method>_loop_{median,p999,max}_ns`), both each step's fastest of
identical repetitions, measured in the same compare.sh run.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from common import BenchError, figures, write_variant  # noqa: E402

METHODS = ("mke", "mke-damped", "proposed", "proposed-descent")


def read_timeseries(path: Path, names: list[str]) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise BenchError(f"{path}: no rows")
    get = lambda key: np.array([float(r[key]) for r in rows])  # noqa: E731
    return {
        "t": get("t"),
        "q": np.stack([get(f"q.{n}") for n in names], axis=1),
        "tau": np.stack([get(f"tau.{n}") for n in names], axis=1),
        "position_error": get("position_error"),
        "orientation_error": get("orientation_error"),
    }


def brace_figures(run: Path, joints: dict[str, Any], dt: float, steps: int) -> dict[str, Any]:
    names = joints["names"]
    summary = json.loads((run / "summary.json").read_text())
    ts = read_timeseries(run / "timeseries.csv", names)
    # Every control step once: record_rate = control_rate records each step (the last one may
    # be written twice, as the final row).
    t = ts["t"]
    keep = np.concatenate([[True], np.diff(t) > 0.5 * dt])
    if int(np.count_nonzero(keep)) != steps:
        raise BenchError(f"{run}/timeseries.csv: {int(np.count_nonzero(keep))} distinct control steps, expected {steps} (record_rate must equal control_rate)")
    for k in ts:
        ts[k] = ts[k][keep]
    fig = figures(
        names, dt, ts["tau"], ts["position_error"], ts["orientation_error"], ts["q"],
        np.array(joints["effort"]), np.array(joints["lower"]), np.array(joints["upper"]),
        max_position_error=float(summary["max_position_error_m"]),
        max_orientation_error=float(summary["max_orientation_error_rad"]),
    ).as_dict()
    diff = abs(fig["mean_sum_abs_tau"] - float(summary["mean_sum_abs_tau"]))
    if diff > 1e-6 * max(1.0, float(summary["mean_sum_abs_tau"])):
        raise BenchError(f"{run}: mean sum|tau| from timeseries.csv {fig['mean_sum_abs_tau']} differs from summary.json's {summary['mean_sum_abs_tau']}")
    fig["summary_mean_sum_abs_tau"] = float(summary["mean_sum_abs_tau"])
    for key in ("plant_saturation", "plant_stop_time", "joint_limit_violations", "torque_limit_violations", "safety_active_s", "task_degraded_s", "max_torque_rate"):
        if key in summary:
            fig[f"summary_{key}"] = summary[key]
    return fig


def format_row(name: str, plant: str, fig: dict[str, Any], timing: dict[str, float] | None) -> str:
    tm = timing or {}
    cell = [f"{tm[k]:>9.1f}" if k in tm else f"{'-':>9}" for k in ("median_us", "p999_us", "max_us")]
    return (
        f"{name:<34} {plant:<12} {fig['mean_sum_abs_tau']:>9.2f} {fig['max_position_error_mm']:>8.3f} {fig['rms_position_error_mm']:>8.3f} "
        f"{fig['max_orientation_error_deg']:>8.3f} {fig['time_at_force_range_s']:>9.3f} {fig['time_on_stop_s']:>8.3f} {' '.join(cell)}"
    )


def table(out: Path) -> int:
    results: dict[str, Any] = {"scenarios": {}}
    lines: list[str] = []
    head = (f"{'controller':<34} {'plant':<12} {'sum|tau|':>9} {'pos max':>8} {'pos rms':>8} {'ori max':>8} "
            f"{'at range':>9} {'on stop':>8} {'step med':>9} {'p99.9':>9} {'max':>9}")
    units = f"{'':<34} {'':<12} {'N m':>9} {'mm':>8} {'mm':>8} {'deg':>8} {'s':>9} {'s':>8} {'us':>9} {'us':>9} {'us':>9}"
    dirs = [d for d in (out / "tsid").iterdir() if any((p / "summary.json").exists() for p in d.iterdir())]
    # The lighter load first.
    force = lambda d: float(np.linalg.norm(json.loads(next(p for p in sorted(d.iterdir()) if (p / "summary.json").exists()).joinpath("summary.json").read_text())["wrench_force"]))  # noqa: E731
    for scen_dir in sorted(dirs, key=force):
        scen = scen_dir.name
        entry: dict[str, Any] = {"rows": []}
        # Ours on the harness's plant first, then the variants by the time they were written.
        tsid_runs = sorted((p for p in scen_dir.iterdir() if (p / "summary.json").exists()), key=lambda p: (p / "summary.json").stat().st_mtime)
        first = json.loads((tsid_runs[0] / "summary.json").read_text())
        joints, dt, steps = first["joints"], 1.0 / first["control_rate"], int(first["steps"])
        entry["wrench_force"] = first["wrench_force"]
        entry["scenario"] = first["scenario"]
        lines.append("")
        lines.append(f"== {scen}: wrench force {first['wrench_force']} N, {steps} control steps at {first['control_rate']:g} Hz")
        lines.append(head)
        lines.append(units)
        lines.append("-" * len(head))

        def row(name: str, plant: str, fig: dict[str, Any], timing: dict[str, float] | None, extra: dict[str, Any], entry: dict[str, Any] = entry) -> None:
            lines.append(format_row(name, plant, fig, timing))
            entry["rows"].append({"controller": name, "plant": plant, "figures": fig, "step_us": timing, **extra})

        for run in tsid_runs:
            s = json.loads((run / "summary.json").read_text())
            plant = "mujoco-real" if s["plant"]["kind"].startswith("py-harness") else "own-mujoco"
            extra = {
                "controller_step_us": s["controller_step"],
                "repeats": s["repeats"],
                "repeats_bit_identical": s["repeats_bit_identical"],
                "qp_fallbacks_without_joint_bounds": s["qp_fallbacks_without_joint_bounds"],
                "qp_failures": s["qp_failures"],
                "plant_stop_time_s": s.get("plant_stop_time_s"),
                "final_q": s["final_q"],
            }
            row(f"{s['controller']} (QP step)", plant, s["figures"], s["qp_step"], extra)
        bench_file = out / "brace-bench" / f"{scen}.json"
        bench = json.loads(bench_file.read_text()) if bench_file.exists() else {}
        for kind, plant in (("brace-builtin", "built-in"), ("brace-mujoco-real", "mujoco-real")):
            for method in METHODS:
                run = out / kind / scen / method
                if not (run / "summary.json").exists():
                    continue
                fig = brace_figures(run, joints, dt, steps)
                key = method.replace("-", "_")
                timing = None
                if kind == "brace-builtin" and f"{key}_loop_median_ns" in bench:
                    timing = {n: bench[f"{key}_loop_{k}_ns"] / 1e3 for n, k in (("median_us", "median"), ("p999_us", "p999"), ("max_us", "max"))}
                extra = {}
                if kind == "brace-builtin" and f"{key}_baseline_loop_median_ns" in bench:
                    extra["baseline_step_us"] = {n: bench[f"{key}_baseline_loop_{k}_ns"] / 1e3 for n, k in (("median_us", "median"), ("p999_us", "p999"), ("max_us", "max"))}
                row(f"brace {method}", plant, fig, timing, extra)
        lines.append("")
        for r in entry["rows"]:
            f = r["figures"]
            notes = []
            if f["per_joint_at_force_range_s"]:
                notes.append("at range " + ", ".join(f"{j} {t:.3f} s" for j, t in f["per_joint_at_force_range_s"].items()))
            if f["per_joint_on_stop_s"]:
                notes.append("on stop " + ", ".join(f"{j} {t:.3f} s" for j, t in f["per_joint_on_stop_s"].items()))
            if f["joints_on_stop_at_end"]:
                notes.append("on a stop at the end: " + ", ".join(f["joints_on_stop_at_end"]))
            if "controller_step_us" in r:
                c = r["controller_step_us"]
                notes.append(f"whole TSID controller step {c['median_us']:.1f} / {c['p999_us']:.1f} / {c['max_us']:.1f} us; "
                             f"{r['repeats']} runs bit-identical: {r['repeats_bit_identical']}; QP fallbacks {r['qp_fallbacks_without_joint_bounds']}, failures {r['qp_failures']}")
            if "baseline_step_us" in r:
                c = r["baseline_step_us"]
                notes.append(f"step without null-space saturation and observer {c['median_us']:.1f} / {c['p999_us']:.1f} / {c['max_us']:.1f} us")
            if notes:
                lines.append(f"  {r['controller']} ({r['plant']}): " + "; ".join(notes))
        results["scenarios"][scen] = entry
    text = "\n".join(lines).lstrip("\n") + "\n"
    sys.stdout.write(text)
    (out / "table.txt").write_text(text)
    (out / "results.json").write_text(json.dumps(results, indent=2) + "\n")
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    v = sub.add_parser("variant")
    v.add_argument("source", type=Path)
    v.add_argument("out", type=Path)
    v.add_argument("--force", type=float, nargs=3)
    v.add_argument("--name-suffix", default="")
    t = sub.add_parser("table")
    t.add_argument("out", type=Path)
    args = ap.parse_args()
    try:
        if args.cmd == "variant":
            rate = float(tomllib.loads(args.source.read_text())["timing"]["control_rate"])
            force = np.array(args.force) if args.force else None
            write_variant(args.source, args.out, force, rate, args.name_suffix)
            return 0
        return table(args.out)
    except BenchError as e:
        print(f"report: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
