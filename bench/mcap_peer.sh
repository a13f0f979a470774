#!/usr/bin/env bash
# Rust vs Python (mcap PyPI package) MCAP read throughput on one synthetic
# JSON recording (zstd chunks). Works from any crate that has the
# mcap_read_bench example:
#   MCAP_BENCH_MANIFEST=/path/to/Cargo.toml bench/mcap_peer.sh
# Env: MCAP_BENCH_MESSAGES (default 1000000), MCAP_BENCH_FILE, MCAP_BENCH_REPEAT (default 3),
#      MCAP_BENCH_ENCODING (json | cdr; default json; cdr = std_msgs/msg/Float64).
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
MANIFEST="${MCAP_BENCH_MANIFEST:-${1:-$HERE/../Cargo.toml}}"
N="${MCAP_BENCH_MESSAGES:-1000000}"
REPEAT="${MCAP_BENCH_REPEAT:-3}"
ENCODING="${MCAP_BENCH_ENCODING:-json}"
FILE="${MCAP_BENCH_FILE:-$HERE/.data/bench_${ENCODING}_zstd_${N}.mcap}"
VENV="$HERE/.venv"

# shellcheck source=bench/venv.sh
. "$HERE/venv.sh"
bench_venv "$VENV" mcap==1.6.0 zstandard==0.26.0 lz4==4.4.5
PY="$VENV/bin/python"
mkdir -p "$(dirname "$FILE")"
if [ ! -s "$FILE" ]; then
  echo "generating $FILE ($N messages)..." >&2
  "$PY" "$HERE/mcap_peer.py" generate "$FILE" --messages "$N" --channels 5 --encoding "$ENCODING"
fi

echo "host: $(nproc) cores, $(lscpu | grep 'Model name' | sed 's/.*: *//')" >&2
PY_JSON="$("$PY" "$HERE/mcap_peer.py" read "$FILE" --repeat "$REPEAT")"
cargo build --quiet --release --manifest-path "$MANIFEST" --example mcap_read_bench --example mcap_crate_read
# JSON files use bench/mcap_bench_mapping.toml (field `value`, with unit conversions);
# CDR files use the example's automatic Float64 `data` mapping.
MAPPING_ARG=()
[ "$ENCODING" = json ] && MAPPING_ARG=("$HERE/mcap_bench_mapping.toml")
RS_JSON="$(cargo run --quiet --release --manifest-path "$MANIFEST" --example mcap_read_bench -- "$FILE" "${MAPPING_ARG[@]}" --repeat "$REPEAT")"
# The mcap crate's own MessageStream: the stream alone, then with the payloads decoded.
CRATE_JSON="$(cargo run --quiet --release --manifest-path "$MANIFEST" --example mcap_crate_read -- "$FILE" --repeat "$REPEAT")"
echo "$PY_JSON"
echo "$RS_JSON"
echo "$CRATE_JSON"
"$PY" - "$PY_JSON" "$RS_JSON" "$CRATE_JSON" <<'PYEOF'
import json, sys
p, r = json.loads(sys.argv[1]), json.loads(sys.argv[2])
plain, decoded = (json.loads(line) for line in sys.argv[3].splitlines())
assert p["messages_decoded"] == r["messages_decoded"] == decoded["messages"], (p, r, decoded)
print(json.dumps({"python_messages_per_s": p["messages_per_s"], "rust_messages_per_s": r["messages_per_s"],
                  "mcap_crate_stream_messages_per_s": plain["messages_per_s"],
                  "mcap_crate_decoded_messages_per_s": decoded["messages_per_s"],
                  "ratio_rust_over_python": round(r["messages_per_s"] / p["messages_per_s"], 2),
                  "ratio_rust_over_mcap_crate_stream": round(r["messages_per_s"] / plain["messages_per_s"], 2),
                  "ratio_rust_over_mcap_crate_decoded": round(r["messages_per_s"] / decoded["messages_per_s"], 2)}))
PYEOF
