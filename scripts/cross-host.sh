#!/usr/bin/env bash
# Two hosts on one machine (docs/cross-host.md): network namespaces A (orchestrator + plant) and
# B (controller) joined by a veth pair, each with its own iceoryx2 domain (config/iceoryx2.toml
# in its working directory: own root path and shared-memory prefix), so samples can only cross
# through the zenoh link. Checks and measures:
#   1. afap pi.toml and tdof.toml across the link give traces byte-identical to local runs, with
#      the controller on host B and the other way round (plant on host B), also with an FMU
#      plant and with the shipped external controllers on host B;
#   2. loop latency and ticks/s across the veth vs the raw zenoh floor over the same veth (both
#      placed on CPUs as two hosts would be, and once without), and vs the same run on one host;
#      realtime 1 kHz (default.toml) across the link;
#   3. faults: remote controller or remote plant killed, near or far link killed, veth down:
#      detection time, exit code, reason, and nothing left on either host;
#   4. security: the link is mutual TLS with material of `imp-link make-certs`; an intruder,
#      host C, with no certificate or one of another CA, is refused during a run that stays
#      byte-identical, and receives nothing; a capture of the veth during a TLS run holds none
#      of the f64 values of trace rows that the same run over plain TCP (--insecure-link) shows;
#      TLS against plain TCP in the same script, afap and 1 kHz.
# Needs root (ip netns). Sets up and tears down everything itself; every wait is bounded.
# Usage: scripts/cross-host.sh [OUT_DIR]   (report: OUT_DIR/report.md, figures: OUT_DIR/*.json)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
BIN=$ROOT/target/release
OUT=$(realpath -m "${1:-runs/cross-host}")
PY=${IMP_PYTHON:-python3}
TAG=$$
NS_A=imp-a-$TAG
NS_B=imp-b-$TAG
NS_C=imp-c-$TAG
VETH_A=ia$TAG
VETH_B=ib$TAG
VETH_AC=ja$TAG
VETH_C=ic$TAG
ADDR_A=10.231.$((TAG % 250)).1
ADDR_B=10.231.$((TAG % 250)).2
ADDR_AC=10.232.$((TAG % 250)).1
ADDR_C=10.232.$((TAG % 250)).2
EP_TLS=tls/$ADDR_A:7447
EP_TCP=tcp/$ADDR_A:7447
WORK=$(mktemp -d /tmp/imp-cross-host.XXXXXX)
PIDS=()
FAILED=0

cleanup() {
  for pid in "${PIDS[@]}"; do kill -9 "$pid" 2>/dev/null || true; done
  ip netns del "$NS_A" 2>/dev/null || true
  ip netns del "$NS_B" 2>/dev/null || true
  ip netns del "$NS_C" 2>/dev/null || true
  rm -rf "$WORK" /dev/shm/iox2a${TAG}_* /dev/shm/iox2b${TAG}_*
}
trap cleanup EXIT

fail() { echo "FAIL: $*" >&2; FAILED=1; }

