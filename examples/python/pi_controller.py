#!/usr/bin/env python3
"""External PI controller for the IMP co-simulation bus, using the official iceoryx2 package.

It implements docs/protocol.md from scratch (no code of ours): payload structs, handshake, Start,
one command per state sample, Stop, and the orchestrator watchdog.

    pip install iceoryx2==0.10.0
    orchestrator run scenario.toml --external-controller --run-id demo   # [controller] kind = "external"
    python3 examples/python/pi_controller.py --run-id demo --kp 0.12 --ki 0.8

The control law is the discrete PI of section 5.4.2.2 at the bus step, in the plant's
nondimensional time (dt_nd = dt_s / tau_s from the Start message), evaluated operation for
operation as docs/controllers.md ("Exact evaluation order") writes it, so that its commands equal
the built-in `pid` kind's bit for bit:
    u_k = I_k + (Kp r_k + (-Kp) y_k),   I_{k+1} = I_k + ((Ki dt_nd) r_k + (-(Ki dt_nd)) y_k),
the update withheld while u_k is beyond the anti-windup limits (the tighter of the command range
and the area-limit range at each end) and the update pushes it further out (conditional
integration), and u_k clamped to the command range.
"""

import argparse
import ctypes
import os
import signal
import sys
import time

import iceoryx2 as iox2

SCHEMA_VERSION = 2
HELLO_MAGIC = int.from_bytes(b"IMPHELLO", "little")
ROLE_CONTROLLER = 2
KIND_START, KIND_STOP, KIND_HEARTBEAT = 1, 2, 3
STOP_REASONS = {1: "completed", 2: "interrupted", 3: "participant lost", 4: "stalled", 5: "error"}
PACING_REALTIME = 1
FLAG_FINAL = 1
ORCHESTRATOR_SILENCE_LIMIT_NS = 2_000_000_000
HELLO_RETRY_NS = 200_000_000
CONTROL_CHECK_NS = 1_000_000
# How overdue an input must be before asking whether the orchestrator is still there, and how
# often to ask then (protocol section 7).
LIVENESS_CHECK_NS = 20_000_000
# In realtime pacing, sleep until this long before a state sample is due, then poll.
WAKE_MARGIN_NS = 300_000


def wire_type(type_name: str, fields: str):
    """A ctypes struct laid out as docs/protocol.md's table for `type_name` ("name:type ...")."""
    types = {"u8x32": ctypes.c_uint8 * 32, "u8x120": ctypes.c_uint8 * 120, "u32": ctypes.c_uint32,
             "u64": ctypes.c_uint64, "f64": ctypes.c_double}
    layout = [(name, types[kind]) for name, kind in (field.split(":") for field in fields.split())]
    return type(type_name, (ctypes.Structure,), {"_fields_": layout, "type_name": staticmethod(lambda: type_name)})


# Section 3 of docs/protocol.md, field for field.
Hello = wire_type("imp::Hello", "magic:u64 schema_version:u32 role:u32 pid:u32 state_size:u32 "
                  "command_size:u32 control_size:u32 nonce:u64 name:u8x32")
Verdict = wire_type("imp::Verdict", "magic:u64 nonce:u64 accepted:u32 schema_version:u32 message:u8x120")
ControlSample = wire_type("imp::ControlSample", "schema_version:u32 kind:u32 steps:u64 dt_s:f64 tau_s:f64 "
                          "epoch_ns:u64 command_min:f64 command_max:f64 pacing:u32 transport_delay_ticks:u32 "
                          "stop_reason:u32 reserved:u32 sent_ns:u64 area_limit_command_min:f64 "
                          "area_limit_command_max:f64")
StateSample = wire_type("imp::StateSample", "schema_version:u32 flags:u32 tick:u64 t_s:f64 reference:f64 "
                        "velocity:f64 pressure:f64 valve_area:f64 position:f64 disturbance:f64 "
                        "shaft_torque_nm:f64 hydraulic_power_w:f64 pump_efficiency:f64 published_ns:u64 "
                        "prev_command_received_ns:u64 prev_loop_latency_ns:u64")
CommandSample = wire_type("imp::CommandSample", "schema_version:u32 reserved:u32 tick:u64 command:f64 published_ns:u64")


class RunEnded(Exception):
    """The orchestrator stopped the run, or vanished."""


class Terminated(Exception):
    """SIGTERM (SIGINT arrives as KeyboardInterrupt): leave through the normal path, ports
    dropped, exit 128 + the signal as a shell reports it."""


def on_sigterm(signal_number, _frame):
    raise Terminated(signal_number)


