#!/usr/bin/env bash
# Stall watchdog under load (manual, not in CI: ~30 min): keeps the machine at load >= 5 with
# its own CPU burners (nice 0, each ended by `timeout` whatever happens) and counts how many
# realtime runs and benches the watchdog stops. docs/reliability.md has the figures of the last
# run.
#
#   scripts/load-stall.sh                        # 20 tries of each, writes /tmp/imp-load-stall/
#   TRIES=5 BURNERS=5 OUT=/tmp/l scripts/load-stall.sh
#   KINDS=bench-quick scripts/load-stall.sh      # only some of the kinds of try below
set -euo pipefail
cd "$(dirname "$0")/.."

TRIES=${TRIES:-20}
BURNERS=${BURNERS:-5}
KINDS=${KINDS:-realtime-default realtime-priority-0 bench-quick}
OUT=${OUT:-/tmp/imp-load-stall}
# Longest the burners may live [s], so a killed script leaves nothing spinning for long.
BURN_LIMIT_S=${BURN_LIMIT_S:-3600}

cargo build --release --workspace --bins
# Run a copy of the binaries, so rebuilding the workspace meanwhile does not matter.
BIN=$(mktemp -d)
for binary in orchestrator plant controller fmu-participant floor-peer plant-fmu libimp_fmu_export.so; do
    cp "target/release/$binary" "$BIN"/
done
rm -rf "$OUT" && mkdir -p "$OUT"

burners=()
stop_burners() { for pid in "${burners[@]}"; do kill "$pid" 2>/dev/null || true; done; }
trap stop_burners EXIT
for _ in $(seq "$BURNERS"); do
    timeout "$BURN_LIMIT_S" sh -c 'while :; do :; done' &
    burners+=("$!")
done
sleep 60 # let the 1-minute load average climb

load() { cut -d' ' -f1 /proc/loadavg; }
# try NAME COMMAND...: one try; prints its outcome and load, returns 0.
stalled=0 failed=0 passed=0
try() {
    local name=$1
    shift
    local log="$OUT/$name.log" started=$SECONDS
    if "$@" >"$log" 2>&1; then
        passed=$((passed + 1)) outcome=ok
    elif grep -q "no tick completed" "$log"; then
        stalled=$((stalled + 1)) outcome=STALLED
    else
        failed=$((failed + 1)) outcome=FAILED
    fi
    echo "$name: $outcome after $((SECONDS - started)) s at load $(load)"
}

for kind in $KINDS; do
    stalled=0 failed=0 passed=0
    for i in $(seq "$TRIES"); do
        case $kind in
        realtime-default) try "$kind-$i" "$BIN/orchestrator" run scenarios/pi.toml \
            --pacing realtime --duration-s 5 --out "$OUT/$kind-$i" --bin-dir "$BIN" ;;
        realtime-priority-0) try "$kind-$i" "$BIN/orchestrator" run scenarios/pi.toml \
            --pacing realtime --duration-s 5 --realtime-priority 0 --out "$OUT/$kind-$i" \
            --bin-dir "$BIN" ;;
        bench-quick) try "$kind-$i" "$BIN/orchestrator" bench --quick \
            --out "$OUT/$kind-$i.json" --bin-dir "$BIN" ;;
        esac
    done
    echo "$kind: $passed of $TRIES passed, $stalled stopped by the watchdog, $failed failed otherwise" |
        tee -a "$OUT/summary.txt"
done
echo "busy-participant notes (the watchdog waited instead of stopping):" | tee -a "$OUT/summary.txt"
grep -h "a loaded machine, not a hang" "$OUT"/*.log | sed 's/pid [0-9]*/pid N/' | sort | uniq -c |
    tee -a "$OUT/summary.txt" || true
