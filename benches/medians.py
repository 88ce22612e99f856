#!/usr/bin/env python3
"""Criterion's median (and slope, when criterion fitted one) of every
benchmark of the last `cargo bench` run, from target/criterion/*/new/estimates.json.

criterion's console line shows the slope of its linear fit (or the mean):
a noisy sample on a shared machine pulls that estimate, while the median of
the per-sample times is what the performance targets quote
(docs/performance.md).

    cargo bench --bench excav [-- FILTER] && python3 benches/medians.py [FILTER]
"""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "target" / "criterion"


def fmt(ns: float) -> str:
    for unit, scale in (("s", 1e9), ("ms", 1e6), ("µs", 1e3)):
        if ns >= scale:
            return f"{ns / scale:.2f} {unit}"
    return f"{ns:.1f} ns"


def main() -> None:
    pattern = sys.argv[1] if len(sys.argv) > 1 else ""
    files = sorted(ROOT.glob("**/new/estimates.json"))
    if not files:
        sys.exit(f"no criterion results under {ROOT}: run `cargo bench --bench excav` first")
    print("| benchmark | median | slope or mean |")
    print("|---|---|---|")
    for f in files:
        bench = json.loads((f.parent / "benchmark.json").read_text())
        name = bench["full_id"]
        if pattern not in name:
            continue
        est = json.loads(f.read_text())
        other = est.get("slope") or est["mean"]
        print(f"| {name} | {fmt(est['median']['point_estimate'])} | {fmt(other['point_estimate'])} |")


if __name__ == "__main__":
    main()
