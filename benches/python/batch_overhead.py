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

A Batch keeps current the views a program holds or reads (it pays for
those only). Each controller is timed twice, round by round: with the views
excav.gym's observation and reward read (`--views`, "all" for every one)
held for the whole loop, as a policy in the loop has them, and bare (no
view but the status, which is always current).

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

    def fresh(ctrl: str, names: list) -> tuple:
        """A batch and the views `names` taken from it (kept current while held)."""
        b = excav.Batch(sc, a.n, vary=vary, seed=1, controller=ctrl, threads=a.threads)
        held = [getattr(b, v) for v in names]
        b.step(1)  # the pool awake
        return b, held

    print(f"lanes {a.n}, {a.steps} control periods a loop, median of {a.rounds} rounds")
    print(f"views taken: {', '.join(views)}")
    print(
        "| controller | views | one step(k) (ms) | k × step() (ms) | per call (µs) | ratio "
        "| ratio a round: median (range) |"
    )
    print("|---|---|---|---|---|---|---|")
    for ctrl in a.controllers.split(","):
        b0, _ = fresh(ctrl, [])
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
        settings = {"held": views, "bare": []}
        times: dict = {(s, k): [] for s in settings for k in loops}
        for _ in range(a.rounds):
            for setting, names in settings.items():
                for name, f in loops.items():
                    b, held = fresh(ctrl, names)  # held through the loop
                    t0 = time.perf_counter()
                    f(b)
                    times[setting, name].append(time.perf_counter() - t0)
                if not (b.status == excav.Batch.RUNNING).all():
                    raise SystemExit(f"{ctrl}: lanes ended inside the loop; use fewer --steps")
        for setting in settings:
            one, each = (statistics.median(times[setting, k]) for k in ("one", "each"))
            # Each round's two loops ran back to back: their ratio is steadier
            # than the ratio of the medians when the guest changes speed.
            per_round = [e / o for o, e in zip(times[setting, "one"], times[setting, "each"])]
            what = "views held" if setting == "held" else "bare"
            print(
                f"| {ctrl} | {what} | {one * 1e3:.1f} | {each * 1e3:.1f} "
                f"| {each / a.steps * 1e6:.1f} | {each / one:.2f}× "
                f"| {statistics.median(per_round):.2f}× "
                f"({min(per_round):.2f}–{max(per_round):.2f}) |"
            )
    print(f"(isa {b0.isa}, {b0.lanes} lanes a batch, {b0.threads} threads)")


if __name__ == "__main__":
    main()
