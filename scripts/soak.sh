#!/usr/bin/env bash
# Soak test (manual, not in CI): one long realtime multi-process run at 1 kHz, sampling the
# resident memory of orchestrator, plant and controller, then reporting deadline misses and
# memory growth. docs/reliability.md has the figures of the last run.
#
#   scripts/soak.sh                      # 600 s, writes /tmp/imp-soak/
#   DURATION_S=60 OUT=/tmp/s scripts/soak.sh
set -euo pipefail
cd "$(dirname "$0")/.."

DURATION_S=${DURATION_S:-600}
OUT=${OUT:-/tmp/imp-soak}
SAMPLE_S=${SAMPLE_S:-5}

cargo build --release --workspace --bins
# Run a copy of the binaries, so rebuilding the workspace meanwhile does not matter.
BIN=$(mktemp -d)
cp target/release/orchestrator target/release/plant target/release/controller "$BIN"/
mkdir -p "$OUT"

"$BIN/orchestrator" run scenarios/pi.toml --pacing realtime --rate-hz 1000 \
    --duration-s "$DURATION_S" --out "$OUT" --bin-dir "$BIN" --run-id "soak-$$" \
    >"$OUT/stdout.txt" 2>"$OUT/stderr.txt" &
orchestrator=$!

rss_kib() { awk '/^VmRSS/ { print $2 }' "/proc/$1/status" 2>/dev/null || true; }
child_of_orchestrator() { pgrep -P "$orchestrator" -x "$1" || true; }

echo "t_s,orchestrator_kib,plant_kib,controller_kib" >"$OUT/rss.csv"
started=$SECONDS
while kill -0 "$orchestrator" 2>/dev/null; do
    plant=$(child_of_orchestrator plant)
    controller=$(child_of_orchestrator controller)
    echo "$((SECONDS - started)),$(rss_kib "$orchestrator"),${plant:+$(rss_kib "$plant")},${controller:+$(rss_kib "$controller")}" >>"$OUT/rss.csv"
    sleep "$SAMPLE_S"
done
status=0
wait "$orchestrator" || status=$?

echo "orchestrator exit code: $status"
python3 - "$OUT" <<'PY'
import csv, json, sys
out = sys.argv[1]
summary = json.load(open(f"{out}/summary.json"))
print(f"status {summary['status']}, ticks {summary.get('ticks')}, "
      f"deadline misses {summary.get('deadline_misses')}, "
      f"latency p50/p99.9/max {summary['latency_ns']['p50']/1e3:.1f}/"
      f"{summary['latency_ns']['p999']/1e3:.1f}/{summary['latency_ns']['max']/1e3:.1f} us")
rows = [r for r in csv.DictReader(open(f"{out}/rss.csv"))]
# Skip the first samples (start-up) and the last one (shutdown).
steady = rows[2:-1] or rows
for name in ("orchestrator", "plant", "controller"):
    values = [int(r[f"{name}_kib"]) for r in steady if r[f"{name}_kib"]]
    if values:
        print(f"RSS {name:12s} first {values[0]:7d} KiB  last {values[-1]:7d} KiB  "
              f"max {max(values):7d} KiB  growth {values[-1] - values[0]:+6d} KiB")
PY
exit "$status"
