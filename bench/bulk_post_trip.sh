#!/usr/bin/env bash
# Bulk post-trip benchmark: 1,000 distinct one-minute recordings, ingest → classify → life.
#
#   bench/bulk_post_trip.sh            # builds the release binary, generates the data once
#
# Env: BULK_DIR (default bench/.data/bulk), BULK_FILES (default 1000, a multiple of 10),
#      BULK_TRIPS (default 10), BULK_SECONDS (recorded seconds per file, default 60),
#      BULK_THREADS (default: all cores).
#
# Data: the quickstart trains the models and the damage-rate database (BULK_DIR/train). One
# simulated run per lab-rig scenario (10 runs, 1 s warm-up + BULK_SECONDS recorded, 1 kHz, seeded
# sensor noise) is exported BULK_FILES/10 times with `drilltwin export-mcap --epoch-ns`, each time
# with another start time, so every file is distinct (its log times differ) while the signals are
# realistic; the exports are spread over BULK_TRIPS trip directories (rec/<trip>/eNNN-<run>.mcap).
# Then, with the post-trip stages of pipelines/post_trip.toml pointed at rec/ (mapping
# datasets/mappings/drilltwin_export.toml, 1 kHz grid):
#   1. fresh run;
#   2. rerun, nothing changed (the runner's cache: every stage cached);
#   3. forced rerun (--force), nothing changed: ingest reruns but reuses every file's rows;
#   4. rerun after 10 files were rewritten with new content (a re-export at another epoch):
#      ingest parses those 10 and reuses the rest; classify and life rerun.
# Prints wall time, files/s and MB/s (input bytes / wall) per run, and the per-stage summary.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO="$(cd "$HERE/.." && pwd)"
DIR="${BULK_DIR:-$HERE/.data/bulk}"
FILES="${BULK_FILES:-1000}"
TRIPS="${BULK_TRIPS:-10}"
SECONDS_PER_FILE="${BULK_SECONDS:-60}"
THREADS=()
[ -n "${BULK_THREADS:-}" ] && THREADS=(--threads "$BULK_THREADS")
EPOCHS=$((FILES / 10))
BASE_EPOCH_NS=1704067200000000000 # 2024-01-01T00:00:00Z
HOUR_NS=3600000000000

cargo build --quiet --release --manifest-path "$REPO/Cargo.toml"
BIN="${CARGO_TARGET_DIR:-$REPO/target}/release/drilltwin"
mkdir -p "$DIR"
cd "$DIR"
echo "host: $(nproc) cores, $(lscpu | grep 'Model name' | sed 's/.*: *//'), load: $(cut -d' ' -f1-3 /proc/loadavg)" >&2

now() { date +%s.%N; }
elapsed() { echo "$(now) - $1" | bc -l; }

if [ ! -d train/models ]; then
  echo "training (quickstart) into $DIR/train ..." >&2
  "$BIN" -q --out train run >/dev/null
fi

cat >sim.toml <<EOF
[pipeline]
name = "bulk_simulate"
seed = 7

[stages.simulate]
string = "$REPO/datasets/strings/lab_rig.toml"
scenarios = "$REPO/datasets/scenarios/lab_rig.toml"
runs_per_scenario = 1
warmup_s = 1.0
duration_s = $SECONDS_PER_FILE.0
sample_rate_hz = 1000.0
locations = ["bit_sub", "coupling", "pipe_mid"]
[stages.simulate.sensor_noise]
motor_current = { gaussian = { std = 0.20 } }
axial_accel = { gaussian = { std = 0.50 } }
rotary_speed = { gaussian = { std = 0.50 } }
hook_load = { gaussian = { std = 20.0 } }
surface_torque = { gaussian = { std = 0.20 } }
EOF
if [ ! -d sim/surface ]; then
  t0=$(now)
  "$BIN" -q --out sim run sim.toml >/dev/null
  echo "simulated 10 runs of ${SECONDS_PER_FILE} s in $(elapsed "$t0") s" >&2
fi

# export epoch j (0-based) into rec/<trip>/eJJJ-<run>.mcap
export_epoch() {
  local j=$1 stamp=$2 trip tmp
  trip=$(printf 'trip%02d' $((j % TRIPS)))
  tmp=$(mktemp -d "$DIR/.export.XXXXXX")
  "$BIN" -q export-mcap --from sim --out "$tmp" --trip x --epoch-ns $((BASE_EPOCH_NS + stamp * HOUR_NS)) >/dev/null
  mkdir -p "rec/$trip"
  for f in "$tmp"/x/*.mcap; do
    mv "$f" "rec/$trip/$(printf 'e%03d' "$j")-$(basename "$f")"
  done
  rm -rf "$tmp"
}

have=$(find rec -name '*.mcap' 2>/dev/null | wc -l || true)
if [ "$have" -ne "$FILES" ]; then
  rm -rf rec
  t0=$(now)
  for ((j = 0; j < EPOCHS; j++)); do export_epoch "$j" "$j"; done
  echo "exported $FILES recordings in $(elapsed "$t0") s" >&2
fi
MB=$(du -sb rec | awk '{printf "%.1f", $1 / 1e6}')
echo "input: $(find rec -name '*.mcap' | wc -l) files, $MB MB, $TRIPS trips" >&2

cat >post.toml <<EOF
[pipeline]
name = "bulk_post_trip"

[stages.ingest]
recordings = "rec"
mapping = "$REPO/datasets/mappings/drilltwin_export.toml"
trip_id = "parent_dir"

[stages.classify]
models_from = "train"
noise = "none"

[stages.life]
models_from = "train"
inventory = "$REPO/datasets/inventory/lab_rig.toml"
samples = 2000
unknown = "conservative"
use_posterior = true
sn_scatter_log10_sd = 0.2
sequence_aware = false
EOF

run() {
  local what=$1
  shift
  local t0 w
  t0=$(now)
  /usr/bin/time -f "peak RSS %M kB, user %U s, sys %S s" -o time.txt "$BIN" "${THREADS[@]}" --out post "$@" run post.toml >summary.txt || true
  w=$(elapsed "$t0")
  echo "== $what: wall $(printf '%.2f' "$w") s, $(echo "$FILES / $w" | bc -l | xargs printf '%.1f') files/s, $(echo "$MB / $w" | bc -l | xargs printf '%.1f') MB/s; $(cat time.txt); load $(cut -d' ' -f1-3 /proc/loadavg)"
  cat summary.txt
}

rm -rf post
run "1. fresh"
run "2. rerun, nothing changed"
run "3. forced rerun, nothing changed" --force
# 10 files get new content: epoch 0's exports (trip00) re-exported 1000 h later.
export_epoch 0 1000
run "4. rerun after rewriting 10 files"
