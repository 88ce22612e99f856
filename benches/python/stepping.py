#!/usr/bin/env python3
"""The 70 s paper-moving dig stepped from Python one control period a call,
against `excav.simulate` of the same dig, side by side in one run
(docs/performance.md, "Stepping from Python").

Three loops, interleaved round by round: `simulate` (two records kept); a
built-in controller stepped by `sim.step()`; and `controller="external"`
stepped by `sim.step(tau=a)` with a preallocated torque array (numpy if
installed, else a list), the torque gravity at the start pose. The figure is
each loop's median time over rounds and its ratio to `simulate`'s.

    python3 benches/python/stepping.py [--rounds 7] [--controller pd]
"""

import argparse
import statistics
import time

import excav


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--controller", default="pd")
    a = ap.parse_args()
    sc = excav.Scenario.builtin("paper-moving")
    try:
        import numpy as np

        def torque(v):
            return np.array(v, dtype=float)
    except ImportError:  # pragma: no cover - numpy is optional
        def torque(v):
            return list(v)

    def run_simulate() -> None:
        excav.simulate(sc, controller=a.controller, every=70_000)

    def run_step() -> None:
        sim = excav.Simulator(sc, controller=a.controller)
        while not sim.finished:
            sim.step()

    def run_tau() -> None:
        sim = excav.Simulator(sc, controller="external")
        tau = torque(sim.arm.gravity(sim.state["q"]))
        for _ in range(sim.n_steps):
            sim.step(tau=tau)

    loops = {"simulate": run_simulate, "sim.step()": run_step, "sim.step(tau=a)": run_tau}
    times: dict[str, list[float]] = {k: [] for k in loops}
    for f in loops.values():
        f()  # warm-up
    for _ in range(a.rounds):
        for name, f in loops.items():
            t0 = time.perf_counter()
            f()
            times[name].append(time.perf_counter() - t0)
    base = statistics.median(times["simulate"])
    print(f"| loop ({a.controller}) | median (ms) | per step (µs) | ratio to simulate |")
    print("|---|---|---|---|")
    for name, t in times.items():
        med = statistics.median(t)
        print(f"| {name} | {med * 1e3:.1f} | {med / 70_001 * 1e6:.2f} | {med / base:.2f}× |")


if __name__ == "__main__":
    main()
