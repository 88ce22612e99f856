#!/usr/bin/env bash
# Writes the seed corpora of the fuzz targets from the built-ins
# (docs/reliability.md "Fuzzing"): `excav scenario show` of every built-in,
# small scenario texts, the .meta sidecars `excav run --csv` writes, typical
# --vary specs and command lines. Usage: bash fuzz/seed.sh [path/to/excav]
set -euo pipefail
cd "$(dirname "$0")"
excav=${1:-../target/debug/excav}
c=corpus
mkdir -p "$c/scenario" "$c/meta" "$c/vary" "$c/cli_args"
builtins=$("$excav" scenario list | awk '{print $1}')

# scenario: every built-in in full, then short texts on top of each.
for b in $builtins; do
  "$excav" scenario show "$b" >"$c/scenario/show-$b"
  printf 'base = %s\n' "$b" >"$c/scenario/base-$b"
done
i=0
while IFS= read -r line; do
  i=$((i + 1))
  printf '%b' "$line" >"$c/scenario/seed-$(printf %02d $i)"
done <<'LINES'
sim.substeps = auto\n
sim.dt = 0.002\nsim.substeps = 2\n
base = paper-fixed\ncontrol.controller = pd\n
control.controller = adaptive\ncontrol.adaptive.adapt = false\n
control.controller = external\n
soil.sizing = zelenin\nsoil.zelenin.blows = 4\n
soil.model = fee\nsoil.fee.cohesion = 2000\n
soil.layers = 2\nsoil.layer1.top = 0.05\nsoil.layer2.top = 0.1\n
soil.rock = true\nsoil.rock.x_min = 0.6\nsoil.rock.x_max = 0.65\n
soil.field.std = 0.3\nsoil.field.length = 0.02\n
soil.surface = 0.3, 0, 0.8, -0.05, 1.2, 0\nsoil.carve = true\n
path.passes = 3\npath.transfer = 4\n
path.elbow = down\n
arm.torque_limit = 500, 500, 200\narm.motor_tau = 0.01\n
sensor.noise_std_x = 2\nsensor.rate_hz = 200\nsensor.bandwidth_hz = 50\n
\xef\xbb\xbf# with a byte-order mark\nsoil.k_x = 1500 # per metre\n
meta.excav_version = 0.1.0\nmeta.every = 10\n\nbase = two-pass\n
path.duration = 1\npath.hold = 0\n
LINES

# meta: the sidecars of real runs (short, rows every 1000 steps).
tmp=$(mktemp -d)
for b in $builtins; do
  "$excav" run --scenario "$b" --csv "$tmp/$b.csv" --every 1000 >/dev/null || true
  cp "$tmp/$b.csv.meta" "$c/meta/run-$b.meta"
done
"$excav" run --scenario paper-fixed --controller pd --set path.duration=2 --set path.hold=0 \
  --csv "$tmp/pd.csv" --every 3 >/dev/null
cp "$tmp/pd.csv.meta" "$c/meta/run-pd-short.meta"
rm -rf "$tmp"
# ... and hand-made sidecars: odd meta lines, a bad meta.every, meta only.
printf 'meta.every = 0\nbase = paper-fixed\n' >"$c/meta/every-0.meta"
printf 'meta.every = 10 # rows\nmeta.command = excav run --set a=b\nsoil.k_x = 3\n' >"$c/meta/comment.meta"
printf '\xef\xbb\xbfmeta.excav_version = 0.1.0\nmeta.controller = pd\n' >"$c/meta/bom-meta-only.meta"
printf 'meta. = \nmeta.x=\n  meta.y = = z\nsim.dt = 0.001\n' >"$c/meta/odd-keys.meta"
for f in "$c"/scenario/seed-*; do
  cp "$f" "$c/meta/scenario-$(basename "$f")"
done

# vary: the default set and the grammar's forms.
i=0
for v in 'soil.k_x=*uniform(0.7,1.3)' 'soil.k_y=*uniform(0.7, 1.3)' 'soil.b_x=normal(3000,300)' \
  'soil.m_x=lognormal(0,0.25)' 'sensor.noise_std_x=choice(0,1,2,5)' \
  'control.controller=choice(pd,compliance)' 'soil.setpoint=choice(fixed,moving)' \
  'path.depth=0.12' 'soil.s_dist_offset=*normal(1,0.1)' 'arm.gravity=uniform(9,10.5)' \
  'soil.field.seed=choice(1,2,3)' 'sim.substeps=choice(1,2,auto)' 'soil.k_x = * 1.5'; do
  i=$((i + 1))
  printf '%s' "$v" >"$c/vary/seed-$(printf %02d $i)"
done

# cli_args: NUL-separated arguments after `excav`.
i=0
while IFS= read -r line; do
  i=$((i + 1))
  printf '%s' "$line" | tr '|' '\0' >"$c/cli_args/seed-$(printf %02d $i)"
done <<'LINES'
run
run|--scenario|paper-fixed|--controller|pd
run|--set|soil.k_x=2000|--set|sim.substeps=auto|--csv|out.csv|--every|10
run|--mcap|dig.mcap|--mcap-every|5|--mcap-start|2026-12-18T09:00:00Z
run|--scenario=layered-rock|--every=100
scenario|list
scenario|show|two-pass|--set|path.passes=3
scenario|show|paper-moving|--set=control.controller=adaptive
paper|--csv-dir|out|--every|10|--set|sim.dt=0.002
sweep|--samples|20|--seed|7|--threads|1|--lanes|4
sweep|--vary|soil.k_x=*uniform(0.5,1.5)|--vary|sensor.noise_std_x=choice(0,2)|--by|sensor.noise_std_x
sweep|--controllers|pd,compliance,adaptive|--range|0..10|--csv|s.csv|--quiet
sweep|--scenario|paper-fixed|--set|soil.k_y=1e4|--progress|--lanes|auto
help|sweep
--version
-h
run|--help
LINES
echo "seeds: $(find "$c" -type f | wc -l) files"
