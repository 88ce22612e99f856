#!/usr/bin/env python3
"""The speed of excav against the plain-NumPy loop of the same model, measured
in one run (docs/performance.md, "Against NumPy").

For each controller, the paper-moving dig (70 s, 70,000 control steps) is run
by `reference_loop.run` (in this process, timed around the call) and by the
release `excav` binary (whole process, the median of `--repeat` runs after two
warm-up runs); the
ratio of the two times is printed. Only the ratio is meaningful: the machine
and its load set the absolute times.

    python3 benches/python/ratio.py [--bin target/release/excav] [--repeat 11]
"""

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import reference_loop as ref  # noqa: E402


def excav_seconds(binary: str, controller: str, repeat: int) -> float:
    cmd = [binary, "run", "--scenario", "paper-moving", "--controller", controller]
    for _ in range(2):  # warm-up: page cache, CPU state after the NumPy loop
        subprocess.run(cmd, stdout=subprocess.DEVNULL, check=True)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run(cmd, stdout=subprocess.DEVNULL, check=True)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=str(HERE.parents[1] / "target/release/excav"))
    ap.add_argument("--repeat", type=int, default=11)
    ap.add_argument("--controllers", default="pd,compliance")
    a = ap.parse_args()
    if not Path(a.bin).exists():
        sys.exit(f"{a.bin} not found: cargo build --release -p excav-cli")
    print("| controller | NumPy loop (s) | NumPy µs/step | excav whole process (ms) | ratio |")
    print("|---|---|---|---|---|")
    for c in a.controllers.split(","):
        p = ref.paper_params("moving", c)
        t0 = time.perf_counter()
        out = ref.run(p, record=False)
        t_ref = time.perf_counter() - t0
        steps = round(70.0 / p.dt)
        t_rs = excav_seconds(a.bin, c, a.repeat)
        print(
            f"| {c} | {t_ref:.2f} | {t_ref / steps * 1e6:.0f} | {t_rs * 1e3:.1f} "
            f"| {t_ref / t_rs:.0f}× |"
        )
        assert out["metrics"]["failures"] >= 0


if __name__ == "__main__":
    main()
