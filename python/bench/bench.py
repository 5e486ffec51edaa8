"""Speed of the Python package against Rust and Pinocchio, in one run (docs/python.md).

    python python/bench/bench.py [--criterion]

- single-call overhead: Robot.forward_dynamics on 2PCC above the Rust criterion figure of
  forward_dynamics/2pcc (with --criterion it runs that bench first, else it reads the last
  one from target/criterion), against pinocchio.aba on its 6-DOF sample manipulator;
- batched throughput: 10^5 2PCC states in one call against a Python loop of single calls.
Needs `pip install pin` for the Pinocchio row (reported as missing otherwise).
"""

import argparse
import json
import os
import pathlib
import subprocess
import time
import timeit

import numpy as np
import softilc

REPO = pathlib.Path(__file__).resolve().parents[2]
Q = np.array([0.5, 1.2, -0.02, 0.5, 1.2, -0.02])
QDOT = np.array([0.1, 0.4, -0.01, 0.1, 0.4, -0.01])
U = np.array([0.3, 1.5, -2.0])


def per_call(f, number=20000, repeat=7):
    """Seconds per call: the median of `repeat` runs of `number` calls (criterion's
    statistic, so that the two figures subtract like for like)."""
    return float(np.median(timeit.repeat(f, number=number, repeat=repeat))) / number


def criterion_median(run):
    if run:
        subprocess.run(
            ["cargo", "bench", "-p", "softilc-benches", "--bench", "dynamics", "--", "forward_dynamics/2pcc"],
            cwd=REPO, check=True, stdout=subprocess.DEVNULL,
        )
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    estimates = target / "criterion" / "forward_dynamics_2pcc" / "new" / "estimates.json"
    if not estimates.is_file():
        return None
    return json.loads(estimates.read_text())["median"]["point_estimate"] * 1e-9


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--criterion", action="store_true", help="run the Rust bench first")
    parser.add_argument("--states", type=int, default=100_000)
    args = parser.parse_args()
    robot = softilc.load_robot(REPO / "scenarios" / "robots" / "two-pcc-upright.ron")
    rust = criterion_median(args.criterion)
    python = per_call(lambda: robot.forward_dynamics(Q, QDOT, U))
    rows = [("Robot.forward_dynamics, 2PCC, one state", python)]
    if rust is not None:
        rows.append(("forward_dynamics/2pcc, Rust criterion median", rust))
        rows.append(("per-call overhead (Python − Rust)", python - rust))
    try:
        import pinocchio as pin

        model = pin.buildSampleModelManipulator()
        data = model.createData()
        q, v, tau = pin.neutral(model), np.full(model.nv, 0.1), np.full(model.nv, 0.5)
        rows.append((f"pinocchio.aba, {model.nv}-DOF sample manipulator ({pin.__version__})", per_call(lambda: pin.aba(model, data, q, v, tau))))
    except ImportError:
        rows.append(("pinocchio.aba: not installed (pip install pin)", float("nan")))
    for name, seconds in rows:
        print(f"{name:<62} {seconds * 1e6:8.2f} µs")

    n = args.states
    rng = np.random.default_rng(0)
    qs = Q + 0.05 * rng.standard_normal((n, 6))
    qdots = np.tile(QDOT, (n, 1))
    us = np.tile(U, (n, 1))
    batch = min(timeit.repeat(lambda: robot.forward_dynamics(qs, qdots, us), number=1, repeat=5))
    start = time.perf_counter()
    looped = [robot.forward_dynamics(qs[i], qdots[i], us[i]) for i in range(n)]
    loop = time.perf_counter() - start
    assert np.array_equal(np.array(looped), robot.forward_dynamics(qs, qdots, us))
    cores = len(os.sched_getaffinity(0))
    print(f"batch of {n} states: {n / batch:,.0f} states/s ({batch * 1e6 / n:.2f} µs/state on {cores} cores)")
    print(f"Python loop of single calls: {n / loop:,.0f} states/s ({loop * 1e6 / n:.2f} µs/state)")
    print(f"batch / loop: {loop / batch:.1f}x")
    if rust is not None:
        print(f"bound on batch / loop with {cores} cores (Amdahl: per-state work Rust's): {cores * (loop / n) / rust:.1f}x")


if __name__ == "__main__":
    main()
