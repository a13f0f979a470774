#!/usr/bin/env bash
# Compares the Rust GMM-HMM with hmmlearn 0.3.3 GMMHMM on the issue-5 benchmark shape
# (Q = 4, M = 2, full covariance, D = 3, 40 sequences x 100 samples, exactly 40 EM iterations
# from identical starting parameters), single-threaded.
#
# Usage: bench/hmm_peer.sh [CARGO_MANIFEST]
#   CARGO_MANIFEST (or env HMM_BENCH_MANIFEST): Cargo.toml of the crate that has the
#   `hmm_bench` example; defaults to the crate this script sits in.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
manifest="${1:-${HMM_BENCH_MANIFEST:-$here/../Cargo.toml}}"
venv="$here/.venv"
# shellcheck source=bench/venv.sh
. "$here/venv.sh"
bench_venv "$venv" numpy==2.2.6 hmmlearn==0.3.3
# Single-threaded on both sides: no BLAS/OpenMP threads for numpy/scipy.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 RAYON_NUM_THREADS=1
exec "$venv/bin/python" "$here/hmm_peer.py" --manifest "$manifest" "${@:2}"
