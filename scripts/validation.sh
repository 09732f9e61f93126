#!/usr/bin/env bash
# Runs every shipped scenario in-process and prints the metrics table of docs/validation.md.
# Usage: bash scripts/validation.sh [OUT_DIR]   (needs: cargo build --release --workspace --bins)
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-runs/validation}
for file in scenarios/*.toml; do
  name=$(basename "$file" .toml)
  ./target/release/orchestrator run "$file" --in-process --out "$out/$name" > /dev/null 2>&1 || true
done
python3 - "$out" <<'PY'
import json, pathlib, sys
print("| scenario | rate [Hz] | overshoot [%] | settling [s] | steady-state error | final velocity | IAE |")
print("|---|---|---|---|---|---|---|")
for d in sorted(pathlib.Path(sys.argv[1]).iterdir()):
    s = json.loads((d / "summary.json").read_text())
    settle = "not settled" if s["settling_time_s"] is None else f'{s["settling_time_s"]:.4f}'
    print(f'| {s["scenario"]} | {1/s["dt_s"]:.0f} | {s["overshoot_pct"]:.2f} | {settle} | '
          f'{s["steady_state_error"]:.4f} | {s["final_velocity"]:.4f} | {s["iae"]:.4f} |')
PY
