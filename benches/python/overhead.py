#!/usr/bin/env python3
"""The time of `excav.simulate` for the 70 s paper-moving dig, to compare with
the Rust run of the same work (docs/performance.md, "From Python").

`every=70000` records two rows (step 0 and the last): the Rust side is
`cargo bench --bench excav -- paper_moving_70s/`; `every=1` returns every
step's 39 columns: the Rust side is `paper_moving_70s_columns/`, which writes
the same column-major block. Run the two right after each other; the ratio is
the binding's overhead. Needs the wheel installed (`pip install excav`).

    python3 benches/python/overhead.py [--repeat 15]
"""

import argparse
import statistics
import time

import excav


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=15)
    a = ap.parse_args()
    sc = excav.Scenario.builtin("paper-moving")
    print("| controller | every | median (ms) | min (ms) |")
    print("|---|---|---|---|")
    for controller in ("pd", "compliance"):
        for every in (70000, 1):
            excav.simulate(sc, controller=controller, every=every)  # warm-up
            times = []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                excav.simulate(sc, controller=controller, every=every)
                times.append(time.perf_counter() - t0)
            med, low = statistics.median(times) * 1e3, min(times) * 1e3
            print(f"| {controller} | {every} | {med:.2f} | {low:.2f} |")


if __name__ == "__main__":
    main()
