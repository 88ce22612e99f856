#!/usr/bin/env python3
"""Check excav_ref (the C yardstick) against the Rust simulator's reference outputs.

For each controller (pd, compliance) this runs `excav_ref CTRL --csv TMP`,
and compares with DATA/moving_CTRL.csv (one row per control step, written by
`excav run --scenario paper-moving --controller CTRL --csv ...`) and with
DATA/moving_CTRL.txt (the CLI's printed metrics):

  * max |diff| of q (q1..q3), qd (qd1..qd3), tip (tip_x, tip_y), f (f_x, f_y)
    over all 70,001 rows, and the step where each is largest;
  * the failure count: the C metrics vs the Rust metrics and the last entry of
    the Rust CSV's `failures` column (whose steps are listed);
  * every metric both print, compared as printed (same precision).

Targets: <= 1e-9 on q and tip, <= 1e-6 N on f, equal failures, equal metrics.
Exit status 0 if all are met.

Usage: python3 check.py [--bin ./excav_ref] [--data /tmp/cref_data]
                        [--python-csv-dir DIR]   # also compare with reference_loop.py CSVs
                        [--entry]                # also run reference_loop.py --depth -0.005

--entry exercises the paths paper-moving never takes (the tip starts 5 mm above
the ground: plastic impact at each entry, B+K off in stages above the ground,
hundreds of entries and exits) against reference_loop.py itself (~40 s).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
TOL = {"q": 1e-9, "tip": 1e-9, "f": 1e-6}
GROUPS = {
    "q": ["q1", "q2", "q3"],
    "qd": ["qd1", "qd2", "qd3"],
    "tip": ["tip_x", "tip_y"],
    "f": ["f_x", "f_y"],
}
METRICS = ["status", "max_depth_err", "rms_depth_err", "final_x_err", "peak_force_x",
           "peak_force_y", "failures", "max_x_f", "max_y_f", "joint_work"]


def load_csv(path: str):
    with open(path) as f:
        header = f.readline().strip().split(",")
    rows = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {n: rows[:, i] for i, n in enumerate(header)}


def parse_metrics(text: str) -> dict:
    """`name   value unit ...` lines -> {name: value string as printed}."""
    m = {}
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and not line.startswith("#"):
            m[parts[0]] = parts[1]
    return m


def compare(ours: dict, ref: dict, label: str) -> bool:
    ok = True
    n = min(len(ours["t_s"]), len(ref["t_s"]))
    if len(ours["t_s"]) != len(ref["t_s"]):
        print(f"  {label}: row counts differ: {len(ours['t_s'])} vs {len(ref['t_s'])}")
        ok = False
    dt = np.max(np.abs(ours["t_s"][:n] - ref["t_s"][:n]))
    print(f"  {label}: {n} rows, max |dt_s| = {dt:.3g}")
    for g, cols in GROUPS.items():
        worst, where, col_w = 0.0, 0, cols[0]
        for c in cols:
            d = np.abs(ours[c][:n] - ref[c][:n])
            i = int(np.argmax(d))
            if d[i] > worst or np.isnan(d[i]):
                worst, where, col_w = float(d[i]), i, c
        tol = TOL.get(g)
        verdict = "" if tol is None else ("ok" if worst <= tol else f"FAIL (> {tol:g})")
        print(f"    max |d {g:<3}| = {worst:.3e}  ({col_w}, step {where})  {verdict}")
        if tol is not None and not worst <= tol:
            ok = False
    return ok


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default=os.path.join(HERE, "excav_ref"))
    ap.add_argument("--data", default="/tmp/cref_data")
    ap.add_argument("--python-csv-dir", default=None,
                    help="directory with py_pd.csv / py_compliance.csv from "
                         "reference_loop.py --csv (optional extra comparison)")
    ap.add_argument("--entry", action="store_true",
                    help="also compare --depth -0.005 (soil entry/exit) with reference_loop.py")
    a = ap.parse_args(argv)

    all_ok = True
    with tempfile.TemporaryDirectory() as tmp:
        for ctrl in ["pd", "compliance"]:
            print(f"== paper-moving / {ctrl}")
            csv = os.path.join(tmp, f"c_{ctrl}.csv")
            res = subprocess.run([a.bin, ctrl, "--csv", csv], capture_output=True, text=True)
            if res.returncode != 0:
                print(res.stdout, res.stderr)
                all_ok = False
                continue
            ours = load_csv(csv)
            ref = load_csv(os.path.join(a.data, f"moving_{ctrl}.csv"))
            all_ok &= compare(ours, ref, "vs Rust CSV")

            # failures
            m_c = parse_metrics(res.stdout)
            with open(os.path.join(a.data, f"moving_{ctrl}.txt")) as f:
                m_r = parse_metrics(f.read())
            f_csv = int(ref["failures"][-1])
            steps_r = (np.nonzero(np.diff(ref["failures"]))[0] + 1).tolist()
            fails_ok = int(m_c["failures"]) == f_csv == int(m_r["failures"])
            print(f"    failures: C {m_c['failures']}, Rust metrics {m_r['failures']}, "
                  f"Rust CSV {f_csv} (at steps {steps_r})  {'ok' if fails_ok else 'FAIL'}")
            all_ok &= fails_ok

            # metrics as printed
            bad = []
            for k in METRICS:
                if m_c.get(k) != m_r.get(k):
                    bad.append(f"{k}: C {m_c.get(k)} vs Rust {m_r.get(k)}")
            if bad:
                print("    metrics differ: " + "; ".join(bad))
                all_ok = False
            else:
                print(f"    metrics equal as printed: "
                      + ", ".join(f"{k}={m_c[k]}" for k in METRICS[1:]))

            if a.python_csv_dir:
                p = os.path.join(a.python_csv_dir, f"py_{ctrl}.csv")
                if os.path.exists(p):
                    compare(ours, load_csv(p), "vs reference_loop.py CSV (info)")
                    compare(load_csv(p), ref, "reference_loop.py vs Rust (info)")
        if a.entry:
            ref_py = os.path.join(HERE, "..", "python", "reference_loop.py")
            procs = {}
            for ctrl in ["pd", "compliance"]:
                pcsv = os.path.join(tmp, f"pe_{ctrl}.csv")
                procs[ctrl] = (pcsv, subprocess.Popen(
                    [sys.executable, ref_py, "--setpoint", "moving", "--controller", ctrl,
                     "--depth", "-0.005", "--csv", pcsv], stdout=subprocess.PIPE, text=True))
            for ctrl in ["pd", "compliance"]:
                print(f"== entry/exit (depth -0.005) / {ctrl} vs reference_loop.py")
                pcsv, proc = procs[ctrl]
                pj = proc.communicate()[0]
                ccsv = os.path.join(tmp, f"ce_{ctrl}.csv")
                res = subprocess.run([a.bin, ctrl, "--depth", "-0.005", "--csv", ccsv],
                                     capture_output=True, text=True)
                if proc.returncode != 0 or res.returncode != 0:
                    print("    run failed")
                    all_ok = False
                    continue
                pref = load_csv(pcsv)
                trans = int(np.sum(np.abs(np.diff(pref["in_soil"]))))
                print(f"    {trans} entries + exits in the reference run")
                all_ok &= compare(load_csv(ccsv), pref, "vs reference_loop.py")
                import json
                fp = json.loads(pj)["failures"]
                fc = int(parse_metrics(res.stdout)["failures"])
                print(f"    failures: C {fc}, reference_loop.py {fp}  {'ok' if fc == fp else 'FAIL'}")
                all_ok &= fc == fp
    print("ALL OK" if all_ok else "SOME CHECKS FAILED")
    return 0 if all_ok else 1


if __name__ == "__main__":
    sys.exit(main())
