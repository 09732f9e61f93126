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


floor, unplaced = load("floor.json"), load("floor-unplaced.json")
lines = [
    "# Cross-host run over a veth pair (scripts/cross-host.sh)",
    "",
    f"Raw zenoh floor over the same veth: {floor['round_trips']} request/reply round trips "
    f"(121 B out, 33 B back), placed like the link sides: {floor_figures(floor)}. "
    f"Without placement: {floor_figures(unplaced)}.",
    "",
    "Every run across the link is placed (link sides on one CPU, participants on the other) "
    "unless it says otherwise.",
    "",
    "| run | where | loop latency p50 / p99 / p99.9 [µs] | ticks/s | p50 over floor | veth bytes | trace |",
    "|---|---|---|---:|---:|---:|---|",
]
for scen in ("pi", "tdof"):
    fig = load(f"afap-{scen}.json")
    for where in ("local", "link"):
        bus = fig[where]
        over = bus["latency_ns"]["p50"] / 1e3 - floor["p50_us"] if where == "link" else None
        lines.append(
            f"| {scen}.toml afap ({fig['ticks']} ticks) | {'one host' if where == 'local' else 'across the link'} "
            f"| {latency(bus)} | {bus['ticks_per_s']:.0f} | {'' if over is None else f'{over:+.1f} µs'} "
            f"| {fig['veth_bytes'] if where == 'link' else ''} | {'byte-identical' if where == 'link' else 'reference'} |"
        )
bus = load("afap-tdof-unplaced.json")["link"]
lines.append(
    f"| tdof.toml afap, without placement | across the link | {latency(bus)} | {bus['ticks_per_s']:.0f} "
    f"| {bus['latency_ns']['p50'] / 1e3 - floor['p50_us']:+.1f} µs | | byte-identical |"
)
for scen in ("pi", "tdof"):
    fig, ref = load(f"plant-{scen}.json"), load(f"afap-{scen}.json")["local"]
    bus = fig["link"]
    lines.append(
        f"| {scen}.toml afap ({fig['ticks']} ticks), plant on host B | across the link | {latency(bus)} "
        f"| {bus['ticks_per_s']:.0f} | {bus['latency_ns']['p50'] / 1e3 - floor['p50_us']:+.1f} µs | {fig['veth_bytes']} "
        f"| byte-identical to one host ({latency(ref)} µs) |"
    )
fig, ref = load("plant-fmu.json"), load("afap-pi.json")["local"]
bus = fig["link"]
lines.append(
    f"| pi.toml afap ({fig['ticks']} ticks), imp_plant.fmu on host B | across the link | {latency(bus)} "
    f"| {bus['ticks_per_s']:.0f} | {bus['latency_ns']['p50'] / 1e3 - floor['p50_us']:+.1f} µs | {fig['veth_bytes']} "
    f"| byte-identical to one host, FMU and native plant ({latency(ref)} µs native) |"
)
for name in ("rust", "python"):
    if (out / f"external-{name}.json").exists():
        fig = load(f"external-{name}.json")
        for where in ("local", "link"):
            bus = fig[where]
            lines.append(
                f"| pi.toml afap, {name} external controller | {'one host' if where == 'local' else 'across the link'} "
                f"| {latency(bus)} | {bus['ticks_per_s']:.0f} | | | {'byte-identical' if where == 'link' else 'reference'} |"
            )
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
