#!/usr/bin/env bash
# Agreement of the lockstep C (excav_lanes.c) with the scalar C (excav_ref.c).
#
#   ./check_lanes.sh            # builds, compares, exits non-zero on disagreement
#
# - --test-math: our sin/cos, atan2, acos, exp against glibc (<= 2 ulp);
# - for pd and compliance, at the paper's depth and at --depth -0.005 (the tip
#   starts above the ground: hundreds of soil entries with the plastic impact,
#   exits, B+K off in stages above the ground):
#   * all lanes identical (--same): every lane's metrics (--precise) against
#     `excav_ref CTRL --precise`;
#   * lanes with K_x (1 + 1e-3 l): lane l against `excav_ref --kx-scale` of it;
#   the -DVMATH=0 build (glibc's calls) must print the same bytes, the
#   builds with our kernels agree to <= 1e-9 relative (failures equal);
#   the FMA build (contraction: other roundings) to <= 1e-6, reported;
#   the -DSPLIT builds (excav_lanes_split*_ISA_wN) must also print the same
#   bytes as excav_lanes_ISA_wN (the same per-lane arithmetic).
# The scalar reference is built into a temporary directory (./excav_ref is
# left as it is); the lockstep binaries are the Makefile's _wN targets.
set -euo pipefail
cd "$(dirname "$0")"
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
CC=${CC:-gcc}
$CC -O3 -o "$TMP/excav_ref" excav_ref.c -lm
AVX2=0
grep -qw avx2 /proc/cpuinfo && AVX2=1
BINS="excav_lanes_libm_sse2_w8 excav_lanes_sse2_w2 excav_lanes_sse2_w4 excav_lanes_sse2_w8"
BINS="$BINS excav_lanes_split_sse2_w4 excav_lanes_split_sse2_w8 excav_lanes_split1_sse2_w8 excav_lanes_split3_sse2_w4"
if [ $AVX2 = 1 ]; then
  BINS="$BINS excav_lanes_libm_avx2_w4 excav_lanes_avx2_w4 excav_lanes_avx2_w8 excav_lanes_avx2_w16"
  BINS="$BINS excav_lanes_split_avx2_w8 excav_lanes_split_avx2_w16 excav_lanes_split1_avx2_w16 excav_lanes_split3_avx2_w16"
  grep -qw fma /proc/cpuinfo && BINS="$BINS excav_lanes_avx2fma_w8"
fi
make -s $BINS CC="$CC"

fail=0
for b in excav_lanes_sse2_w8 $([ $AVX2 = 1 ] && echo excav_lanes_avx2_w8); do
  if ./$b --test-math > "$TMP/math.txt"; then
    echo "ok    $b --test-math: $(tail -1 "$TMP/math.txt")"
  else
    cat "$TMP/math.txt"; echo "FAIL  $b --test-math"; fail=1
  fi
done

# compare FILE_LANES FILE_REF LANE TOL: the full-precision block of LANE
compare() {
  python3 - "$@" <<'EOF'
import sys
lanes, ref, lane, tol = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
def blocks(path):
    out, cur = {}, None
    for line in open(path):
        line = line.rstrip("\n")
        if line.startswith("# lane "):
            cur = int(line.split()[2]); out[cur] = []
        elif cur is None:
            out.setdefault(0, []).append(line)
        else:
            out[cur].append(line)
    return out
got, want = blocks(lanes)[lane], blocks(ref)[0]
if tol == 0.0:
    sys.exit(0 if got == want else 1)
def kv(lines):
    return {k: v for k, v in (l.split("=", 1) for l in lines
                              if "=" in l and " " not in l.split("=", 1)[0])}
g, w = kv(got), kv(want)
if not w or g.keys() != w.keys():
    print("  status / metrics differ:", got[:3], want[:3]); sys.exit(1)
worst = 0.0
for k in w:
    a, b = float(g[k]), float(w[k])
    if k == "failures":
        if a != b:
            print(f"  failures {a:.0f} != {b:.0f}"); sys.exit(1)
        continue
    d = abs(a - b) / max(abs(a), abs(b), 1e-300) if a != b else 0.0
    worst = max(worst, d)
print(f"{worst:.1e}")
sys.exit(0 if worst <= tol else 1)
EOF
}

for depth in 0.15 -0.005; do
  for ctrl in pd compliance; do
    ref0="$TMP/ref_${ctrl}_${depth}_1.txt"
    "$TMP/excav_ref" $ctrl --precise --depth $depth > "$ref0" || true
    for b in $BINS; do
      w=${b##*_w}
      tol=1e-9
      case $b in *libm*) tol=0 ;; *fma*) tol=1e-6 ;; esac
      for mode in same scaled; do
        out="$TMP/$b.$ctrl.$depth.$mode.txt"
        if [ $mode = same ]; then
          ./$b $ctrl --precise --depth $depth --same --all > "$out" || true
        else
          ./$b $ctrl --precise --depth $depth --all > "$out" || true
        fi
        worst=0; bad=0
        for ((l = 0; l < w; l++)); do
          ref=$ref0
          if [ $mode = scaled ]; then
            s=$(grep "^# lane $l " "$out" | sed 's/.*kx_scale=//')
            ref="$TMP/ref_${ctrl}_${depth}_$s.txt"
            [ -f "$ref" ] || "$TMP/excav_ref" $ctrl --precise --depth $depth --kx-scale $s > "$ref" || true
          fi
          if r=$(compare "$out" "$ref" $l $tol); then
            [ -n "$r" ] && worst=$(python3 -c "print(max($worst, $r))")
          else
            echo "  lane $l: $r"; bad=1
          fi
        done
        what="max rel diff $worst"; [ "$tol" = 0 ] && what="same bytes"
        # a SPLIT build must print the bytes of the same ISA and W without SPLIT
        case $b in *_split*)
          base=excav_lanes_${b#excav_lanes_split*_}
          make -s $base CC="$CC"
          if [ $mode = same ]; then
            ./$base $ctrl --precise --depth $depth --same --all > "$TMP/base.txt" || true
          else
            ./$base $ctrl --precise --depth $depth --all > "$TMP/base.txt" || true
          fi
          if cmp -s "$out" "$TMP/base.txt"; then
            what="$what; same bytes as $base"
          else
            echo "  differs from $base"; bad=1
          fi ;;
        esac
        if [ $bad = 0 ]; then
          printf "ok    %-28s %-10s depth %-6s %-6s %2d lanes: %s\n" $b $ctrl $depth $mode $w "$what"
        else
          printf "FAIL  %-28s %-10s depth %-6s %-6s (tolerance %s)\n" $b $ctrl $depth $mode $tol
          fail=1
        fi
      done
    done
  done
done
[ $fail = 0 ] && echo "all agree" || echo "DISAGREEMENT"
exit $fail
