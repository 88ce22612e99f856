#!/usr/bin/env python3
"""CPU time per dig-step of the hand-written C lockstep (excav_lanes.c)
against the scalar C (excav_ref.c), interleaved rounds, one process at a time.

Each figure is the program's own `--bench 5` median (one warm-up, five runs of
the whole 70 s paper-moving dig; CPU time of a run / steps for excav_ref,
/ (W x steps) for excav_lanes: the same 70,000 steps, W digs at a time).

    make -C benches/c excav_ref excav_lanes_sse2_w2 ...   (or let this script build)
    python3 benches/c/lockstep_vs_c.py [--rounds 5] [--bins sse2_w2,avx2_w8,...]
    python3 benches/c/lockstep_vs_c.py --bins avx2_w16,split_avx2_w16,sse2_w8,split_sse2_w8
"""

import argparse
import re
import statistics
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT = "sse2_w2,sse2_w4,sse2_w8,avx2_w4,avx2_w8,avx2_w16,avx2fma_w8,libm_avx2_w4,libm_sse2_w2"
# also buildable (Makefile): split_{sse2,avx2}_wN (-DSPLIT=2, the step as fine
# per-phase loops), split1_/split3_ (other granularities), split2ns_ (SPLIT=2
# without -fschedule-insns), omp_ (#pragma omp simd), libm_, avx2fma_


def cpu_ns(cmd: list[str]) -> float:
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return float(re.search(r"cpu time median ([0-9.]+)", out).group(1))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--bench", type=int, default=5)
    ap.add_argument("--bins", default=DEFAULT)
    ap.add_argument("--controllers", default="pd,compliance")
    ap.add_argument("--c", default=str(HERE / "excav_ref"))
    a = ap.parse_args()
    bins = a.bins.split(",")
    subprocess.run(["make", "-s", "-C", str(HERE)] + [f"excav_lanes_{b}" for b in bins], check=True)
    head = " | ".join(bins)
    print(f"| round | controller | scalar C | {head} |")
    print("|---|---|---|" + "---|" * len(bins))
    seen: dict[str, list[list[float]]] = {}
    for r in range(a.rounds):
        for ctrl in a.controllers.split(","):
            row = [cpu_ns([a.c, ctrl, "--bench", str(a.bench)])]
            for b in bins:
                row.append(cpu_ns([str(HERE / f"excav_lanes_{b}"), ctrl, "--bench", str(a.bench)]))
            seen.setdefault(ctrl, []).append(row)
            print(f"| {r + 1} | {ctrl} | " + cells(row) + " |", flush=True)
    for ctrl, rows in seen.items():
        med = [statistics.median(col) for col in zip(*rows)]
        # the median of the per-round ratios (each ratio within one round)
        rat = [statistics.median(row[i] / row[0] for row in rows) for i in range(1, len(med))]
        print(f"| median | {ctrl} | {med[0]:.1f} ns | "
              + " | ".join(f"{ns:.1f} ns ({q:.3f}×)" for ns, q in zip(med[1:], rat)) + " |")


def cells(row: list[float]) -> str:
    c = row[0]
    return f"{c:.1f} ns | " + " | ".join(f"{ns:.1f} ns ({ns / c:.3f}×)" for ns in row[1:])


if __name__ == "__main__":
    main()
