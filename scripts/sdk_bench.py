#!/usr/bin/env python3
"""What a controller written with the SDKs costs on the bus, against the built-in controller and
the hand-written iceoryx2 clients, in one run of this script (docs/sdk.md, "Measured").

    .venv/bin/python scripts/sdk_bench.py [--repeats 5] [--afap-s 5] [--realtime-s 10] [--out F]

Every case is the PI of scenarios/pi.toml (linear plant, slow valve) with the controller in its
own process, run afap for --afap-s of simulated time; the cases take turns, repeat by repeat,
so that a change of the machine's load hits all of them alike. Then, paced at 1 kHz for
--realtime-s, the built-in system controller and the Python SDK PI, for the ticks that started
late, each right after the machine's own wake floor for as long (`orchestrator bench
--wake-floor-only`: one thread sleeping to the same deadlines, docs/performance.md). Prints
medians (and ranges) and writes every figure as JSON. Run it from the repository
root after `cargo build --release --workspace` and `pip install ./python` into the venv whose
Python runs it.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ORCHESTRATOR = ROOT / "target/release/orchestrator"
PYTHON_DIR = str(Path(sys.executable).parent)


def system_with_built_in_controller(dir):
    """scenarios/systems/python-pi.toml with the built-in `pid` law as its controller."""
    text = (ROOT / "scenarios/systems/python-pi.toml").read_text()
    head, _, rest = text.partition('[[participant]]\nname = "controller"')
    _, _, connections = rest.partition("[[connection]]")
    built_in = (
        head
        + '[controller]\nkind = "pid"\nkp = 0.12\nki = 0.8\nkd = 0.0\n\n'
        + '[[participant]]\nname = "controller"\nkind = "controller"\n\n[[connection]]'
        + connections
    )
    path = Path(dir) / "built-in-pi.toml"
    path.write_text(built_in)
    return path


def external_loop(dir):
    """scenarios/pi.toml waiting for an external controller (docs/protocol.md)."""
    text = (ROOT / "scenarios/pi.toml").read_text()
    head, _, rest = text.partition("[controller]\n")
    _, _, tail = rest.partition("\n\n")
    path = Path(dir) / "external-pi.toml"
    path.write_text(head + '[controller]\nkind = "external"\n\n' + tail)
    return path


def run(scenario, out, pacing, duration_s, client=None, run_id=None):
    """One run; `client` (argv) is started beside it for a run that waits for one."""
    env = dict(os.environ, PATH=PYTHON_DIR + os.pathsep + os.environ.get("PATH", ""))
    args = [str(ORCHESTRATOR), "run", str(scenario), "--pacing", pacing]
    args += ["--duration-s", str(duration_s), "--out", str(out), "--no-record"]
    if run_id:
        args += ["--run-id", run_id]
    orchestrator = subprocess.Popen(
        args, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    helper = subprocess.Popen(client, cwd=ROOT, env=env, **quiet) if client else None
    _, stderr = orchestrator.communicate()
    if helper:
        helper.wait()
    if orchestrator.returncode != 0:
        sys.exit(f"{scenario}: exit {orchestrator.returncode}: {stderr}")
    summary = json.loads((Path(out) / "summary.json").read_text())
    return {"ticks_per_s": summary["ticks_per_s"], "late_ticks": summary.get("late_ticks")}


def wake_floor_late(duration_s, out):
    """Wake-ups of the machine's 1 kHz wake floor later than one period, of duration_s · 1000."""
    args = [str(ORCHESTRATOR), "bench", "--wake-floor-only", "--repeats", "1"]
    args += ["--realtime-1khz-s", str(duration_s), "--out", str(out)]
    subprocess.run(args, cwd=ROOT, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    figures = json.loads(Path(out).read_text())["figures"]
    late_pct = next(f["median"] for f in figures if f["name"] == "1 kHz floor: wake-ups later than one period")
    return round(late_pct / 100 * duration_s * 1000)


def cases(dir):
    built_in_system = system_with_built_in_controller(dir)
    loop = external_loop(dir)
    python_client = [sys.executable, "examples/python/pi_controller.py", "--kp", "0.12", "--ki", "0.8"]
    rust_client = [str(ROOT / "target/release/rust-external-controller"), "--kp", "0.12", "--ki", "0.8"]
    return {
        "loop, built-in controller": lambda out, d, i: run(ROOT / "scenarios/pi.toml", out, "afap", d),
        "loop, hand-written Python iceoryx2 client": lambda out, d, i: run(
            loop, out, "afap", d, python_client + ["--run-id", f"bench-py-{i}"], f"bench-py-{i}"
        ),
        "loop, hand-written Rust client": lambda out, d, i: run(
            loop, out, "afap", d, rust_client + ["--run-id", f"bench-rs-{i}"], f"bench-rs-{i}"
        ),
        "system, built-in controller": lambda out, d, i: run(built_in_system, out, "afap", d),
        "system, Rust SDK PI": lambda out, d, i: run(
            ROOT / "scenarios/systems/rust-pi.toml", out, "afap", d
        ),
        "system, Python SDK PI": lambda out, d, i: run(
            ROOT / "scenarios/systems/python-pi.toml", out, "afap", d
        ),
    }, built_in_system


def spread(values):
    return f"{statistics.median(values):8.0f}  ({min(values):.0f} – {max(values):.0f})"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--afap-s", type=float, default=5.0, help="simulated time of an afap run [s]")
    parser.add_argument("--realtime-s", type=float, default=10.0, help="length of a 1 kHz run [s]")
    parser.add_argument("--out", default="runs/sdk-bench.json")
    args = parser.parse_args()
    figures = {}
    with tempfile.TemporaryDirectory() as dir:
        afap, built_in_system = cases(dir)
        for repeat in range(args.repeats):
            for name, case in afap.items():
                out = Path(dir) / f"afap-{repeat}-{len(figures.get(name, []))}"
                figures.setdefault(name, []).append(case(out, args.afap_s, repeat)["ticks_per_s"])
        realtime = {}
        for name, scenario in [
            ("system, built-in controller", built_in_system),
            ("system, Python SDK PI", ROOT / "scenarios/systems/python-pi.toml"),
        ]:
            out = Path(dir) / f"realtime-{len(realtime)}"
            floor = wake_floor_late(args.realtime_s, Path(dir) / f"floor-{len(realtime)}.json")
            late = run(scenario, out, "realtime", args.realtime_s)["late_ticks"]
            realtime[name] = {"late_ticks": late, "wake_floor_late": floor}
    print(f"afap ticks/s, median (range) of {args.repeats}, {args.afap_s} s of simulated time each:")
    for name, values in figures.items():
        print(f"  {name:44} {spread(values)}")
    ticks = round(args.realtime_s * 1000)
    print(f"1 kHz realtime, {ticks} ticks, ticks started late (the wake floor right before: late wake-ups):")
    for name, paced in realtime.items():
        late, floor = paced["late_ticks"], paced["wake_floor_late"]
        ratio = f"{late / floor:.1f}× the floor" if floor else "the floor had none"
        print(f"  {name:44} {late:5}  (floor {floor}: {ratio})")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"afap_ticks_per_s": figures, "realtime": realtime}, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
