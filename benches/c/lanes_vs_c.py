#!/usr/bin/env python3
"""CPU time per dig-step of excav's lockstep lanes against the scalar C
yardstick, side by side (docs/performance.md, "Lockstep lanes"): the issue's
bar is a ratio to "the time of the scalar C", so both run here, interleaved.

The C figure is `excav_ref CTRL --bench 5` (its median CPU time per control
step of the 70 s paper-moving dig). The excav figure is the CPU time (user +
sys, from rusage) of `excav sweep --scenario paper-moving --vary
soil.k_x=*1 --samples N --threads 1 --lanes L`, i.e. N copies of the same dig,
divided by N x 70,001 steps (set-up and summary included, so a little
pessimistic for excav).

A `--lanes` item `N:ISA` runs `--lanes N --isa ISA` (e.g. `2:sse2`, the
baseline kernel on an AVX2 machine); `--lanes none` runs no excav. `--lockstep`
adds columns for the hand-written C lockstep builds of excav_lanes.c
(`excav_lanes_<NAME> CTRL --bench 5`, its median CPU time per dig-step;
built by make first), in the same rounds.

    make -C benches/c && cargo build --release -p excav-cli
    python3 benches/c/lanes_vs_c.py [--samples 48] [--rounds 3] [--lanes 1,4,8,2:sse2]
        [--lockstep avx2_w4,sse2_w2]
"""

import argparse
import re
import resource
import statistics
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
STEPS = 70_001


def cpu_seconds(cmd: list[str]) -> tuple[float, str]:
    """Runs cmd; its CPU time (user + sys) and standard output."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=48)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--lanes", default="1,4,8")
    ap.add_argument("--controllers", default="pd,compliance")
    ap.add_argument("--excav", default=str(HERE.parents[1] / "target/release/excav"))
    ap.add_argument("--c", default=str(HERE / "excav_ref"))
    ap.add_argument("--lockstep", default="", help="C lockstep builds, e.g. avx2_w4,sse2_w2")
    a = ap.parse_args()
    lanes = [] if a.lanes == "none" else a.lanes.split(",")
    lock = [b for b in a.lockstep.split(",") if b]
    if lock:
        subprocess.run(["make", "-s", "-C", str(HERE)] + [f"excav_lanes_{b}" for b in lock],
                       check=True)
    heads = [f"C lockstep {b}" for b in lock] + [f"excav --lanes {n}" for n in lanes]
    print("| round | controller | scalar C | " + " | ".join(heads) + " |")
    print("|---|---|---|" + "---|" * len(heads))
    seen: dict[str, list[list[float]]] = {}
    for r in range(a.rounds):
        for ctrl in a.controllers.split(","):
            row = [c_bench(a.c, ctrl)]
            row += [c_bench(str(HERE / f"excav_lanes_{b}"), ctrl) for b in lock]
            for n in lanes:
                width, _, isa = n.partition(":")
                t, _ = cpu_seconds([
                    a.excav, "sweep", "--scenario", "paper-moving", "--vary", "soil.k_x=*1",
                    "--samples", str(a.samples), "--controllers", ctrl, "--threads", "1",
                    "--lanes", width, "--isa", isa or "auto",
                ])
                row.append(t / (a.samples * STEPS) * 1e9)
            seen.setdefault(ctrl, []).append(row)
            print(f"| {r + 1} | {ctrl} | " + cells(row) + " |", flush=True)
    # Shared machines: a neighbour's burst slows single rounds, so the
    # medians over rounds, column by column, are the figures to quote.
    for ctrl, rows in seen.items():
        med = [statistics.median(col) for col in zip(*rows)]
        print(f"| median | {ctrl} | " + cells(med) + " |")


def c_bench(binary: str, ctrl: str) -> float:
    """A C program's own `--bench 5` figure: median CPU ns per dig-step."""
    _, out = cpu_seconds([binary, ctrl, "--bench", "5"])
    return float(re.search(r"cpu time median ([0-9.]+)", out).group(1))


def cells(row: list[float]) -> str:
    """The scalar C's time, then each other time with its ratio to the C's."""
    c = row[0]
    return f"{c:.1f} ns | " + " | ".join(f"{ns:.1f} ns ({ns / c:.3f}×)" for ns in row[1:])


if __name__ == "__main__":
    main()
