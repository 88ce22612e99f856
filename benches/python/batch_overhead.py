#!/usr/bin/env python3
"""`excav.Batch` stepped from Python one control period a call, against one
`Batch.step(k)` call over the same steps, side by side in one run
(docs/performance.md, "Batch from Python").

Loops, interleaved round by round on fresh batches of the same lanes
(paper-moving, `--n` digs, the default soil distributions): one
`step(k)` call; `k` calls of `step()`; and, for `controller="external"`,
`k` calls of `step(tau=a)` with one preallocated (n, 3) array, against
`step(k, tau=a)`. The figure is each loop's median over rounds and the ratio
of the per-period loop to the one call, and the median (and range) of each
round's ratio of its two back-to-back loops, which a guest changing speed
between rounds moves less.

A Batch keeps current the views a program has taken (it pays for those
only); every batch here takes the views excav.gym's observation and reward
read (`--views`, "all" for every one), as a policy in the loop would.

    python3 benches/python/batch_overhead.py [--n 1024] [--steps 2000] [--rounds 7]
"""

import argparse
import statistics
import time

import excav


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=1024, help="lanes (digs)")
    ap.add_argument("--steps", type=int, default=2000, help="control periods a loop")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--controllers", default="pd,compliance,external")
    ap.add_argument("--threads", type=int, default=None)
    ap.add_argument(
        "--views",
        default="q,qd,tip,tip_des,depth_err,force,force_sensor,in_soil,t,status",
        help="views each batch takes (comma-separated; all: every one)",
    )
    a = ap.parse_args()
    views = (
        [
            "t", "step_index", "q", "qd", "tau", "tip", "tip_des", "tip_cmd", "force",
            "force_sensor", "setpoint", "accommodation", "depth_err", "in_soil",
            "failures", "status",
        ]
        if a.views == "all"
        else [v for v in a.views.split(",") if v]
    )
    import numpy as np

    sc = excav.Scenario.builtin("paper-moving")
    vary = excav.default_vary()

    def fresh(ctrl: str) -> "excav.Batch":
        b = excav.Batch(sc, a.n, vary=vary, seed=1, controller=ctrl, threads=a.threads)
        for v in views:
            getattr(b, v)
        b.step(1)  # the pool awake
        return b

    print(f"lanes {a.n}, {a.steps} control periods a loop, median of {a.rounds} rounds")
    print(f"views taken: {', '.join(views)}")
    print(
        "| controller | one step(k) (ms) | k × step() (ms) | per call (µs) | ratio "
        "| ratio a round: median (range) |"
    )
    print("|---|---|---|---|---|---|")
    for ctrl in a.controllers.split(","):
        b0 = fresh(ctrl)
        # External: gravity at the start pose, held (the lanes must run on).
        sim = excav.Simulator(sc)
        tau = np.tile(sim.arm.gravity(sim.state["q"]), (a.n, 1))

        def one_call(b: "excav.Batch") -> None:
            if ctrl == "external":
                b.step(a.steps, tau=tau)
            else:
                b.step(a.steps)

        def per_period(b: "excav.Batch") -> None:
            if ctrl == "external":
                for _ in range(a.steps):
                    b.step(tau=tau)
            else:
                for _ in range(a.steps):
                    b.step()

        loops = {"one": one_call, "each": per_period}
        times: dict = {k: [] for k in loops}
        for _ in range(a.rounds):
            for name, f in loops.items():
                b = fresh(ctrl)
                t0 = time.perf_counter()
                f(b)
                times[name].append(time.perf_counter() - t0)
            if not (b.status == excav.Batch.RUNNING).all():
                raise SystemExit(f"{ctrl}: lanes ended inside the loop; use fewer --steps")
        one, each = (statistics.median(times[k]) for k in ("one", "each"))
        # Each round's two loops ran back to back: their ratio is steadier
        # than the ratio of the medians when the guest changes speed.
        per_round = [e / o for o, e in zip(times["one"], times["each"])]
        print(
            f"| {ctrl} | {one * 1e3:.1f} | {each * 1e3:.1f} | {each / a.steps * 1e6:.1f} "
            f"| {each / one:.2f}× | {statistics.median(per_round):.2f}× "
            f"({min(per_round):.2f}–{max(per_round):.2f}) |"
        )
    print(f"(isa {b0.isa}, {b0.lanes} lanes a batch, {b0.threads} threads)")


if __name__ == "__main__":
    main()
