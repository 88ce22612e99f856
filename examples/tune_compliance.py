"""Tunes Seraji's compliance gains with a cross-entropy search on random soils.

The policy is the built-in compliance law written in numpy on the force
observation of ``excav.gym.DigVectorEnv`` (``action="accommodation"``, the
PD arm offset by the policy's x_f), one lane per (candidate, soil):

    F̂_k = F̂_{k−1} + (1 − e^{−dt/τ_f}) (F_k − F̂_{k−1})
    x_f = α (F_k − F̂_k) / τ_f + (β0 − β1 sech(β2 F̂_k)) F̂_k,   per axis

Its 8 parameters (α, β0, β1/β0, β2 per axis) start at Table 1's gains; the
search moves log α, log β0, logit(β1/β0) and log β2. The objective is the
mean over the training soils of ``max_depth_err`` (the dig's max |y_tip −
y_des| over the path, m; a failed dig counts 0.1 m) plus ``--force-weight``
× ``peak_force_x`` (default 1e-5 m/N: 100 N weighs as 1 mm; with 0 the
search buys depth accuracy with force, see the F_x column).

On held-out soils (another seed) it prints max_depth_err (p95, mean, max),
final_x_err and peak_force_x for Table 1's and the tuned gains through the
numpy policy and, for reference, for the built-in ``controller="compliance"``
(Table 1) on the same soils, and saves their CDFs of max_depth_err to
``--out`` (if matplotlib is installed). The numpy policy acts one control
period later than the built-in law (an accommodation action applies from the
next command), hence the small gap between the two Table 1 rows.

    python examples/tune_compliance.py            # about a minute on 2 cores
    python examples/tune_compliance.py --duration 60  # the paper's path, ~2.5 min
    python examples/tune_compliance.py --iterations 4 --population 8 --soils 4 --duration 5

The env steps at the control rate (frame_skip 1): the loop x_f(F) is stable
while k·(β·dt_env + α)/τ_f ≲ 0.5, and with Table 1's gains frame_skip 2
still tracks while frame_skip 5 loses the path ("unreachable").
"""

from __future__ import annotations

import argparse
import time
from typing import Dict, Tuple

import numpy as np

import excav
from excav.gym import DigVectorEnv

FORCE_SCALE = 1000.0  # N per unit of the env's force observation
FAILED_DEPTH_ERR = 0.1  # m, a failed dig's objective
KEYS = ("alpha", "beta0", "beta1", "beta2")
REPORT = ("max_depth_err", "final_x_err", "peak_force_x")  # excav metrics: m, m, N


def table1(sc: excav.Scenario) -> Tuple[np.ndarray, float]:
    """Table 1's gains of `sc` in SI as an (4, 2) array (rows KEYS, columns x, y) and τ_f [s]."""
    c = "control.compliance."
    scale = sc.get(c + "gain_scale")  # m per Table 1 unit (mm)
    g = np.array([[sc.get(f"{c}{k}_{ax}") for ax in "xy"] for k in KEYS])
    g[:3] *= scale  # α [m·s/N], β0, β1 [m/N]; β2 stays 1/N
    return g, sc.get(c + "tau_f")


def to_theta(g: np.ndarray) -> np.ndarray:
    """Gains (4, 2) → search coordinates (8,): log α, log β0, logit(β1/β0), log β2."""
    r = g[2] / g[1]
    return np.concatenate([np.log(g[0]), np.log(g[1]), np.log(r / (1 - r)), np.log(g[3])])


def to_gains(theta: np.ndarray) -> np.ndarray:
    """Search coordinates (..., 8) → gains (..., 4, 2)."""
    t = theta.reshape(*theta.shape[:-1], 4, 2)
    b0 = np.exp(t[..., 1, :])
    return np.stack(
        [np.exp(t[..., 0, :]), b0, b0 / (1 + np.exp(-t[..., 2, :])), np.exp(t[..., 3, :])], axis=-2
    )


