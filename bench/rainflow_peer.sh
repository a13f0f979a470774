#!/usr/bin/env bash
# Compare the Rust rainflow counter with the Python `rainflow` and `fatpack` packages on the same
# seeded 1e7-sample random walk.
#
# Usage: bench/rainflow_peer.sh [MANIFEST_PATH]
#   MANIFEST_PATH (or $RAINFLOW_MANIFEST) is the Cargo.toml of the crate holding the
#   `rainflow_throughput` example; defaults to the crate this script lives in.
#   $RAINFLOW_CARGO overrides the cargo command (default: cargo); $RAINFLOW_SAMPLES the length;
#   $RAINFLOW_VENV the venv location (default: bench/.venv next to this script).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
manifest="${1:-${RAINFLOW_MANIFEST:-$here/../Cargo.toml}}"
venv="${RAINFLOW_VENV:-$here/.venv}"
# shellcheck source=bench/venv.sh
. "$here/venv.sh"
bench_venv "$venv" numpy==2.2.6 rainflow==3.3.0 fatpack==0.7.8
cargo="${RAINFLOW_CARGO:-cargo}"
$cargo build --quiet --release --example rainflow_throughput --manifest-path "$manifest"
exec "$venv/bin/python" "$here/rainflow_peer.py" --manifest "$manifest" --cargo "$cargo" \
  --samples "${RAINFLOW_SAMPLES:-10000000}"
