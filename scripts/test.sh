#!/usr/bin/env bash
# Runs every test of the project on a fresh machine: installs what the tests need (the Python
# iceoryx2 binding for the external-controller test, FMPy for the FMU tests, the PyPI mcap
# reader and the npm @mcap/core + protobufjs reader for the recording test, the Python SDK),
# builds all binaries, runs the suite.
set -euo pipefail
cd "$(dirname "$0")/.."

# The Python external-controller test runs .venv/bin/python (tests/tests/e2e/support.rs, `python()`).
[ -x .venv/bin/python ] || python3 -m venv .venv
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r examples/python/requirements.txt
# The independent run.mcap reader of the recording tests (recording/python/check_recording.py).
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r recording/python/requirements.txt
# The second independent run.mcap reader, the npm packages Foxglove reads MCAP and protobuf with
# (recording/js/check_recording.mjs; versions pinned by its package-lock.json).
command -v npm > /dev/null || { apt-get update -qq && apt-get install -y -qq nodejs npm; }
npm ci --prefix recording/js --no-audit --no-fund --silent
# numpy + scipy integrate the independent continuous-time TDOF reference (scripts/tdof_reference.py,
# tests/tests/e2e/scenario_physics.rs).
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r scripts/requirements.txt
# FMPy and libcosim (libcosimpy) check the exported plant FMU (fmu-export/tests/fmpy.rs, ssp.rs);
# FMPy also reads the SSP test systems (ssp/tests/fmpy.rs).
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r fmu-export/tests/requirements.txt
# pythonfmu builds the third-party FMI 2.0 FMUs the import tests run (fmu-import/tests/).
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r fmu-import/tests/requirements.txt
# libcosim runs the SSP system the executor is checked against (orchestrator/tests/ssp_masters.rs).
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r orchestrator/tests/ssp_masters/requirements.txt

# The full-disk fault test mounts a small tmpfs in a private mount namespace (unshare, from
# util-linux; CI runs this script as root).
command -v unshare > /dev/null || { apt-get update -qq && apt-get install -y -qq util-linux; }

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --release -- -D warnings
# End-to-end tests spawn the plant, controller and orchestrator binaries from target/release; the
# FMU tests pack the cdylib that only a full (not `--bins`) build writes there.
cargo build --workspace --release
# The Python SDK (imp_cosim) into .venv, built by maturin from python/ against the crates just
# built (rebuilt each time: the version does not change with the code; its one dependency, numpy,
# came with scripts/requirements.txt); its own tests, then the e2e tests run it on the bus
# (tests/tests/e2e/sdk.rs).
rm -rf target/sdk-wheel
.venv/bin/python -m pip wheel --quiet --disable-pip-version-check --no-deps -w target/sdk-wheel ./python
.venv/bin/python -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps target/sdk-wheel/imp_cosim-*.whl
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r python/tests/requirements.txt
.venv/bin/python -m pytest --quiet python/tests
# The same wheel (abi3, CPython 3.9 and later) and tests on the oldest CPython it supports, in a
# venv of its own, where the machine has a CPython 3.9 (pyenv's); otherwise a line says so.
python39=$(ls /root/.pyenv/versions/3.9*/bin/python 2>/dev/null | head -n 1 || true)
if [ -n "$python39" ]; then
  rm -rf target/venv-py39
  "$python39" -m venv target/venv-py39
  target/venv-py39/bin/python -m pip install --quiet --disable-pip-version-check \
    -r python/tests/requirements-py39.txt target/sdk-wheel/imp_cosim-*.whl
  target/venv-py39/bin/python -m pytest --quiet -p no:cacheprovider python/tests
else
  echo "scripts/test.sh: no CPython 3.9 on this machine: the Python SDK was tested on $(.venv/bin/python --version) only"
fi
cargo test --workspace --release

# Two hosts on one machine over zenoh (network namespaces, root): docs/cross-host.md.
command -v ip >/dev/null && command -v pgrep >/dev/null ||
  { apt-get update -qq && apt-get install -y -qq iproute2 procps; }
bash scripts/cross-host.sh runs/cross-host
