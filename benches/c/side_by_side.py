#!/usr/bin/env python3
"""Whole-process wall time of the paper-moving dig (70 s, PD and compliance):
the release `excav` binary against the C yardstick, the two runs interleaved
so that both see the same machine load (docs/performance.md, "Against
hand-optimised C").

    make -C benches/c && python3 benches/c/side_by_side.py [--runs 41]
"""

import argparse
import statistics
import subprocess
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=41)
    ap.add_argument("--excav", default=str(HERE.parents[1] / "target/release/excav"))
    ap.add_argument("--c", default=str(HERE / "excav_ref"))
    a = ap.parse_args()
    print("| controller | excav median (ms) | C median (ms) | ratio of medians | excav min | C min |")
    print("|---|---|---|---|---|---|")
    for ctrl in ("pd", "compliance"):
        cmds = {
            "excav": [a.excav, "run", "--scenario", "paper-moving", "--controller", ctrl],
            "c": [a.c, ctrl],
        }
        times = {k: [] for k in cmds}
        for i in range(a.runs + 2):
            for k, cmd in cmds.items():
                t0 = time.perf_counter()
                subprocess.run(cmd, stdout=subprocess.DEVNULL, check=True)
                if i >= 2:  # two warm-up rounds
                    times[k].append(time.perf_counter() - t0)
        me, mc = (statistics.median(times[k]) * 1e3 for k in ("excav", "c"))
        le, lc = (min(times[k]) * 1e3 for k in ("excav", "c"))
        print(f"| {ctrl} | {me:.2f} | {mc:.2f} | {me / mc:.2f} | {le:.2f} | {lc:.2f} |")


if __name__ == "__main__":
    main()