class Pi:
    """Discrete PI with conditional-integration anti-windup (see module docstring)."""

    def __init__(self, kp: float, ki: float, start: "ControlSample"):
        self.kp = kp
        self.ki_dt = ki * (start.dt_s / start.tau_s)
        self.low, self.high = start.command_min, start.command_max
        self.windup_low = max(start.command_min, start.area_limit_command_min)
        self.windup_high = min(start.command_max, start.area_limit_command_max)
        self.integral = 0.0

    def step(self, reference: float, velocity: float) -> float:
        unclamped = self.integral + (self.kp * reference + (-self.kp) * velocity)
        following = self.integral + (self.ki_dt * reference + (-self.ki_dt) * velocity)
        push = following - self.integral
        if not ((unclamped > self.windup_high and push > 0) or (unclamped < self.windup_low and push < 0)):
            self.integral = following
        return min(max(unclamped, self.low), self.high)


def service(node, run_id: str, channel: str):
    return node.service_builder(iox2.ServiceName.new(f"imp/{run_id}/{channel}"))


def open_handshake_services(node, run_id: str, timeout_s: float):
    """Opens hello and verdict, waiting for the orchestrator to create them."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            hello = service(node, run_id, "hello").publish_subscribe(Hello).open()
            verdict = service(node, run_id, "verdict").publish_subscribe(Verdict).open()
            return hello, verdict
        except iox2.PublishSubscribeOpenError as error:
            if time.monotonic() > deadline:
                sys.exit(f"pi_controller: run {run_id} did not appear within {timeout_s} s ({error})")
            time.sleep(0.01)


def join(node, run_id: str, name: str, timeout_s: float) -> None:
    """Handshake (protocol section 4); exits with the orchestrator's message when refused."""
    hello_service, verdict_service = open_handshake_services(node, run_id, timeout_s)
    verdicts = verdict_service.subscriber_builder().create()
    hellos = hello_service.publisher_builder().create()
    nonce = int.from_bytes(os.urandom(8), "little")
    hello = Hello(
        magic=HELLO_MAGIC,
        schema_version=SCHEMA_VERSION,
        role=ROLE_CONTROLLER,
        pid=os.getpid(),
        state_size=ctypes.sizeof(StateSample),
        command_size=ctypes.sizeof(CommandSample),
        control_size=ctypes.sizeof(ControlSample),
        nonce=nonce,
    )
    hello.name[: len(name.encode()[:32])] = name.encode()[:32]
    deadline = time.monotonic_ns() + int(timeout_s * 1e9)
    next_hello = 0
    while time.monotonic_ns() < deadline:
        if time.monotonic_ns() >= next_hello:
            hellos.send_copy(hello)
            next_hello = time.monotonic_ns() + HELLO_RETRY_NS
        sample = verdicts.receive()
        while sample is not None:
            verdict = sample.payload().contents
            if verdict.magic == HELLO_MAGIC and verdict.nonce == nonce:
                if verdict.accepted != 1:
                    message = bytes(verdict.message).split(b"\0")[0].decode(errors="replace")
                    sys.exit(f"pi_controller: refused by the orchestrator: {message}")
                return
            sample = verdicts.receive()
        time.sleep(0.001)
    sys.exit(f"pi_controller: no verdict from run {run_id} within {timeout_s} s")


class Control:
    """The control channel: Start, Stop, heartbeats, and the orchestrator watchdog."""

    def __init__(self, service_factory):
        self.service_factory = service_factory
        self.subscriber = service_factory.subscriber_builder().create()
        self.last_heard_ns = time.monotonic_ns()
        self.next_check_ns = 0
        self.next_liveness_check_ns = 0

    def check_alive(self) -> None:
        """Raises RunEnded once the control service has lost its only publisher, the
        orchestrator (iceoryx2's stale-resource cleanup removes a killed process's ports); asks
        at most every LIVENESS_CHECK_NS."""
        now = time.monotonic_ns()
        if now < self.next_liveness_check_ns:
            return
        self.next_liveness_check_ns = now + LIVENESS_CHECK_NS
        if self.service_factory.dynamic_config.number_of_publishers == 0:
            raise RunEnded("the orchestrator is gone (its control publisher disappeared)")

    def poll(self):
        """Returns a Start message if one arrived; raises RunEnded on Stop or silence."""
        now = time.monotonic_ns()
        self.next_check_ns = now + CONTROL_CHECK_NS
        start = None
        sample = self.subscriber.receive()
        while sample is not None:
            message = sample.payload().contents
            self.last_heard_ns = now
            if message.schema_version != SCHEMA_VERSION:
                raise RunEnded(f"control message of schema v{message.schema_version}")
            if message.kind == KIND_STOP:
                raise RunEnded(f"stopped by the orchestrator ({STOP_REASONS.get(message.stop_reason, 'unknown')})")
            if message.kind == KIND_START:
                start = ControlSample.from_buffer_copy(message)
            sample = self.subscriber.receive()
        if now - self.last_heard_ns > ORCHESTRATOR_SILENCE_LIMIT_NS:
            raise RunEnded("no message from the orchestrator for 2 s; assuming it is gone")
        return start

    def poll_if_due(self) -> None:
        if time.monotonic_ns() >= self.next_check_ns and self.poll() is not None:
            raise RunEnded("a second Start during the run")


