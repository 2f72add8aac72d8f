#!/usr/bin/env bash
# The suite N times in a row (default 3) while two busy loops keep both cores busy, as a shared
# or slower machine would: the check that no test depends on the host's speed. The loops are
# started here and stopped on exit; the run stops at the first failing pass.
#
#   tests/busy_runs.sh [N] [LOG_DIR]      (from the repository's top folder; logs: pass-K.log)
set -uo pipefail
cd "$(dirname "$0")/.."
passes=${1:-3}
logs=${2:-$(mktemp -d -t antnav-busy-XXXXXX)}
mkdir -p "$logs"
python3 -c 'while True: pass' & busy1=$!
python3 -c 'while True: pass' & busy2=$!
trap 'kill $busy1 $busy2 2>/dev/null' EXIT
for k in $(seq 1 "$passes"); do
  start=$(date +%s)
  timeout 3600 python3 -m pytest -p no:cacheprovider > "$logs/pass-$k.log" 2>&1
  rc=$?
  echo "pass $k of $passes: exit $rc, $(( $(date +%s) - start )) s, $(grep -E '^[0-9]+ (passed|failed)' "$logs/pass-$k.log" | tail -1) (log $logs/pass-$k.log)"
  [ "$rc" -eq 0 ] || exit "$rc"
done
