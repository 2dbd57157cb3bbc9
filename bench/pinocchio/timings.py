"""Fallback Pinocchio baseline, timed from Python: used by compare.sh only when timings.cpp cannot
be built against the wheel's C++ headers. Same states, kernels, checks and output keys as
timings.cpp, but every call crosses the Python bindings, so these figures are Python-bound and
much slower than Pinocchio's C++ (an upper bound on Pinocchio's cost, not a fair baseline).

Usage: python timings.py URDF [--dump-states FILE | --print-state K | --check FILE] [--batches N]
"""

import json
import math
import sys
import time

import numpy as np
import pinocchio as pin


def make_states(model):
    """The 16 states of cli/src/bench.rs, with the joint limits Pinocchio read from the URDF."""
    n = model.nv
    states = []
    for s in range(16):
        q, qd, qdd = [], [], []
        for i in range(n):
            lo = max(model.lowerPositionLimit[i], -3.0)
            hi = min(model.upperPositionLimit[i], 3.0)
            q.append(lo + (hi - lo) * (0.5 + 0.4 * math.sin(float(s * 7 + i * 3))))
            qd.append(math.cos(float(s + 2 * i)))
            qdd.append(math.sin(float(3 * s + i)))
        states.append((np.array(q), np.array(qd), np.array(qdd)))
    return states


def time_per_call(batches, f):
    """bench.rs's method: 50 ms warm-up, batches of about 2 ms, median of ns per call."""
    start = time.perf_counter()
    calls = 0
    while time.perf_counter() - start < 0.05:
        f(calls)
        calls += 1
    per_call = (time.perf_counter() - start) / calls
    batch = min(max(int(2e-3 / per_call), 10), 1_000_000)
    samples = []
    for _ in range(max(batches, 1)):
        t0 = time.perf_counter_ns()
        for i in range(batch):
            f(i)
        samples.append((time.perf_counter_ns() - t0) / batch)
    samples.sort()
    return samples[len(samples) // 2]


def values(model, data, tip, state, what):
    q, qd, qdd = state
    if what == "rnea":
        return list(pin.rnea(model, data, q, qd, qdd))
    if what == "jacobian":
        return list(pin.computeFrameJacobian(model, data, q, tip, pin.LOCAL_WORLD_ALIGNED).ravel())
    if what == "mass_matrix":
        m = pin.crba(model, data, q).copy()
        m = np.triu(m) + np.triu(m, 1).T
        return list(m.ravel())
    return []


def check(model, data, tip, states, path):
    ok_all, count, shown = True, 0, False
    for line in open(path):
        words = line.split()
        if len(words) < 2:
            continue
        k, what, brace = int(words[0]), words[1], [float(w) for w in words[2:]]
        mine = values(model, data, tip, states[k], what)
        sized = len(mine) == len(brace) and len(mine) > 0
        worst = max(abs(a - b) for a, b in zip(mine, brace, strict=True)) if sized else float("inf")
        ok = sized and worst <= 1e-9
        ok_all = ok_all and ok
        count += 1
        if what == "rnea" or not ok:
            print(f"check state {k:2d} {what:<11} {len(brace)} values, max |pinocchio - brace| = "
                  f"{worst:.3e}  {'OK (<= 1e-9)' if ok else 'FAIL'}", file=sys.stderr)
            if what == "rnea" and not shown:  # the vectors of the first state, for the eye
                shown = True
                print("    pinocchio rnea: " + " ".join(f"{v:.12f}" for v in mine), file=sys.stderr)
                print("    brace     rnea: " + " ".join(f"{v:.12f}" for v in brace), file=sys.stderr)
    print(f"check: {count} comparisons, {'all OK' if ok_all and count else 'FAILED'}", file=sys.stderr)
    return ok_all and count > 0


def main():
    args = sys.argv[1:]
    if len(args) % 2 == 0:  # no URDF, or an option without its value
        print(__doc__, file=sys.stderr)
        return 2
    urdf, opts = args[0], dict(zip(args[1::2], args[2::2], strict=True))
    model = pin.buildModelFromUrdf(urdf)
    data = model.createData()
    tip = model.getFrameId("right_hand", pin.BODY)
    states = make_states(model)

    def join(v):
        return ",".join(repr(float(x)) for x in v)

    if "--dump-states" in opts:
        with open(opts["--dump-states"], "w") as f:
            json.dump([{"q": list(map(float, q)), "qd": list(map(float, qd)), "qdd": list(map(float, qdd))}
                       for q, qd, qdd in states], f, indent=1)
        return 0
    if "--print-state" in opts:
        for v in states[int(opts["--print-state"])]:
            print(join(v))
        return 0
    names = ",".join(model.names[1:])
    print(f"pinocchio {pin.__version__} (Python bindings): model '{model.name}', nq {model.nq}, nv {model.nv}, "
          f"joints {names}", file=sys.stderr)
    if "--check" in opts and not check(model, data, tip, states, opts["--check"]):
        return 1
    batches = int(opts.get("--batches", 41))
    n = len(states)

    def pick(i):
        return states[i % n]

    def fk_jacobian(i):
        pin.computeFrameJacobian(model, data, pick(i)[0], tip, pin.LOCAL_WORLD_ALIGNED)

    def fk_jacobian_split(i):
        pin.forwardKinematics(model, data, pick(i)[0])
        pin.computeJointJacobians(model, data)
        pin.updateFramePlacement(model, data, tip)
        pin.getFrameJacobian(model, data, tip, pin.LOCAL_WORLD_ALIGNED)

    def rnea(i):
        q, qd, qdd = pick(i)
        pin.rnea(model, data, q, qd, qdd)

    lower = np.tril_indices(model.nv, -1)
    upper = (lower[1], lower[0])

    def crba(i):
        m = pin.crba(model, data, pick(i)[0])
        m[lower] = m[upper]

    def crba_upper(i):
        pin.crba(model, data, pick(i)[0])

    def all_jac(i):
        pin.computeJointJacobians(model, data, pick(i)[0])

    def empty(i):
        pick(i)

    out = {
        "pinocchio_fk_jacobian_ns": time_per_call(batches, fk_jacobian),
        "pinocchio_rnea_ns": time_per_call(batches, rnea),
        "pinocchio_crba_ns": time_per_call(batches, crba),
        "pinocchio_all_joint_jacobians_ns": time_per_call(batches, all_jac),
        "pinocchio_fk_jacobian_split_ns": time_per_call(batches, fk_jacobian_split),
        "pinocchio_crba_upper_only_ns": time_per_call(batches, crba_upper),
        "pinocchio_empty_ns": time_per_call(batches, empty),
    }
    print(json.dumps({k: round(v, 1) for k, v in out.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
