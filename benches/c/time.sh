#!/usr/bin/env bash
# Timings of the C yardstick: whole-process wall time of `./excav_ref CTRL`
# (median and min of RUNS runs, `date +%s%N` around each process) and the
# in-process figure of `--bench RUNS` (median ns per control step after one
# warm-up run), for the -O3 and the -O3 -march=native builds.
#   ./time.sh [RUNS]        (default 21)
set -euo pipefail
cd "$(dirname "$0")"
RUNS=${1:-21}
make -s excav_ref excav_ref_native

median_min() { sort -n | awk '{a[NR]=$1} END {m = (NR % 2) ? a[(NR+1)/2] : (a[NR/2] + a[NR/2+1]) / 2;
  printf "median %.2f ms  (min %.2f, max %.2f, n %d)", m / 1e6, a[1] / 1e6, a[NR] / 1e6, NR}'; }

echo "host: $(nproc) cpu, load $(cut -d' ' -f1-3 /proc/loadavg), $(gcc --version | head -1)"
for bin in excav_ref excav_ref_native; do
  for ctrl in pd compliance; do
    ./$bin $ctrl > /dev/null   # warm the page cache
    for ((i = 0; i < RUNS; i++)); do
      t0=$(date +%s%N); ./$bin $ctrl > /dev/null; t1=$(date +%s%N)
      echo $((t1 - t0))
    done | { printf "%-17s %-10s process: " "$bin" "$ctrl"; median_min; echo; }
    ./$bin $ctrl --bench "$RUNS" | awk -v b="$bin" -v c="$ctrl" '/^bench/ {
      sub(/^bench +/, ""); printf "%-17s %-10s in-process: %s\n", b, c, $0 }'
  done
done