def receive_state(states, control: Control, due_ns: int) -> StateSample:
    """Waits for the next state sample: sleeps until shortly before it is due, then polls,
    yielding the core between polls to whoever shares it (the plant, in lock-step, or a link)."""
    wake_ns = due_ns - WAKE_MARGIN_NS
    overdue_from_ns = max(due_ns, time.monotonic_ns()) + LIVENESS_CHECK_NS
    while True:
        control.poll_if_due()
        sample = states.receive()
        if sample is not None:
            return StateSample.from_buffer_copy(sample.payload().contents)
        now = time.monotonic_ns()
        if now > overdue_from_ns:
            control.check_alive()
        if now < wake_ns:
            time.sleep(min((wake_ns - now) * 1e-9, 0.001))
        else:
            os.sched_yield()


def run(args) -> int:
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    # iceoryx2's own handler would swallow SIGINT: it is disabled, and KeyboardInterrupt (also
    # where the shell started this in the background with SIGINT ignored) and SIGTERM end the
    # client through the path below instead.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, on_sigterm)
    node = (iox2.NodeBuilder.new().name(iox2.NodeName.new("imp-python-pi"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled).create(iox2.ServiceType.Ipc))
    try:
        join(node, args.run_id, args.name, args.join_timeout_s)

        # Every port right after admission, so the orchestrator can send Start (protocol section 4).
        control = Control(service(node, args.run_id, "control").publish_subscribe(ControlSample).open())
        states = service(node, args.run_id, "state").publish_subscribe(StateSample).open().subscriber_builder().buffer_size(4).create()
        command_ready = service(node, args.run_id, "command_ready").event().open().notifier_builder().create()
        commands = (
            service(node, args.run_id, "command")
            .publish_subscribe(CommandSample)
            .open()
            .publisher_builder()
            .backpressure_strategy(iox2.BackpressureStrategy.RetryUntilDelivered)
            .create()
        )

        start = None
        while start is None:
            start = control.poll()
            control.check_alive()
            time.sleep(0.001)
        pi = Pi(args.kp, args.ki, start)
        dt_ns = round(start.dt_s * 1e9)
        realtime = start.pacing == PACING_REALTIME
        print(f"pi_controller: run {args.run_id}: {start.steps} ticks of {start.dt_s} s, kp {args.kp}, ki {args.ki}", file=sys.stderr)
        for tick in range(start.steps):
            due_ns = start.epoch_ns + tick * dt_ns if realtime else 0
            state = receive_state(states, control, due_ns)
            if state.tick != tick or state.flags & FLAG_FINAL:
                raise RunEnded(f"protocol: expected state {tick}, got {state.tick} (flags {state.flags})")
            command = CommandSample(
                schema_version=SCHEMA_VERSION,
                tick=tick,
                command=pi.step(state.reference, state.velocity),
                published_ns=time.monotonic_ns(),
            )
            commands.send_copy(command)
            command_ready.notify()
        while True:
            control.poll()
            control.check_alive()
            time.sleep(0.001)
    except RunEnded as ended:
        reason = str(ended)
        print(f"pi_controller: {reason}", file=sys.stderr)
        return 0 if reason.endswith("(completed)") else 1
    except (KeyboardInterrupt, Terminated) as interrupted:
        number = signal.SIGINT if isinstance(interrupted, KeyboardInterrupt) else interrupted.args[0]
        print(f"pi_controller: {signal.Signals(number).name}: leaving the run", file=sys.stderr)
        return 128 + number


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-id", required=True, help="run to join (services imp/<run-id>/...)")
    parser.add_argument("--kp", type=float, default=0.12, help="proportional gain (default: §5.4.2.2)")
    parser.add_argument("--ki", type=float, default=0.8, help="integral gain [1/tau] (default: §5.4.2.2)")
    parser.add_argument("--name", default="python-pi", help="name shown by the orchestrator")
    parser.add_argument("--join-timeout-s", type=float, default=30.0, help="how long to wait for the run [s]")
    return run(parser.parse_args())


if __name__ == "__main__":
    sys.exit(main())
