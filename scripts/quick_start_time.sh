#!/usr/bin/env bash
# Fresh-clone cost of the quick start: CPU and wall of `cargo run --release --example pendulum`
# in a new clone of REV (default HEAD) with an empty target folder.
#   scripts/quick_start_time.sh [REV]
set -u
repo="$(cd "$(dirname "$0")/.." && pwd)"
rev=${1:-HEAD}
d=$(mktemp -d)
git clone -q "$repo" "$d/repo" && cd "$d/repo" && git checkout -q "$rev"
/usr/bin/time -f "quick_start rev=$rev wall_s=%e user_s=%U sys_s=%S" cargo run --release --example pendulum > "$d/log" 2>&1
echo "crates compiled: $(grep -c Compiling "$d/log")"
tail -1 "$d/log"
rm -rf "$d"
