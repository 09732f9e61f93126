"""Markdown report of scripts/cross-host.sh from the JSON figures it wrote into OUT_DIR."""

import json
import pathlib
import sys

out = pathlib.Path(sys.argv[1])
load = lambda name: json.loads((out / name).read_text())
us = lambda ns: f"{ns / 1e3:.1f}"


def latency(bus):
    lat = bus["latency_ns"]
    return f"{us(lat['p50'])} / {us(lat['p99'])} / {us(lat['p999'])}"


def floor_figures(floor):
    return (
        f"p50 / p99 / p99.9 = {floor['p50_us']:.1f} / {floor['p99_us']:.1f} / "
        f"{floor['p999_us']:.1f} µs, {floor['round_trips_per_s']:.0f} round trips/s"
    )


floor, unplaced, plain_floor = load("floor.json"), load("floor-unplaced.json"), load("floor-insecure.json")
lines = [
    "# Cross-host run over a veth pair (scripts/cross-host.sh)",
    "",
    f"Raw zenoh floor over the same veth: {floor['round_trips']} request/reply round trips "
    f"(121 B out, 33 B back), placed like the link sides: {floor_figures(floor)}. "
    f"Without placement: {floor_figures(unplaced)}. Over plain TCP (`--insecure-link`), placed: "
    f"{floor_figures(plain_floor)}. Every run is mutual TLS unless it says plain TCP.",
    "",
    "Every run across the link is placed (link sides on one CPU, participants on the other) "
    "unless it says otherwise.",
    "",
    "| run | where | loop latency p50 / p99 / p99.9 [µs] | ticks/s | p50 over floor | veth bytes | trace |",
    "|---|---|---|---:|---:|---:|---|",
]


def row(run, where, bus, trace, veth="", over_floor=True):
    """One run's table row; `over_floor`: with its p50 minus the placed floor's."""
    over = f"{bus['latency_ns']['p50'] / 1e3 - floor['p50_us']:+.1f} µs" if over_floor else ""
    return f"| {run} | {where} | {latency(bus)} | {bus['ticks_per_s']:.0f} | {over} | {veth} | {trace} |"


for scen in ("pi", "tdof"):
    fig = load(f"afap-{scen}.json")
    run = f"{scen}.toml afap ({fig['ticks']} ticks)"
    lines.append(row(run, "one host", fig["local"], "reference", over_floor=False))
    lines.append(row(run, "across the link", fig["link"], "byte-identical", fig["veth_bytes"]))
unplaced_tdof = load("afap-tdof-unplaced.json")["link"]
lines.append(row("tdof.toml afap, without placement", "across the link", unplaced_tdof, "byte-identical"))
# The plant on host B: (figures, scenario, what runs there, trace note, what the reference is).
one_host = "byte-identical to one host"
plant_remote = [(f"plant-{scen}.json", scen, "plant on host B", one_host, "") for scen in ("pi", "tdof")]
plant_remote.append(("plant-fmu.json", "pi", "imp_plant.fmu on host B", f"{one_host}, FMU and native plant", " native"))
for name, scen, what, trace, reference in plant_remote:
    fig, ref = load(name), load(f"afap-{scen}.json")["local"]
    run = f"{scen}.toml afap ({fig['ticks']} ticks), {what}"
    trace = f"{trace} ({latency(ref)} µs{reference})"
    lines.append(row(run, "across the link", fig["link"], trace, fig["veth_bytes"]))
for name in ("rust", "python"):
    if (out / f"external-{name}.json").exists():
        fig = load(f"external-{name}.json")
        run = f"pi.toml afap, {name} external controller"
        lines.append(row(run, "one host", fig["local"], "reference", over_floor=False))
        lines.append(row(run, "across the link", fig["link"], "byte-identical", over_floor=False))
lines += [
    "",
    "| system run afap, participant on host B | ticks | its round trip p50 / p99 [µs], one host | across the link | over the floor's p50 | ticks/s one host / link | trace |",
    "|---|---:|---|---|---:|---|---|",
]
for name, what in (("sensor", "sensor.toml, built-in sensor"), ("rust-pi", "rust-pi.toml, Rust SDK PI"),
                   ("python-pi", "python-pi.toml, Python SDK PI")):
    if not (out / f"system-system-{name}.json").exists():
        continue
    fig = load(f"system-system-{name}.json")
    here, there = fig["local"], fig["link"]
    rt = lambda s: f"{us(s['round_trip_ns']['p50'])} / {us(s['round_trip_ns']['p99'])}"
    lines.append(f"| {what} | {there['ticks']} | {rt(here)} | {rt(there)} | "
                 f"{there['round_trip_ns']['p50'] / 1e3 - floor['p50_us']:+.1f} µs | "
                 f"{here['ticks_per_s']:.0f} / {there['ticks_per_s']:.0f} | byte-identical |")
