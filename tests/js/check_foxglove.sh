#!/usr/bin/env bash
# Reads exported MCAP files with @mcap/core, the reader of the Foxglove app (docs/recordings.md).
# Installs the pinned packages into tests/js/node_modules on first use (npm registry).
# Usage: tests/js/check_foxglove.sh DIR_OR_FILE...
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if ! command -v npm > /dev/null; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq nodejs npm > /dev/null
fi
if [[ ! -d "$here/node_modules/@mcap/core" ]]; then
    (cd "$here" && npm ci --silent --no-audit --no-fund)
fi
node "$here/check_foxglove.mjs" "$@"