mkdir -p "$OUT"
rm -f "$OUT"/*.json "$OUT"/report.md

for ns in "$NS_A" "$NS_B" "$NS_C"; do ip netns add "$ns"; ip -n "$ns" link set lo up; done
veth() { # veth NS1 IF1 ADDR1 NS2 IF2 ADDR2: a veth pair between two namespaces, /24 each end
  ip link add "$2" type veth peer name "$5"
  ip link set "$2" netns "$1"
  ip link set "$5" netns "$4"
  ip -n "$1" addr add "$3/24" dev "$2"
  ip -n "$4" addr add "$6/24" dev "$5"
  ip -n "$1" link set "$2" up
  ip -n "$4" link set "$5" up
}
veth "$NS_A" "$VETH_A" "$ADDR_A" "$NS_B" "$VETH_B" "$ADDR_B"
# Host C, the intruder: its own veth into host A, routed to A's link address.
veth "$NS_A" "$VETH_AC" "$ADDR_AC" "$NS_C" "$VETH_C" "$ADDR_C"
ip -n "$NS_C" route add "$ADDR_A/32" via "$ADDR_AC"

# The lab's TLS material (docs/cross-host.md, "Security"), and another lab's for host C.
"$BIN/imp-link" make-certs --out "$WORK/lab" --host "host-a=$ADDR_A" --host "host-b=$ADDR_B" >/dev/null
"$BIN/imp-link" make-certs --out "$WORK/other-lab" --host "host-c=$ADDR_C" >/dev/null
# tls_flags SIDE: the link flags of host a or b; INSECURE=1: plain TCP instead.
endpoint() { [ "${INSECURE:-0}" = 1 ] && echo "$EP_TCP" || echo "$EP_TLS"; }
tls_flags() { # tls_flags FLAG HOST: "FLAG DIR" of HOST's material, or --insecure-link
  [ "${INSECURE:-0}" = 1 ] && echo --insecure-link || echo "$1 $WORK/lab/host-$2"
}

# One iceoryx2 domain per host: iceoryx2 reads config/iceoryx2.toml from the working directory.
for host in a b; do
  mkdir -p "$WORK/$host/config" "$WORK/$host/iox2"
  printf '[global]\nroot-path = "%s/"\nprefix = "iox2%s%s_"\n' \
    "$WORK/$host/iox2" "$host" "$TAG" >"$WORK/$host/config/iceoryx2.toml"
done
on_a() { ip netns exec "$NS_A" env -C "$WORK/a" "$@"; }
on_b() { ip netns exec "$NS_B" env -C "$WORK/b" "$@"; }
veth_bytes() { # tx+rx bytes of host A's end of the veth
  ip -n "$NS_A" -s -j link show dev "$VETH_A" |
    "$PY" -c 'import json,sys; s=json.load(sys.stdin)[0]["stats64"]; print(s["tx"]["bytes"]+s["rx"]["bytes"])'
}
now_ns() { date +%s%N; }
stamp() { while IFS= read -r line; do echo "$(now_ns) $line"; done; } # when each line was written
descendant() { # descendant PID NAME: the process called NAME below PID (ip netns exec, timeout fork)
  local child
  for child in $(pgrep -P "$1"); do
    if [ "$(cat "/proc/$child/comm" 2>/dev/null)" = "$2" ]; then echo "$child"; return 0; fi
    descendant "$child" "$2" && return 0
  done
  return 1
}
leftovers() { # files of our iceoryx2 domains, processes of ours in the namespaces
  local files procs
  files=$(find "$WORK/a/iox2" "$WORK/b/iox2" -type f 2>/dev/null | wc -l)
  # global_mgmt is iceoryx2's per-domain management segment, kept by design.
  files=$((files + $(ls /dev/shm | grep "^iox2[ab]${TAG}_" | grep -vc global_mgmt || true)))
  procs=$( (ip netns pids "$NS_A"; ip netns pids "$NS_B") | wc -l)
  echo "$files files, $procs processes"
}
in_repo() { case $1 in /*) echo "$1" ;; *) echo "$ROOT/$1" ;; esac; } # a path, relative to the repo
participant_config() { # participant_config ROLE SCENARIO: the --config the orchestrator would pass
  "$BIN/orchestrator" participant-config --role "$1" "$(in_repo "$2")"
}

# ---- security tools: a packet capture, and raw zenoh (Python) as the intruder on host C ------
command -v tcpdump >/dev/null || { apt-get update -qq && apt-get install -y -qq tcpdump >/dev/null; }
[ -x "$ROOT/.venv/bin/python" ] || python3 -m venv "$ROOT/.venv"
"$ROOT/.venv/bin/python" -m pip install --quiet --disable-pip-version-check \
  -r "$ROOT/link/python/requirements.txt" -r "$ROOT/examples/python/requirements.txt"
capture_start() { # capture_start FILE: everything on host A's end of the veth to B
  ip netns exec "$NS_A" tcpdump -Z root -i "$VETH_A" -U -s 0 -w "$1" 2>"$1.err" &
  CAPTURE=$!
  PIDS+=($CAPTURE)
  for _ in $(seq 500); do grep -q "listening on" "$1.err" && return 0; sleep 0.01; done
  fail "tcpdump did not start: $(cat "$1.err")"
}
capture_stop() { kill -INT "$CAPTURE"; wait "$CAPTURE" || true; }
link_security() { "$PY" -c 'import json,sys; print(json.load(open(sys.argv[1]))["link_security"])' "$1/summary.json"; }

# ---- placement: which CPU each process of the two "hosts" runs on ------------------------------
# On real hosts each participant and each link side have their own cores. Here both hosts share
# this machine's: the two participants, which poll and in lock-step never have work at the same
# time, share PART_CPU; everything that sleeps until it has work (the orchestrator, both link
# sides, zenoh's threads) shares LINK_CPU, so no polling participant sits on the core where
# zenoh's threads must wake (docs/cross-host.md, "Where the link runs").
# One floor and one run go without placement, to show what it is worth.
if [ "$(nproc)" -ge 2 ]; then LINK_CPU=0 PART_CPU=1; else LINK_CPU= PART_CPU=; fi
# placed FLAG CPU: "FLAG CPU" when the runs are placed (PLACE, default 1) and CPU is set.
placed() { [ "${PLACE:-1}" = 1 ] && [ -n "$2" ] && echo "$1 $2" || true; }

# ---- 1. raw zenoh floor over the veth --------------------------------------------------------
# floor NAME: round trips between two raw zenoh sessions, placed like the link sides.
floor() {
  # shellcheck disable=SC2046 # placed and tls_flags print one or two words, or nothing
  on_b timeout 120 "$BIN/imp-link" floor-answer --connect "$(endpoint)" $(tls_flags --tls b) --link-name floor \
    $(placed --cpu "$LINK_CPU") >/dev/null 2>"$OUT/$1.answer.err" &
  PIDS+=($!)
  # shellcheck disable=SC2046
  on_a timeout 120 "$BIN/imp-link" floor-ask --listen "$(endpoint)" $(tls_flags --tls a) --link-name floor --round-trips 20000 \
    $(placed --cpu "$LINK_CPU") >"$OUT/$1.json" 2>"$OUT/$1.ask.err"
  wait "${PIDS[-1]}" || fail "$1: answering side"
  echo "$1: $(cat "$OUT/$1.json")"
}
floor floor
PLACE=0 floor floor-unplaced
INSECURE=1 floor floor-insecure

# ---- a run across the link: orchestrator (which spawns imp-link near) on A, far + participant on B
# link_run NAME SCENARIO [orchestrator args...] -- [participant command...]
# ROLE (default controller) is the participant on host B; its default command is our binary of
# that name with the scenario's --config.
link_run() {
  local name=$1 scenario=$2 role=${ROLE:-controller}
  shift 2
  local orch_args=() cmd=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do orch_args+=("$1"); shift; done
  [ $# -gt 0 ] && shift
  cmd=("$@")
  # shellcheck disable=SC2046 # placed prints nothing or two words
  [ ${#cmd[@]} -gt 0 ] || cmd=("$BIN/$role" --run-id "b-$name" $(placed --cpu "$PART_CPU") --config "$(participant_config "$role" "$scenario")")
  local local_cpu=--plant-cpu
  [ "$role" = plant ] && local_cpu=--controller-cpu
  RUN_BYTES_BEFORE=$(veth_bytes)
  RUN_PLACED=${PLACE:-1}
  # shellcheck disable=SC2046
  on_b timeout 120 "$BIN/imp-link" far --role "$role" --run-id "b-$name" --connect "$(endpoint)" $(tls_flags --tls b) $(placed --cpu "$LINK_CPU") \
    -- "${cmd[@]}" >"$OUT/$name.far.out" 2>"$OUT/$name.far.err" &
  FAR=$!
  PIDS+=($FAR)
  # shellcheck disable=SC2046
  on_a $(placed "taskset -c" "$LINK_CPU") timeout 120 "$BIN/orchestrator" run "$(in_repo "$scenario")" --remote "$role" --link-listen "$(endpoint)" $(tls_flags --link-tls a) \
    $(placed --link-cpu "$LINK_CPU") $(placed "$local_cpu" "$PART_CPU") \
    --run-id "a-$name" --out "$OUT/$name" "${orch_args[@]}" \
    >"$OUT/$name.orchestrator.out" 2> >(stamp >"$OUT/$name.orchestrator.err") &
  ORCH=$!
  PIDS+=($ORCH)
}
# link_wait NAME: waits for the processes of the last link_run; sets CODE_* and BYTES.
link_wait() {
  local name=$1
  CODE_ORCH=0; wait "$ORCH" || CODE_ORCH=$?
  CODE_FAR=0; wait "$FAR" || CODE_FAR=$?
  BYTES=$(($(veth_bytes) - RUN_BYTES_BEFORE))
  echo "$name: orchestrator $CODE_ORCH, far $CODE_FAR, veth $BYTES bytes"
  if [ "$RUN_PLACED" = 1 ] && [ -n "$LINK_CPU" ]; then
    local side
    for side in far orchestrator; do
      grep -q "imp-link: CPU affinity $LINK_CPU: applied" "$OUT/$name.$side.err" ||
        fail "$name: the link side in $name.$side.err was not pinned to CPU $LINK_CPU"
    done
  fi
}
summary() { # the bus figures of summary.json
  "$PY" -c 'import json,sys; s=json.load(open(sys.argv[1]))
print(json.dumps({k: s.get(k) for k in ("ticks","ticks_per_s","latency_ns","jitter_ns","deadline_misses","dead_time","cpu_s","wait_strategy","link_security")}))' "$1/summary.json"
}

# ---- 2. afap traces across the link == local ---------------------------------------------------
for scen in pi tdof; do
  on_a timeout 120 "$BIN/orchestrator" run "$ROOT/scenarios/$scen.toml" --pacing afap \
    --out "$OUT/local-$scen" >"$OUT/local-$scen.out" 2>&1 || fail "local $scen"
  if [ "$scen" = pi ]; then capture_start "$WORK/tls.pcap"; fi
  link_run "link-$scen" "scenarios/$scen.toml" --pacing afap
  link_wait "link-$scen"
  if [ "$scen" = pi ]; then capture_stop; fi
  [ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-$scen exit codes"
  [ "$(link_security "$OUT/link-$scen")" = "mutual TLS" ] || fail "link-$scen: summary.json does not say mutual TLS"
  cmp "$OUT/local-$scen/trace.csv" "$OUT/link-$scen/trace.csv" || fail "link-$scen trace differs"
  ticks=$(($(wc -l <"$OUT/link-$scen/trace.csv") - 1))
  # Each tick crosses twice: a 121-byte state message out, a 33-byte command back.
  [ "$BYTES" -ge $((ticks * (121 + 33))) ] || fail "link-$scen: only $BYTES bytes crossed the veth for $ticks ticks"
  echo "{\"ticks\":$ticks,\"veth_bytes\":$BYTES,\"local\":$(summary "$OUT/local-$scen"),\"link\":$(summary "$OUT/link-$scen")}" \
    >"$OUT/afap-$scen.json"
done

# ---- 2'. the same over plain TCP (--insecure-link): what TLS costs, and what it hides ---------
capture_start "$WORK/plain.pcap"
INSECURE=1 link_run link-pi-insecure scenarios/pi.toml --pacing afap
link_wait link-pi-insecure
capture_stop
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-pi-insecure exit codes"
cmp "$OUT/local-pi/trace.csv" "$OUT/link-pi-insecure/trace.csv" || fail "link-pi-insecure trace differs"
case $(link_security "$OUT/link-pi-insecure") in insecure*) ;; *) fail "link-pi-insecure: summary.json does not say insecure" ;; esac
echo "{\"link\":$(summary "$OUT/link-pi-insecure")}" >"$OUT/afap-pi-insecure.json"
grep -q "INSECURE LINK" "$OUT/link-pi-insecure.orchestrator.err" || fail "link-pi-insecure: the near side did not say it is insecure"
grep -q "INSECURE LINK" "$OUT/link-pi-insecure.far.err" || fail "link-pi-insecure: the far side did not say it is insecure"
# Encryption: the f64 values of trace rows that the plain capture shows are not in the TLS one.
"$PY" "$ROOT/scripts/cross_host_capture.py" "$OUT/link-pi-insecure/trace.csv" "$WORK/plain.pcap" "$WORK/tls.pcap" \
  "$OUT/capture.json" || fail "encryption: see $OUT/capture.json"
INSECURE=1 link_run link-tdof-insecure scenarios/tdof.toml --pacing afap
link_wait link-tdof-insecure
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-tdof-insecure exit codes"
cmp "$OUT/local-tdof/trace.csv" "$OUT/link-tdof-insecure/trace.csv" || fail "link-tdof-insecure trace differs"
echo "{\"link\":$(summary "$OUT/link-tdof-insecure")}" >"$OUT/afap-tdof-insecure.json"

# The same tdof run without placement: where the scheduler puts the processes decides the cost.
PLACE=0 link_run link-tdof-unplaced scenarios/tdof.toml --pacing afap
link_wait link-tdof-unplaced
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-tdof-unplaced exit codes"
cmp "$OUT/local-tdof/trace.csv" "$OUT/link-tdof-unplaced/trace.csv" || fail "link-tdof-unplaced trace differs"
echo "{\"link\":$(summary "$OUT/link-tdof-unplaced")}" >"$OUT/afap-tdof-unplaced.json"

# ---- 2a. the other way round: plant on host B, controller and orchestrator on host A -----------
for scen in pi tdof; do
  ROLE=plant link_run "plant-$scen" "scenarios/$scen.toml" --pacing afap
  link_wait "plant-$scen"
  [ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "plant-$scen exit codes"
  cmp "$OUT/local-$scen/trace.csv" "$OUT/plant-$scen/trace.csv" || fail "plant-$scen trace differs"
  ticks=$(($(wc -l <"$OUT/plant-$scen/trace.csv") - 1))
  [ "$BYTES" -ge $((ticks * (121 + 33))) ] || fail "plant-$scen: only $BYTES bytes crossed the veth for $ticks ticks"
  echo "{\"ticks\":$ticks,\"veth_bytes\":$BYTES,\"link\":$(summary "$OUT/plant-$scen")}" >"$OUT/plant-$scen.json"
done

# ---- 2a'. an FMU participant: imp_plant.fmu in fmu-participant on host B (docs/fmi.md) ---------
# pi.toml with its [plant] table replaced by the FMU's; the FMU runs the same linear model with
# the slow valve and pi.toml's disturbance, so the trace must also match the native pi run.
"$BIN/plant-fmu" --out "$WORK/imp_plant.fmu" >/dev/null
awk '/^\[/ { skip = ($0 == "[plant]") } !skip' "$ROOT/scenarios/pi.toml" >"$WORK/pi-fmu.toml"
outputs=
for name in velocity pressure valve_area position disturbance shaft_torque_nm hydraulic_power_w pump_efficiency; do
  outputs+="$name = \"$name\", "
done
cat >>"$WORK/pi-fmu.toml" <<FMU

[plant]
fidelity = "linear"
kind = "fmu"
path = "$WORK/imp_plant.fmu"
inputs = { command = "command" }
outputs = { ${outputs%, } }

[plant.parameters]
"plant.fidelity" = "linear"
"valve.preset" = "slow"
"disturbance.amplitude" = 0.75
"disturbance.start_s" = 0.3125
FMU
on_a timeout 120 "$BIN/orchestrator" run "$WORK/pi-fmu.toml" --pacing afap --out "$OUT/local-fmu" \
  >"$OUT/local-fmu.out" 2>&1 || fail "local fmu"
cmp "$OUT/local-pi/trace.csv" "$OUT/local-fmu/trace.csv" || fail "the FMU plant's trace differs from the native plant's"
# shellcheck disable=SC2046 # placed prints nothing or two words
ROLE=plant link_run plant-fmu "$WORK/pi-fmu.toml" --pacing afap -- "$BIN/fmu-participant" --role plant \
  --run-id b-plant-fmu $(placed --cpu "$PART_CPU") --config "$(participant_config plant "$WORK/pi-fmu.toml")"
link_wait plant-fmu
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "plant-fmu exit codes"
cmp "$OUT/local-fmu/trace.csv" "$OUT/plant-fmu/trace.csv" || fail "plant-fmu trace differs"
ticks=$(($(wc -l <"$OUT/plant-fmu/trace.csv") - 1))
[ "$BYTES" -ge $((ticks * (121 + 33))) ] || fail "plant-fmu: only $BYTES bytes crossed the veth for $ticks ticks"
echo "{\"ticks\":$ticks,\"veth_bytes\":$BYTES,\"link\":$(summary "$OUT/plant-fmu")}" >"$OUT/plant-fmu.json"

# ---- 2b. the shipped external controllers, unchanged, across the link == on one host ----------
# external NAME COMMAND... (RUN in COMMAND is replaced by the run id)
external() {
  local name=$1 local_cmd=() link_cmd=() word
  shift
  # Unchanged, so placed from outside.
  # shellcheck disable=SC2207 # placed prints nothing or three words
  link_cmd=($(placed "taskset -c" "$PART_CPU"))
  for word in "$@"; do local_cmd+=("${word/RUN/a-local-$name}"); link_cmd+=("${word/RUN/b-link-$name}"); done
  on_a timeout 120 "$BIN/orchestrator" run "$ROOT/scenarios/pi.toml" --pacing afap --external-controller \
    --run-id "a-local-$name" --out "$OUT/local-$name" >"$OUT/local-$name.out" 2>&1 &
  local orch=$!
  PIDS+=($orch)
  on_a timeout 120 "${local_cmd[@]}" >"$OUT/local-$name.controller.out" 2>&1 || fail "local $name controller"
  wait "$orch" || fail "local $name"
  link_run "link-$name" scenarios/pi.toml --pacing afap -- "${link_cmd[@]}"
  link_wait "link-$name"
  [ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-$name exit codes"
  cmp "$OUT/local-$name/trace.csv" "$OUT/link-$name/trace.csv" || fail "link-$name trace differs"
  echo "{\"controller\":\"$name\",\"local\":$(summary "$OUT/local-$name"),\"link\":$(summary "$OUT/link-$name")}" \
    >"$OUT/external-$name.json"
}
external rust "$BIN/rust-external-controller" --run-id RUN
if [ -x "$ROOT/.venv/bin/python" ]; then
  external python "$ROOT/.venv/bin/python" "$ROOT/examples/python/pi_controller.py" --run-id RUN
else
  echo "skipped: the Python example across the link (no .venv; scripts/test.sh makes it)"
fi

# ---- 2c. a participant of a system on host B (docs/cross-host.md, "A system participant ...") -
# system_run NAME SCENARIO PARTICIPANT COMMAND...: the orchestrator on A with --remote PARTICIPANT,
# `imp-link far --participant PARTICIPANT` on B starting COMMAND (RUN in it: host B's run id);
# the trace must equal the same system's on one host.
system_run() {
  local name=$1 scenario=$2 participant=$3 cmd=() word
  shift 3
  # shellcheck disable=SC2207 # placed prints nothing or three words
  cmd=($(placed "taskset -c" "$PART_CPU"))
  for word in "$@"; do cmd+=("${word/RUN/b-$name}"); done
  # The reference on one host, from the repository root: an external participant's command
  # names its script from there.
  on_a timeout 120 env -C "$ROOT" PATH="$ROOT/.venv/bin:$BIN:$PATH" "$BIN/orchestrator" run "$(in_repo "$scenario")" \
    --pacing afap --out "$OUT/local-$name" >"$OUT/local-$name.out" 2>&1 || fail "local $name"
  RUN_BYTES_BEFORE=$(veth_bytes)
  # shellcheck disable=SC2046 # tls_flags and placed print one or two words, or nothing
  on_b timeout 120 "$BIN/imp-link" far --participant "$participant" --run-id "b-$name" \
    --connect "$(endpoint)" $(tls_flags --tls b) $(placed --cpu "$LINK_CPU") -- "${cmd[@]}" \
    >"$OUT/$name.far.out" 2>"$OUT/$name.far.err" &
  FAR=$!
  PIDS+=($FAR)
  # shellcheck disable=SC2046
  on_a $(placed "taskset -c" "$LINK_CPU") timeout 120 "$BIN/orchestrator" run "$(in_repo "$scenario")" --pacing afap \
    --remote "$participant" --link-listen "$(endpoint)" $(tls_flags --link-tls a) $(placed --link-cpu "$LINK_CPU") \
    --run-id "a-$name" --out "$OUT/$name" >"$OUT/$name.orchestrator.out" 2>"$OUT/$name.orchestrator.err" &
  ORCH=$!
  PIDS+=($ORCH)
  CODE_ORCH=0; wait "$ORCH" || CODE_ORCH=$?
  CODE_FAR=0; wait "$FAR" || CODE_FAR=$?
  BYTES=$(($(veth_bytes) - RUN_BYTES_BEFORE))
  echo "$name: orchestrator $CODE_ORCH, far $CODE_FAR, veth $BYTES bytes"
  [ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "$name exit codes"
  cmp "$OUT/local-$name/trace.csv" "$OUT/$name/trace.csv" || fail "$name trace differs"
  "$PY" - "$OUT" "$name" "$participant" "$BYTES" >"$OUT/system-$name.json" <<'PY' || fail "$name figures"
import json, sys
out, name, participant, veth = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4])
def seat(run):
    s = json.load(open(f"{out}/{run}/summary.json"))
    p = next(p for p in s["participants"] if p["name"] == participant)
    return {"ticks": s["ticks"], "ticks_per_s": s["ticks_per_s"], "round_trip_ns": p["round_trip_ns"],
            "step_ns": p["step_ns"], "remote": s.get("remote")}
print(json.dumps({"participant": participant, "veth_bytes": veth, "local": seat(f"local-{name}"), "link": seat(name)}))
PY
}
system_run system-sensor scenarios/systems/sensor.toml sensor \
  "$BIN/orchestrator" participant --name sensor --run-id RUN --scenario "$ROOT/scenarios/systems/sensor.toml" --pacing afap
system_run system-rust-pi scenarios/systems/rust-pi.toml controller "$BIN/sdk-pi" 0.12 0.8 0.0625
if "$ROOT/.venv/bin/python" -c 'import imp_cosim' 2>/dev/null; then
  system_run system-python-pi scenarios/systems/python-pi.toml controller \
    "$ROOT/.venv/bin/python" "$ROOT/examples/python-sdk/pi.py" 0.12 0.8 0.0625
else
  echo "skipped: the Python SDK participant across the link (no imp_cosim in .venv; scripts/test.sh installs it)"
fi

# ---- 3. realtime 1 kHz across the link (default scenario, 3 s) --------------------------------
# First the machine's own wake-up floor right now (`orchestrator bench`: one thread sleeping to
# 1 kHz deadlines as a participant does), so the deadline misses below can be judged. The bench's
# short settings (about 40 s) measure the floor for 3 s like the run; its other figures are not
# used here. The floor is context, not a check: a bench whose own runs stall on a loaded machine
# writes no figures, and the report says so.
on_a timeout 300 "$BIN/orchestrator" bench --repeats 1 --afap-ticks 20000 --floor-rounds 10000 \
  --realtime-1khz-s 3 --realtime-10khz-s 1 --scenario "$ROOT/scenarios/default.toml" \
  --out "$OUT/bench.json" >"$OUT/bench.out" 2>&1 ||
  echo "orchestrator bench failed ($(tail -n 1 "$OUT/bench.out")): no wake-up floor in the report"
on_a timeout 120 "$BIN/orchestrator" run "$ROOT/scenarios/default.toml" --out "$OUT/local-realtime" \
  >"$OUT/local-realtime.out" 2>&1 || fail "local realtime"
# Host C tries to join host A's endpoint during this run, three ways at once (no certificate,
# a certificate of another CA, plain TCP): its TCP connection to the port must get through, its
# zenoh session be refused, it must receive nothing, and the run stay byte-identical to the one
# on one host.
c_rx_bytes() { ip -n "$NS_C" -s -j link show dev "$VETH_C" | "$PY" -c 'import json,sys; print(json.load(sys.stdin)[0]["stats64"]["rx"]["bytes"])'; }
C_BYTES_BEFORE=$(c_rx_bytes)
link_run link-realtime scenarios/default.toml
sleep 1
INTRUDERS=()
for case in no-cert other-ca plain; do
  ip netns exec "$NS_C" timeout 60 "$ROOT/.venv/bin/python" "$ROOT/link/python/intruder.py" --case "$case" \
    --address "$ADDR_A:7447" --lab-ca "$WORK/lab/ca.pem" --cert "$WORK/other-lab/host-c/cert.pem" \
    --key "$WORK/other-lab/host-c/key.pem" --out "$OUT/intruder-$case.json" >/dev/null 2>"$OUT/intruder-$case.err" &
  INTRUDERS+=($!)
  PIDS+=($!)
done
for pid in "${INTRUDERS[@]}"; do wait "$pid" || fail "intruder exited $?: $(tail -n 3 "$OUT"/intruder-*.err)"; done
link_wait link-realtime
echo "{\"c_rx_bytes\":$(($(c_rx_bytes) - C_BYTES_BEFORE))}" >"$OUT/intruder-bytes.json"
echo "host C: $(cat "$OUT/intruder-bytes.json")"
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-realtime exit codes"
cmp "$OUT/local-realtime/trace.csv" "$OUT/link-realtime/trace.csv" || fail "link-realtime trace differs"
for case in no-cert other-ca plain; do
  "$PY" -c 'import json,sys; r=json.load(open(sys.argv[1])); sys.exit(0 if r["tcp_reachable"] and not r["connected"] and r["samples"] == 0 else 1)' \
    "$OUT/intruder-$case.json" || fail "intruder $case was not refused: $(cat "$OUT/intruder-$case.json")"
done
echo "{\"veth_bytes\":$BYTES,\"local\":$(summary "$OUT/local-realtime"),\"link\":$(summary "$OUT/link-realtime")}" \
  >"$OUT/realtime.json"
INSECURE=1 link_run link-realtime-insecure scenarios/default.toml
link_wait link-realtime-insecure
[ "$CODE_ORCH$CODE_FAR" = 00 ] || fail "link-realtime-insecure exit codes"
cmp "$OUT/local-realtime/trace.csv" "$OUT/link-realtime-insecure/trace.csv" || fail "link-realtime-insecure trace differs"
echo "{\"link\":$(summary "$OUT/link-realtime-insecure")}" >"$OUT/realtime-insecure.json"

# ---- 4. faults (realtime default scenario, fault after 1 s) -----------------------------------
# fault NAME WHAT: WHAT = participant (the one on host B, ROLE), near, far or network.
# A run that ended on its own before the fault (seen once: the near side saw the far side's
# zenoh liveliness token withdrawn at start while the far side ran on) is not this fault's
# outcome: it is said, with the orchestrator's last line, kept in fault-NAME.early, and the fault
# is tried again, up to 3 times.
fault() {
  local name=$1 what=$2 role=${ROLE:-controller} local_role
  [ "$role" = plant ] && local_role=controller || local_role=plant
  local t0 victim= try
  rm -f "$OUT/fault-$name.early"
  for try in 1 2 3; do
    link_run "fault-$name" scenarios/default.toml
    sleep 1.0
    victim=
    case $what in
      participant) victim=$(descendant "$FAR" "$role") || true ;;
      near) victim=$(descendant "$ORCH" imp-link) || true ;;
      far) victim=$(descendant "$FAR" imp-link) || true ;;
    esac
    { [ "$what" = network ] || [ -n "$victim" ]; } && break
    wait "$ORCH" || true
    wait "$FAR" || true
    # Its participants end on their own (docs/protocol.md, section 7): wait for them, bounded.
    for _ in $(seq 100); do [ -z "$( (ip netns pids "$NS_A"; ip netns pids "$NS_B"))" ] && break; sleep 0.05; done
    echo "fault $name, try $try: the run ended before the fault: $(tail -n 1 "$OUT/fault-$name.orchestrator.err" | cut -d' ' -f2-)" |
      tee -a "$OUT/fault-$name.early"
  done
  t0=$(now_ns)
  case $what in
    network) ip -n "$NS_A" link set "$VETH_A" down ;;
    *) [ -n "$victim" ] && kill -9 "$victim" || fail "fault $name: no $what process to kill" ;;
  esac
  CODE_ORCH=0; wait "$ORCH" || CODE_ORCH=$?
  local t1
  t1=$(now_ns)
  CODE_FAR=0; wait "$FAR" || CODE_FAR=$?
  [ "$what" = network ] && ip -n "$NS_A" link set "$VETH_A" up
  sleep 0.2 # the stamp of the orchestrator's last line
  local rows left t_stop
  rows=$(($(wc -l <"$OUT/fault-$name/trace.csv") - 1))
  # Detected = the participant on host A prints that the orchestrator stopped the run.
  t_stop=$(grep -m1 "$local_role: .*stopped" "$OUT/fault-$name.orchestrator.err" | cut -d' ' -f1)
  left=$(leftovers)
  echo "fault $name: stopped after $(((${t_stop:-t1} - t0) / 1000000)) ms, orchestrator exit $CODE_ORCH after $(((t1 - t0) / 1000000)) ms, far $CODE_FAR; $rows rows kept; left: $left"
  [ "$CODE_ORCH" = 1 ] || fail "fault $name: orchestrator exit $CODE_ORCH"
  [ "$rows" -gt 500 ] || fail "fault $name: trace lost ($rows rows)"
  [ "$left" = "0 files, 0 processes" ] || fail "fault $name: left behind $left"
  "$PY" - "$OUT/fault-$name.json" "$name" "$(((${t_stop:-t1} - t0) / 1000))" "$(((t1 - t0) / 1000))" "$CODE_ORCH" "$CODE_FAR" "$rows" "$left" \
    "$OUT/fault-$name.orchestrator.err" "$OUT/fault-$name.far.err" <<'EOF'
import json, sys
out, name, stop_us, exit_us, orch, far, rows, left, *errs = sys.argv[1:]
lines = lambda path: [l.strip() for l in open(path) if l.strip()]
last = lambda path: (lines(path) or [""])[-1]
unstamped = lambda line: line.split(" ", 1)[-1]
json.dump({"fault": name, "stopped_after_ms": int(stop_us) / 1000,
           "orchestrator_exit_after_ms": int(exit_us) / 1000, "exit_codes":
           {"orchestrator": int(orch), "far": int(far)}, "rows_kept": int(rows),
           "left_behind": left, "orchestrator": unstamped(last(errs[0])),
           "near": next((unstamped(l) for l in lines(errs[0]) if " imp-link: " in l and "CPU affinity" not in l), ""), "far": last(errs[1])},
          open(out, "w"), indent=1)
EOF
}
fault controller participant
ROLE=plant fault plant participant
fault near-link near
fault far-link far
fault network network

# ---- 4b. the far side killed mid-handshake: the controller has said hello, Start not yet sent --
# The near side is held (SIGSTOP) once the link is up, so the controller's hello reaches the far
# side but no verdict can come back; then the far side is killed and the near side released.
# The hold is a race against the handshake itself: on a loaded machine the verdict can be back
# before SIGSTOP lands (the far side then says "admitted"), or the far side gives the held near
# side up (60 ms of silence) before it can be killed. Such a try missed its window, not a check:
# it is said, and the fault is tried again, up to 5 times.
wait_for_line() { # wait_for_line FILE TEXT: ≤ 10 s, polled every ms
  for _ in $(seq 10000); do grep -q "$2" "$1" 2>/dev/null && return 0; sleep 0.001; done
  return 1
}
for try in 1 2 3 4 5; do
  rm -rf "$OUT/fault-handshake" "$OUT"/fault-handshake.*
  link_run fault-handshake scenarios/default.toml
  near= victim=
  for _ in $(seq 1000); do near=$(descendant "$ORCH" imp-link) && break; sleep 0.01; done # ≤ 10 s
  if [ -n "$near" ] && wait_for_line "$OUT/fault-handshake.far.err" "waiting up to"; then
    kill -STOP "$near"
    wait_for_line "$OUT/fault-handshake.far.err" "hello from" || fail "fault handshake: no hello"
    victim=$(descendant "$FAR" imp-link) || true
  fi
  missed=
  grep -q "admitted" "$OUT/fault-handshake.far.err" 2>/dev/null && missed="the verdict came back before the hold"
  [ -z "$victim" ] && missed=${missed:-"the far side ended before it could be killed"}
  t0=$(now_ns)
  [ -n "$victim" ] && kill -9 "$victim"
  [ -n "$near" ] && kill -CONT "$near"
  CODE_ORCH=0; wait "$ORCH" || CODE_ORCH=$?
  t1=$(now_ns)
  CODE_FAR=0; wait "$FAR" || CODE_FAR=$?
  # The controller, orphaned on host B, ends on its own once its orchestrator (the far side) is
  # silent or its node dead (docs/protocol.md, section 7): wait for it, bounded.
  for _ in $(seq 100); do [ -z "$(ip netns pids "$NS_B")" ] && break; sleep 0.05; done
  [ -z "$missed" ] && break
  echo "fault handshake, try $try: missed the window ($missed); trying again"
done
[ -z "$missed" ] || fail "fault handshake: missed the window in 5 tries ($missed)"
rows=$(($(wc -l <"$OUT/fault-handshake/trace.csv" 2>/dev/null || echo 1) - 1))
left=$(leftovers)
echo "fault handshake: orchestrator exit $CODE_ORCH after $(((t1 - t0) / 1000000)) ms, far $CODE_FAR; $rows rows; left: $left"
[ "$CODE_ORCH" = 1 ] || fail "fault handshake: orchestrator exit $CODE_ORCH"
[ "$rows" -le 0 ] || fail "fault handshake: the run started ($rows rows) before the far side was killed"
[ "$left" = "0 files, 0 processes" ] || fail "fault handshake: left behind $left"
"$PY" - "$OUT/fault-handshake.json" "$(((t1 - t0) / 1000))" "$CODE_ORCH" "$rows" "$left" \
  "$OUT/fault-handshake.orchestrator.err" <<'EOF2'
import json, sys
out, exit_us, orch, rows, left, err = sys.argv[1:]
lines = [l.split(" ", 1)[-1].strip() for l in open(err) if l.strip()]
json.dump({"orchestrator_exit_after_ms": int(exit_us) / 1000, "orchestrator_exit": int(orch),
           "rows": int(rows), "left_behind": left, "orchestrator": lines[-1] if lines else "",
           "near": next((l for l in lines if l.startswith("imp-link: ") and "CPU affinity" not in l), "")}, open(out, "w"), indent=1)
EOF2

left=$(leftovers)
echo "left behind after all runs: $left"
[ "$left" = "0 files, 0 processes" ] || fail "left behind after all runs: $left"
"$PY" "$ROOT/scripts/cross_host_report.py" "$OUT" >"$OUT/report.md"
cat "$OUT/report.md"
[ "$FAILED" = 0 ] && echo "cross-host: all checks passed" || { echo "cross-host: FAILED"; exit 1; }
