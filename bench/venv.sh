# Sourced by the bench/*_peer.sh scripts. `bench_venv VENV PKG==VER...` makes sure VENV exists
# and holds the given pinned packages, every time: the scripts share bench/.venv, and a venv
# created by one script must still get the packages of the others (pip skips what is already
# installed at that version).
bench_venv() {
    local venv="$1"
    shift
    if [ ! -x "$venv/bin/python" ]; then
        local python
        python="$(command -v python3.11 || command -v python3)"
        "$python" -m venv "$venv"
    fi
    "$venv/bin/pip" install --quiet --disable-pip-version-check "$@"
}
