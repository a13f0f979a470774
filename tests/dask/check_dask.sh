#!/usr/bin/env bash
# The Dask check of issue 8: a local Dask scheduler and two workers (127.0.0.1 only) process a batch
# through pipelines/dask_bulk.py (a small lab-rig sweep and a directory of recordings, sharded 3
# ways), and the merged datasets must equal a single-machine run of the same pipeline (tables and
# manifest content hashes, tests/dask/compare.py). Then the batch runs again and one worker is
# killed (SIGKILL) once shard tasks are running: Dask reschedules its task and the results must
# still be equal.
#
#   tests/dask/check_dask.sh QUICKSTART_OUT
#
# QUICKSTART_OUT is a quickstart output root (`drilltwin run --out QUICKSTART_OUT`): its exported
# MCAP recordings (mcap/quickstart/) are the batch's recordings, and its models classify them.
# The Python environment is a venv under $CARGO_TARGET_DIR (default target/)/dask-venv with
# tests/dask/requirements.txt, reused while the requirements are unchanged. Ports are picked by the
# scheduler (port 0) and read from its scheduler file, so parallel runs do not clash; every process
# started here is ended on exit.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
target=${CARGO_TARGET_DIR:-$root/target}
bin=$target/release/drilltwin
qs_out=$(realpath "${1:?usage: tests/dask/check_dask.sh QUICKSTART_OUT}")
[[ -x $bin ]] || { echo "check_dask: $bin missing (cargo build --release)" >&2; exit 2; }
[[ -d $qs_out/mcap/quickstart ]] || { echo "check_dask: $qs_out/mcap/quickstart missing" >&2; exit 2; }

venv=$target/dask-venv
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null || python=python3
stamp=$venv/.requirements.sha256
want=$(sha256sum tests/dask/requirements.txt | cut -d' ' -f1)
if [[ ! -x $venv/bin/python || ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
    echo "check_dask: creating $venv"
    rm -rf "$venv"
    "$python" -m venv "$venv"
    "$venv/bin/pip" install --quiet --disable-pip-version-check -r tests/dask/requirements.txt
    echo "$want" > "$stamp"
fi
py=$venv/bin/python

work=$(mktemp -d)
pids=()
cleanup() {
    for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
    for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
    rm -rf "$work" 2>/dev/null || { sleep 1; rm -rf "$work"; }
}
trap cleanup EXIT
export DASK_CONFIG="$work/dask-config"          # no ~/.config/dask leaks in
export DASK_DISTRIBUTED__WORKER__DAEMON=False   # workers start drilltwin subprocesses

# The batch: the quickstart's recordings plus one corrupt file (a failed item, exit code 1).
rec=$work/recordings
mkdir -p "$rec/trip_a"
cp "$qs_out"/mcap/quickstart/*.mcap "$rec/trip_a/"
head -c 300 "$(ls "$qs_out"/mcap/quickstart/*.mcap | head -1)" > "$rec/trip_a/truncated.mcap"
pipeline=$work/batch.toml
sed -e "s#@RECORDINGS@#$rec#" -e "s#@MODELS@#$qs_out#" tests/dask/batch.toml.in > "$pipeline"

echo "check_dask: single-machine run"
set +e
"$bin" --quiet --threads 1 --out "$work/single" run "$pipeline" --no-report
single_rc=$?
set -e
echo "check_dask: single run exit $single_rc"
[[ $single_rc == 1 ]] || { echo "check_dask: expected exit 1 (one corrupt recording)" >&2; exit 1; }

"$venv/bin/dask" scheduler --host 127.0.0.1 --port 0 --no-dashboard --scheduler-file "$work/scheduler.json" \
    > "$work/scheduler.log" 2>&1 &
pids+=($!)
for _ in $(seq 100); do [[ -s $work/scheduler.json ]] && break; sleep 0.1; done
address=$("$py" -c 'import json,sys; print(json.load(open(sys.argv[1]))["address"])' "$work/scheduler.json")
echo "check_dask: scheduler at $address"
case $address in tcp://127.0.0.1:*) ;; *) echo "check_dask: scheduler not on 127.0.0.1" >&2; exit 1;; esac

worker_pids=()
start_worker() {
    # --no-nanny: the worker is this process, so killing it loses the worker for good.
    "$venv/bin/dask" worker "$address" --host 127.0.0.1 --nthreads 1 --no-nanny --no-dashboard \
        --name "w$1" > "$work/worker$1.log" 2>&1 &
    pids+=($!)
    worker_pids+=($!)
}
start_worker 1
start_worker 2
"$py" - "$address" <<'EOF'
import sys
from dask.distributed import Client
with Client(sys.argv[1], timeout="30s") as c:
    c.wait_for_workers(2, timeout=60)
EOF

driver() {  # driver ROOT: pipelines/dask_bulk.py on the two workers, 3 shards
    "$py" pipelines/dask_bulk.py "$pipeline" --root "$1" --shards 3 --scheduler "$address" \
        --drilltwin "$bin" --threads 1 --retries 2
}
check_rc() {
    echo "check_dask: driver exit $1"
    [[ $1 == "$single_rc" ]] || { echo "check_dask: driver exit $1, single run $single_rc" >&2; exit 1; }
}

echo "check_dask: batch on 2 workers"
set +e
driver "$work/batch1"
rc=$?
set -e
check_rc $rc
"$py" tests/dask/compare.py "$work/single" "$work/batch1/merged"

echo "check_dask: batch again, one worker killed mid-batch"
driver "$work/batch2" > "$work/batch2.log" 2>&1 &
driver_pid=$!
pids+=($driver_pid)
# Both workers busy (one shard's temporary directory each) means the one killed holds a running task.
n=0
for _ in $(seq 1200); do
    n=$(find "$work/batch2/shards" -maxdepth 1 -name '.*.tmp-*' 2>/dev/null | wc -l || true)
    [[ $n -ge 2 ]] && break
    sleep 0.05
done
[[ $n -ge 2 ]] || { cat "$work/batch2.log"; echo "check_dask: shard tasks did not start" >&2; exit 1; }
kill -9 "${worker_pids[0]}"
echo "check_dask: killed worker w1 (pid ${worker_pids[0]}) while both workers ran a shard task"
set +e
wait "$driver_pid"
rc=$?
set -e
cat "$work/batch2.log"
check_rc $rc
# The scheduler saw the worker go (and so rescheduled the task it held).
grep -i "remove worker" "$work/scheduler.log" | grep -q "w1" \
    || { cat "$work/scheduler.log"; echo "check_dask: the scheduler did not notice the killed worker" >&2; exit 1; }
"$py" tests/dask/compare.py "$work/single" "$work/batch2/merged"
echo "check_dask: ok"
