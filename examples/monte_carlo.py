"""Monte Carlo: PD against nonlinear compliance on 1,000 random soils.

Every soil stiffness, damping and carried mass, and both failure-distance
coefficients, are drawn × uniform(0.7, 1.3) around the paper's moving-set-
point soil (the CLI's default uncertainty), plus the x stiffness drawn
absolutely; each sample runs both controllers on the same soil. Prints the
summary (mean, std, p5, p50, p95 per controller; paired wins), writes the
per-sample CSV (the bytes of ``excav sweep --csv``) and saves plots as PNG.

    pip install "$(echo dist/excav-*.whl)[plot]"        # the built wheel, with numpy and matplotlib
    python examples/monte_carlo.py                       # 1,000 full 70 s digs, all cores
    python examples/monte_carlo.py --samples 100 --short # a quick look
    python examples/monte_carlo.py --processes 4         # on a process pool
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import time
from pathlib import Path

import excav


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--short", action="store_true", help="a 3 s path instead of the paper's 60 s")
    ap.add_argument("--processes", type=int, default=0, help="run on a ProcessPoolExecutor of N workers")
    ap.add_argument("--out", type=Path, default=Path("monte_carlo_out"))
    a = ap.parse_args()

    sc = excav.Scenario.builtin("paper-moving")
    if a.short:
        sc = sc.with_(path__duration=3, path__hold=0.5)
    vary = excav.default_vary()  # every soil K, B, M, S_dist × U(0.7, 1.3)
    vary["soil.k_x"] = excav.Uniform(800, 1600)  # N/m per m of width, drawn absolutely

    t0 = time.monotonic()
    if a.processes:
        with cf.ProcessPoolExecutor(a.processes) as ex:
            res = excav.sweep(sc, vary=vary, samples=a.samples, seed=a.seed, executor=ex)
    else:
        res = excav.sweep(sc, vary=vary, samples=a.samples, seed=a.seed)
    wall = time.monotonic() - t0
    print(f"{a.samples} samples × {len(res.controllers)} controllers in {wall:.1f} s")
    print("varied:", "  ".join(res.vary))

    s = res.summary()
    print(f"\n{'controller':<12} {'metric':<20} {'ok':>5} {'mean':>9} {'std':>9} {'p5':>9} {'p50':>9} {'p95':>9}")
    for c in res.controllers:
        for name, unit, scale in (
            ("max_depth_err", "cm", 100),
            ("rms_depth_err", "cm", 100),
            ("final_x_err", "cm", 100),
            ("peak_force_x", "N", 1),
            ("failures", "", 1),
        ):
            st = s["stats"][c][name]
            label = f"{name} [{unit}]" if unit else name
            print(
                f"{c:<12} {label:<20} {st['n']:>5} "
                + " ".join(f"{st[k] * scale:>9.3f}" for k in ("mean", "std", "p5", "p50", "p95"))
            )
        if s["failures"][c]:
            print(f"{c:<12} failed runs: {s['failures'][c]}")
    base = res.controllers[0]
    for c, per in s["paired"].items():
        p = per["max_depth_err"]
        print(
            f"\n{c} beats {base} on max_depth_err in {100 * p['share_better']:.1f}% of "
            f"{p['pairs']} soils; median improvement {100 * p['median_improvement']:.3f} cm"
        )

    a.out.mkdir(parents=True, exist_ok=True)
    res.write_csv(a.out / "sweep.csv")
    try:
        import matplotlib

        matplotlib.use("Agg")
    except ImportError:
        print("\nmatplotlib is not installed: no plots (pip install matplotlib numpy)")
        return
    excav.plot.sweep_figure(res).savefig(a.out / "sweep.png", dpi=120)
    # The paper's figures for one dig on the median soil of the baseline.
    mid = sorted(range(len(res)), key=lambda i: res[base, "max_depth_err"][i])[len(res) // 2]
    soil = {k: res[k][mid] for k in vary}
    runs = {c: excav.simulate(sc.with_(soil), controller=c, every=10) for c in res.controllers}
    excav.plot.run_figure(runs, title=f"sample {mid}").savefig(a.out / "dig.png", dpi=120)
    print(f"\nwrote {a.out / 'sweep.csv'}, {a.out / 'sweep.png'} and {a.out / 'dig.png'}")


if __name__ == "__main__":
    main()