lines += [
    "",
    "| TLS against plain TCP, same script | loop latency p50 / p99 / p99.9 [µs], TLS | the same, plain TCP | p50 TLS − plain | ticks/s TLS / plain |",
    "|---|---|---|---:|---|",
]
cost = [
    ("raw zenoh floor (round trip)", None, None),
    ("pi.toml afap", load("afap-pi.json")["link"], load("afap-pi-insecure.json")["link"]),
    ("tdof.toml afap", load("afap-tdof.json")["link"], load("afap-tdof-insecure.json")["link"]),
    ("default.toml realtime 1 kHz", load("realtime.json")["link"], load("realtime-insecure.json")["link"]),
]
for name, tls, plain in cost:
    if tls is None:
        f = lambda fl: f"{fl['p50_us']:.1f} / {fl['p99_us']:.1f} / {fl['p999_us']:.1f}"
        lines.append(f"| {name} | {f(floor)} | {f(plain_floor)} | {floor['p50_us'] - plain_floor['p50_us']:+.1f} µs | "
                     f"{floor['round_trips_per_s']:.0f} / {plain_floor['round_trips_per_s']:.0f} |")
        continue
    lines.append(f"| {name} | {latency(tls)} | {latency(plain)} | "
                 f"{(tls['latency_ns']['p50'] - plain['latency_ns']['p50']) / 1e3:+.1f} µs | "
                 f"{tls['ticks_per_s']:.0f} / {plain['ticks_per_s']:.0f} |")
cap = load("capture.json")
lines += [
    "",
    f"Encryption: of {cap['rows']} trace rows of `pi.toml`, {cap['values_in_plain_capture']} f64 values appear as "
    f"their 8 bytes in the capture of the plain-TCP run ({cap['plain_capture_bytes']} B), "
    f"{cap['of_those_in_tls_capture']} of them in the capture of the TLS run ({cap['tls_capture_bytes']} B); e.g. "
    + ", ".join(f"tick {e['tick']}: {e['value']} = {e['bytes']}" for e in cap["examples"]) + ".",
    "",
    "| intruder on host C, during the realtime run | endpoint | TCP port reachable | zenoh session | samples received | refused after | zenoh says |",
    "|---|---|---|---|---:|---:|---|",
]
for case, what in (("no-cert", "TLS, no client certificate"), ("other-ca", "TLS, certificate of another CA"), ("plain", "plain TCP")):
    r = load(f"intruder-{case}.json")
    lines.append(f"| {what} | {r['endpoint']} | {'yes' if r['tcp_reachable'] else 'no'} | "
                 f"{'opened' if r['connected'] else 'refused'} | {r['samples']} | {r.get('refused_after_s', 0):.2f} s | {r['error'][:120]} |")
lines.append(f"\nHost C's veth received {load('intruder-bytes.json')['c_rx_bytes']} bytes in all (handshakes and refusals); "
             "the realtime run it tried to join is byte-identical to the one on one host.")
rt = load("realtime.json")
lines += [
    "",
    "| realtime 1 kHz, default.toml | loop latency p50 / p99 / p99.9 [µs] | deadline misses | t_eff p50 / p99.9 [ms] | ω_b bound p50 / p99.9 [rad/s] |",
    "|---|---|---:|---|---|",
]
for where in ("local", "link"):
    bus = rt[where]
    d = bus["dead_time"]
    lines.append(
        f"| {'one host' if where == 'local' else 'across the link'} | {latency(bus)} | "
        f"{bus['deadline_misses']} / {bus['ticks']} ({100 * bus['deadline_misses'] / bus['ticks']:.2f} %) | {d['t_eff_p50_s'] * 1e3:.3f} / {d['t_eff_p999_s'] * 1e3:.3f} | "
        f"{d['bandwidth_bound_p50_rad_s']:.0f} / {d['bandwidth_bound_p999_rad_s']:.0f} |"
    )
if (out / "bench.json").exists():
    bench = {f["name"]: f["median"] for f in load("bench.json")["figures"]}
    floor_1khz = lambda what: bench[f"1 kHz floor: {what}"]
    lines += [
        "",
        f"Machine wake-up floor in the same run (`orchestrator bench`, one thread sleeping to 1 kHz "
        f"deadlines for 3 s as a participant waits): {floor_1khz('wake-ups later than one period'):.2f} % "
        f"of wake-ups later than one period, lateness p99 / p99.9 = {floor_1khz('lateness p99'):.0f} / "
        f"{floor_1khz('lateness p99.9'):.0f} µs. A tick needs two processes to wake on one host and four "
        f"across the link (plant, both link sides, controller).",
    ]
else:
    lines += ["", "Machine wake-up floor: not measured (`orchestrator bench` failed, see bench.out)."]
lines += [
    "",
    "| fault (after 1 s of a 3 s realtime run) | run stopped after | orchestrator exited after | exit codes orchestrator / far | rows kept | left behind | orchestrator says | near side says |",
    "|---|---:|---:|---|---:|---|---|---|",
]
for name in ("controller", "plant", "near-link", "far-link", "network"):
    f = load(f"fault-{name}.json")
    c = f["exit_codes"]
    lines.append(
        f"| {name} | {f['stopped_after_ms']:.0f} ms | {f['orchestrator_exit_after_ms']:.0f} ms | {c['orchestrator']} / {c['far']} "
        f"| {f['rows_kept']} | {f['left_behind']} | {f['orchestrator'][:160]} | {f['near'][:200]} |"
    )
h = load("fault-handshake.json")
lines += [
    "",
    f"Far side killed mid-handshake (the controller's hello across, no verdict back yet): the orchestrator exited "
    f"{h['orchestrator_exit']} after {h['orchestrator_exit_after_ms']:.0f} ms with {h['rows']} rows, "
    f"left behind {h['left_behind']} (the orphaned controller included); orchestrator: "
    f"`{h['orchestrator']}`; near side: `{h['near']}`.",
]
print("\n".join(lines))
