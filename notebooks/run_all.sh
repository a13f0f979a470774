#!/usr/bin/env bash
# Executes every notebook in notebooks/ against the outputs of a pipeline run; any cell error fails.
#
#   notebooks/run_all.sh [OUT]
#
# OUT is the output root to read (also taken from $DRILLTWIN_OUT). Without one, the quickstart runs
# into a temporary directory first (the release binary, built if missing). The Python environment is
# a venv under $CARGO_TARGET_DIR (default target/)/nb-venv with notebooks/requirements.txt, reused
# while the requirements are unchanged. Jupyter, IPython and matplotlib get temporary config dirs so
# nothing from ~/.jupyter or ~/.ipython leaks in. Executed copies go to $NB_EXECUTED (default a temp
# dir); the committed notebooks stay without outputs.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
target=${CARGO_TARGET_DIR:-$root/target}
venv=$target/nb-venv
python=${PYTHON:-python3.11}
command -v "$python" >/dev/null || python=python3

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

stamp=$venv/.requirements.sha256
want=$(sha256sum notebooks/requirements.txt | cut -d' ' -f1)
if [[ ! -x $venv/bin/python || ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
    echo "notebooks: creating $venv"
    rm -rf "$venv"
    "$python" -m venv "$venv"
    "$venv/bin/pip" install --quiet -r notebooks/requirements.txt
    echo "$want" > "$stamp"
fi

out=${1:-${DRILLTWIN_OUT:-}}
if [[ -z $out ]]; then
    out=$work/out
    bin=$target/release/drilltwin
    [[ -x $bin ]] || cargo build --release --locked
    echo "notebooks: running the quickstart into $out"
    "$bin" --quiet --out "$out" run
fi
[[ -d $out ]] || { echo "notebooks: output root $out does not exist" >&2; exit 2; }
export DRILLTWIN_OUT
DRILLTWIN_OUT=$(cd "$out" && pwd)

export JUPYTER_CONFIG_DIR=$work/jupyter-config IPYTHONDIR=$work/ipython JUPYTER_DATA_DIR=$work/jupyter-data
export MPLCONFIGDIR=$work/matplotlib JUPYTER_RUNTIME_DIR=$work/jupyter-runtime MPLBACKEND=module://matplotlib_inline.backend_inline
mkdir -p "$JUPYTER_CONFIG_DIR" "$IPYTHONDIR" "$JUPYTER_DATA_DIR" "$MPLCONFIGDIR" "$JUPYTER_RUNTIME_DIR"
executed=${NB_EXECUTED:-$work/executed}
mkdir -p "$executed"

failed=0
passed=0
for nb in notebooks/*.ipynb; do
    t0=$(date +%s.%N)
    if "$venv/bin/jupyter" nbconvert --to notebook --execute --ExecutePreprocessor.timeout=300 \
        --output-dir "$executed" "$nb" > "$work/nbconvert.log" 2>&1; then
        passed=$((passed + 1))
        printf 'notebooks: %-34s ok   %6.1f s\n' "$(basename "$nb")" "$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')"
    else
        failed=$((failed + 1))
        printf 'notebooks: %-34s FAILED\n' "$(basename "$nb")"
        cat "$work/nbconvert.log" >&2
    fi
done
echo "notebooks: $passed passed, $failed failed"
[[ $failed -eq 0 ]]
