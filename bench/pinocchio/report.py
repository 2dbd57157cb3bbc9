"""Helpers for compare.sh (standard library only).

  report.py flatten INSPECT_JSON OUT [FIRST_STATE]
      Turns `brace inspect --json` output (one object, or a list from --states) into the check
      file timings.cpp / timings.py read: lines "K rnea ...", "K jacobian ...", "K mass_matrix ..."
      (matrices row-major), K counting from FIRST_STATE (default 0).
  report.py table BRACE_JSONL PINOCCHIO_JSONL MODE [OUT_JSON]
      One JSON object per line in each file, one line per round. Prints the comparison table
      (median over rounds, and the range) and writes the figures to OUT_JSON.
"""

import json
import statistics
import sys


def flatten(inspect_json, out, first=0):
    data = json.load(open(inspect_json))
    states = data if isinstance(data, list) else [data]
    with open(out, "a") as f:
        for k, s in enumerate(states, start=first):
            if s.get("rnea") is not None:
                f.write(f"{k} rnea " + " ".join(repr(x) for x in s["rnea"]) + "\n")
            f.write(f"{k} jacobian " + " ".join(repr(x) for row in s["jacobian"] for x in row) + "\n")
            f.write(f"{k} mass_matrix " + " ".join(repr(x) for row in s["mass_matrix"] for x in row) + "\n")


# (label, brace key, pinocchio key, what Pinocchio computes)
ROWS = [
    ("fk_jacobian", "fk_jacobian_ns", "pinocchio_fk_jacobian_ns",
     "computeFrameJacobian(q, right_hand, LOCAL_WORLD_ALIGNED): FK of the 7 joints + 6x7 tip Jacobian"),
    ("fk_jacobian (split)", "fk_jacobian_ns", "pinocchio_fk_jacobian_split_ns",
     "forwardKinematics + computeJointJacobians(model, data) + updateFramePlacement + getFrameJacobian"),
    ("rnea", "rnea_ns", "pinocchio_rnea_ns", "rnea(q, qd, qdd)"),
    ("crba", "crba_ns", "pinocchio_crba_ns", "crba(q) + copy of the upper triangle into the lower one"),
    ("crba (upper only)", "crba_ns", "pinocchio_crba_upper_only_ns",
     "crba(q) alone: upper triangle only (brace fills the whole matrix)"),
    ("all_joint_jacobians", "fk_jacobian_ns", "pinocchio_all_joint_jacobians_ns",
     "computeJointJacobians(q): FK + world Jacobians of all 7 joints, no tip frame"),
    ("empty loop", "empty_ns", "pinocchio_empty_ns", "timing floor (state pick only)"),
]


def table(brace_jsonl, pin_jsonl, mode, out_json=None):
    brace = [json.loads(line) for line in open(brace_jsonl) if line.strip()]
    pin = [json.loads(line) for line in open(pin_jsonl) if line.strip()]

    def med(rows, key):
        return statistics.median(r[key] for r in rows)

    def rng(rows, key):
        return f"{min(r[key] for r in rows):.1f}-{max(r[key] for r in rows):.1f}"

    label = "pinocchio ns" if mode == "cxx" else "pinocchio ns (PYTHON)"
    print(f"median over {len(brace)} brace and {len(pin)} pinocchio runs, interleaved; "
          f"ratio = brace / pinocchio (< 1: brace is faster)")
    head = f"{'kernel':<21} {'brace ns':>9} {label:>12} {'ratio':>7}   {'brace range':>13} {'pinocchio range':>15}"
    print(head)
    print("-" * len(head))
    figures = {}
    for name, bk, pk, _ in ROWS:
        b, p = med(brace, bk), med(pin, pk)
        ratio = b / p if p else float("nan")
        note = "  (brace fk_jacobian vs all-joint Jacobians; not like for like)" if name == "all_joint_jacobians" else ""
        print(f"{name:<21} {b:>9.1f} {p:>12.1f} {ratio:>7.2f}   {rng(brace, bk):>13} {rng(pin, pk):>15}{note}")
        figures[name] = {"brace_ns": b, "pinocchio_ns": p, "ratio": round(ratio, 3)}
    print("\nwhat each pinocchio row times:")
    for name, _, _, what in ROWS:
        print(f"  {name:<21} {what}")
    if mode != "cxx":
        print("\nWARNING: the Pinocchio baseline is PYTHON-BOUND (timed through the Python bindings);"
              " it overstates Pinocchio's cost and is not a fair C++ baseline.")
    if out_json:
        json.dump({"mode": mode, "rounds": len(brace), "figures": figures, "brace_runs": brace,
                   "pinocchio_runs": pin}, open(out_json, "w"), indent=1)


if __name__ == "__main__":
    cmd, args = sys.argv[1], sys.argv[2:]
    if cmd == "flatten":
        flatten(args[0], args[1], int(args[2]) if len(args) > 2 else 0)
    elif cmd == "table":
        table(*args)
    else:
        sys.exit(__doc__)
