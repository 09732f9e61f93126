#!/usr/bin/env bash
# Builds the SSP example, OUT_DIR/loop.ssp (default runs/ssp-example): the FMI 2.0 plant FMU
# (target/release/plant-fmu, from `cargo build --workspace --release`), the pythonfmu PI
# controller FMU and SystemStructure.ssd (pack_loop.py, with the repo's .venv, which
# scripts/test.sh sets up). Prints the .ssp's path and the libpython to preload, so:
#
#   examples/ssp/build.sh runs/ssp-example
#   orchestrator run runs/ssp-example/loop.ssp --preload <the printed libpython>
#
# PLANT_FMU and PYTHON override the plant-fmu binary and the Python interpreter.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
out="${1:-$root/runs/ssp-example}"
plant_fmu="${PLANT_FMU:-$root/target/release/plant-fmu}"
python="${PYTHON:-$root/.venv/bin/python}"
mkdir -p "$out"
"$plant_fmu" --fmi-version 2 --out "$out/imp_plant.fmu" > /dev/null
"$python" "$here/pack_loop.py" "$out/imp_plant.fmu" "$out"