def soils(sc: excav.Scenario, vary: dict, n: int, seed: int) -> Dict[str, np.ndarray]:
    """The n soils sweep `seed` draws, as per-lane arrays {key: (n,)}."""
    draw = excav.Batch(sc, n, vary=vary, seed=seed)
    return {k: np.array([draw.lane_scenario(i).get(k) for i in range(n)]) for k in vary}


def run(sc: excav.Scenario, gains: np.ndarray, tau_f: float,
        lane_soils: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """The REPORT metrics and "failed" of each lane's dig under the numpy
    compliance law with its gains (gains (n, 4, 2), soils {key: (n,)}); a
    failed dig's max_depth_err is FAILED_DEPTH_ERR."""
    n = len(gains)
    # threads=1: a 1 ms env step is too short to share out (waking a second
    # thread costs more than it saves)
    env = DigVectorEnv(n, sc, frame_skip=1, vary=lane_soils, max_accommodation=0.5,
                       force_scale=FORCE_SCALE, threads=1)
    obs, _ = env.reset(seed=0)
    alpha, b0, b1, b2 = (gains[:, i] for i in range(4))
    c = 1 - np.exp(-env.batch.dt[0] / tau_f)
    f_hat = np.zeros((n, 2))
    out = {k: np.full(n, np.nan) for k in REPORT}
    out["failed"] = np.zeros(n, dtype=bool)
    done = np.zeros(n, dtype=bool)
    while not done.all():
        f = obs[:, 8:10] * FORCE_SCALE
        f_hat += c * (f - f_hat)
        x_f = alpha * (f - f_hat) / tau_f + (b0 - b1 / np.cosh(b2 * f_hat)) * f_hat
        obs, _, terminated, truncated, _ = env.step(x_f)
        ended = (terminated | truncated) & ~done
        if ended.any():  # an ended lane's metrics stay until the next step
            m = env.batch.metrics
            for k in REPORT:
                out[k][ended] = m[k][ended]
            out["failed"][ended] = terminated[ended]
            done |= ended
    out["max_depth_err"][out["failed"]] = FAILED_DEPTH_ERR
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--iterations", type=int, default=12, help="CEM iterations")
    p.add_argument("--population", type=int, default=16, help="candidates per iteration")
    p.add_argument("--soils", type=int, default=8, help="training soils per candidate")
    p.add_argument("--eval-soils", type=int, default=200, help="held-out soils")
    p.add_argument("--seed", type=int, default=1,
                   help="training soils' seed (the held-out soils': seed + 1000)")
    p.add_argument("--duration", type=float, default=20.0, help="path.duration, s")
    p.add_argument("--hold", type=float, default=1.0, help="path.hold, s")
    p.add_argument("--sigma", type=float, default=0.3, help="initial search std (log units)")
    p.add_argument("--force-weight", type=float, default=1e-5,
                   help="m/N: objective += this × peak_force_x (0: depth error alone)")
    p.add_argument("--out", default="tune_compliance.png", help="figure path")
    args = p.parse_args()
    for name in ("population", "soils", "eval_soils"):
        if getattr(args, name) < (4 if name == "population" else 1):
            p.error(f"--{name.replace('_', '-')}: too small, got {getattr(args, name)}")
    t_start = time.perf_counter()

    sc = excav.Scenario.builtin("paper-moving").with_(
        {"path.duration": args.duration, "path.hold": args.hold}
    )
    vary = excav.default_vary()  # every soil coefficient × U(0.7, 1.3)
    g1, tau_f = table1(sc)
    P, S = args.population, args.soils
    train = {k: np.tile(v, P) for k, v in soils(sc, vary, S, args.seed).items()}
    rng = np.random.default_rng(args.seed)
    mean, std = to_theta(g1), np.full(8, args.sigma)
    n_elite = max(2, P // 4)
    print(f"CEM: {args.iterations} iterations x {P} candidates x {S} soils "
          f"({P * S} lanes, {args.duration:g} s + {args.hold:g} s digs)")
    print("objective [mm]: of the mean gains, the best candidate, the elites' mean")
    print(" it      mean      best    elites     s")
    for it in range(args.iterations):
        t0 = time.perf_counter()
        theta = mean + std * rng.standard_normal((P, 8))
        theta[0] = mean  # the current mean is a candidate too
        r = run(sc, np.repeat(to_gains(theta), S, axis=0), tau_f, train)
        err = r["max_depth_err"] + args.force_weight * np.nan_to_num(r["peak_force_x"])
        score = err.reshape(P, S).mean(axis=1)
        elite = theta[np.argsort(score)[:n_elite]]
        mean, std = elite.mean(axis=0), 0.7 * elite.std(axis=0) + 0.3 * std
        print(f"{it:3d}{score[0] * 1e3:10.3f}{score.min() * 1e3:10.3f}"
              f"{np.sort(score)[:n_elite].mean() * 1e3:10.3f}{time.perf_counter() - t0:6.1f}")
    tuned = to_gains(mean)

    E = args.eval_soils
    held_seed = args.seed + 1000
    held = {k: np.tile(v, 2) for k, v in soils(sc, vary, E, held_seed).items()}
    both = run(sc, np.concatenate([np.repeat(g1[None], E, 0), np.repeat(tuned[None], E, 0)]),
               tau_f, held)
    builtin = excav.Batch(sc, E, vary=vary, seed=held_seed, controller="compliance")
    builtin.step(max(builtin.n_steps))
    ref = {k: np.array(builtin.metrics[k]) for k in REPORT}
    ref["failed"] = builtin.status == excav.Batch.FAILED
    ref["max_depth_err"][ref["failed"]] = FAILED_DEPTH_ERR
    results = {"Table 1, numpy policy": {k: v[:E] for k, v in both.items()},
               "tuned, numpy policy": {k: v[E:] for k, v in both.items()},
               "Table 1, built-in": ref}

    print("\ngains (SI: alpha m·s/N, beta0/beta1 m/N, beta2 1/N)")
    print("          " + "".join(f"{k + '_' + ax:>11}" for k in KEYS for ax in "xy"))
    for name, g in (("Table 1", g1), ("tuned", tuned)):
        print(f"{name:<10}" + "".join(f"{g[i, j]:11.3g}" for i in range(4) for j in range(2)))
    print(f"\n{E} held-out soils (seed {held_seed}): max_depth_err [mm] "
          "and, as means, final_x_err [mm] and peak_force_x [N]")
    print(f"{'policy':<24}{'p95':>8}{'mean':>8}{'max':>8}{'x_err':>8}{'F_x':>8}{'failed':>8}")
    for name, r in results.items():
        e = r["max_depth_err"] * 1e3
        print(f"{name:<24}{np.percentile(e, 95):8.3f}{e.mean():8.3f}{e.max():8.3f}"
              f"{np.nanmean(r['final_x_err']) * 1e3:8.1f}{np.nanmean(r['peak_force_x']):8.1f}"
              f"{int(r['failed'].sum()):8d}")
    print(f"\nwall time {time.perf_counter() - t_start:.0f} s")
    plot({k: r["max_depth_err"] for k, r in results.items()}, args.out)


def plot(results: Dict[str, np.ndarray], out: str) -> None:
    """Saves the CDFs of max depth error [mm] of `results` to `out` (needs matplotlib)."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure")
        return
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, v in results.items():
        x = np.sort(v) * 1e3
        ax.step(x, np.arange(1, len(x) + 1) / len(x), where="post", label=name)
    ax.set_xlabel("max depth error over the path [mm]")
    ax.set_ylabel("fraction of held-out soils")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"figure: {out}")


if __name__ == "__main__":
    main()
