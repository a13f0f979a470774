#!/usr/bin/env bash
# Opens a run report in headless Chromium and checks that it loads without console errors and shows
# its figures; takes a screenshot.
#
#   tests/browser/check_report.sh OUT/report/index.html [SCREENSHOT.png]
#
# Uses Debian's `chromium` (/usr/bin/chromium, or $CHROMIUM). Three checks:
# 1. `--dump-dom` after load, with `--enable-logging=stderr --v=0`: no console message of level
#    ERROR or WARNING ("CONSOLE" lines in the log) and no failed resource load;
# 2. the DOM has every report section, at least one <img>, every <img> has a data: URI source, and
#    the page's inline script counted every figure as decoded (`data-figures-loaded="n/n"`; it
#    also logs a console error per broken figure, caught by step 1);
# 3. `--screenshot` writes a non-empty PNG (default OUT/report/screenshot.png).
# The page is loaded with networking disabled (`--host-resolver-rules`, no proxy), so a reference to
# anything off the page would fail to load and show up as an error.
set -euo pipefail
html=${1:?usage: check_report.sh REPORT.html [SCREENSHOT.png]}
[[ -f $html ]] || { echo "check_report: $html does not exist" >&2; exit 2; }
html=$(cd "$(dirname "$html")" && pwd)/$(basename "$html")
shot=${2:-$(dirname "$html")/screenshot.png}
chromium=${CHROMIUM:-/usr/bin/chromium}
[[ -x $chromium ]] || { echo "check_report: $chromium not found (apt-get install chromium)" >&2; exit 2; }

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
flags=(--headless --no-sandbox --disable-gpu --no-first-run --disable-extensions --disable-sync
    --user-data-dir="$work/profile" --host-resolver-rules="MAP * ~NOTFOUND" --no-proxy-server
    --enable-logging=stderr --v=0 --hide-scrollbars --virtual-time-budget=5000)

"$chromium" "${flags[@]}" --dump-dom "file://$html" > "$work/dom.html" 2> "$work/console.log" || {
    cat "$work/console.log" >&2
    echo "check_report: chromium failed to load the page" >&2
    exit 1
}
problems=0
if grep -E ':CONSOLE[:(]|Uncaught|Failed to load resource|net::ERR_' "$work/console.log" > "$work/errors.log"; then
    echo "check_report: console errors:" >&2
    cat "$work/errors.log" >&2
    problems=$((problems + 1))
fi
for id in run classifier signals stress-history life datasets; do
    if ! grep -q "<section id=\"$id\">" "$work/dom.html"; then
        echo "check_report: section $id missing from the loaded page" >&2
        problems=$((problems + 1))
    fi
done
images=$(grep -o '<img ' "$work/dom.html" | wc -l)
inline=$(grep -o '<img src="data:image/[a-z+]*;base64,' "$work/dom.html" | wc -l)
if [[ $images -eq 0 || $images -ne $inline ]]; then
    echo "check_report: $images images, $inline of them inline data URIs" >&2
    problems=$((problems + 1))
fi
# The page's inline script records how many figures decoded.
if ! grep -q "data-figures-loaded=\"$images/$images\"" "$work/dom.html"; then
    echo "check_report: not every figure decoded: $(grep -o 'data-figures-loaded="[0-9/]*"' "$work/dom.html" || echo 'no count')" >&2
    problems=$((problems + 1))
fi

"$chromium" "${flags[@]}" --window-size=1280,2400 --screenshot="$shot" "file://$html" 2>> "$work/shot.log" || {
    cat "$work/shot.log" >&2
    echo "check_report: screenshot failed" >&2
    exit 1
}
if [[ ! -s $shot ]] || [[ $(head -c 8 "$shot" | od -An -tx1 | tr -d ' \n') != 89504e470d0a1a0a ]]; then
    echo "check_report: no PNG screenshot at $shot" >&2
    problems=$((problems + 1))
fi
if [[ $problems -gt 0 ]]; then
    echo "check_report: $problems problems in $html" >&2
    exit 1
fi
echo "check_report: $html loads with no console errors, $images inline figures; screenshot $shot"
