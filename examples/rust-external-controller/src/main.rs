//! A standalone external controller for the IMP co-simulation bus: a discrete PI at the bus step.
//!
//! It depends only on the wire structs (`imp-schemas`, and `imp-loop-wire` without its seats'
//! runtime), `iceoryx2` and `libc` (its SIGINT/SIGTERM handler), and implements
//! docs/protocol.md directly: handshake on `hello`/`verdict`, Start on `control`, one command per
//! state sample, orchestrator watchdog (heartbeat silence and iceoryx2 dead-node detection), Stop.
//!
//! ```text
//! orchestrator run scenario.toml --external-controller --run-id demo
//! rust-external-controller --run-id demo [--kp 0.12] [--ki 0.8]
//! ```

use std::process::ExitCode;
use std::sync::atomic::{AtomicI32, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeState;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_loop_wire::{
    CommandSample, ControlKind, ControlSample, Hello, Role, StartParams, StateSample,
};
use imp_schemas::{StopReason, Verdict, HELLO_MAGIC, SCHEMA_VERSION};

/// No control message for this long means the orchestrator is gone (protocol section 7).
const ORCHESTRATOR_SILENCE_LIMIT: Duration = Duration::from_secs(2);
/// Check the control channel this often while waiting for a state sample.
const CONTROL_CHECK: Duration = Duration::from_millis(1);
/// Ask iceoryx2 this often whether the orchestrator's node is still alive (a killed orchestrator
/// sends no more heartbeats, but this notices it 100 times sooner), and only once a state sample
/// is this late.
const LIVENESS_CHECK: Duration = Duration::from_millis(20);
/// Polls of the state subscriber before each further poll yields the core (the bus's
/// spin-yield wait, docs/protocol.md "Waiting"): a state that arrives within ~10-20 µs is caught
/// spinning; a later one (the next realtime tick, a plant behind a network link) leaves the core
/// to the processes that produce it.
const SPIN_POLLS: u32 = 200;

type Error = Box<dyn std::error::Error>;

/// Command-line settings.
struct Args {
    run_id: String,
    kp: f64,
    ki: f64,
    join_timeout: Duration,
}

/// `--help`: the options with their units and defaults (no argument-parser dependency, so the
/// example stays wire structs + iceoryx2 only).
const HELP: &str = "\
A standalone discrete PI controller that joins a running IMP bus run as its external controller
(docs/protocol.md). Start the run with `orchestrator run SCENARIO --external-controller --run-id ID`.

Usage: rust-external-controller --run-id ID [OPTIONS]

Options:
  --run-id ID          Run to join; its services live under imp/ID/ (required)
  --kp KP              Proportional gain [-] [default: 0.12]
  --ki KI              Integral gain per plant time constant tau [1/tau] [default: 0.8]
  --join-timeout-s S   How long to wait for the run to appear and admit us [s] [default: 30]
  -h, --help           Print this help
";

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        run_id: String::new(),
        kp: 0.12,
        ki: 0.8,
        join_timeout: Duration::from_secs(30),
    };
    let mut words = std::env::args().skip(1);
    while let Some(flag) = words.next() {
        let mut value = || words.next().ok_or(format!("{flag} needs a value"));
        let number = |text: String| text.parse::<f64>().map_err(|e| format!("{flag}: {e}"));
        match flag.as_str() {
            "-h" | "--help" => {
                print!("{HELP}");
                std::process::exit(0);
            }
            "--run-id" => args.run_id = value()?,
            "--kp" => args.kp = number(value()?)?,
            "--ki" => args.ki = number(value()?)?,
            "--join-timeout-s" => args.join_timeout = Duration::from_secs_f64(number(value()?)?),
            _ => return Err(format!("unknown argument {flag}\nusage: rust-external-controller --run-id ID [--kp KP] [--ki KI] [--join-timeout-s S]")),
        }
    }
    if args.run_id.is_empty() {
        return Err("--run-id is required".into());
    }
    Ok(args)
}

/// Discrete PI of docs/controllers.md ("Exact evaluation order"), operation for operation, so
/// its commands equal the built-in `pid` kind's bit for bit: u_k = I_k + (Kp r_k + (-Kp) y_k),
/// I_{k+1} = I_k + ((Ki dt_nd) r_k + (-(Ki dt_nd)) y_k), the update withheld while u_k is beyond
/// the anti-windup limits and the update pushes further out, u_k clamped to the command range.
struct Pi {
    kp: f64,
    ki_dt: f64,
    command_range: (f64, f64),
    anti_windup: (f64, f64),
    integral: f64,
}

impl Pi {
    fn new(kp: f64, ki: f64, start: &StartParams) -> Pi {
        let (range, area_limit) = (start.command_range, start.area_limit_command_range);
        Pi {
            kp,
            ki_dt: ki * (start.dt_s / start.tau_s),
            command_range: range,
            anti_windup: (range.0.max(area_limit.0), range.1.min(area_limit.1)),
            integral: 0.0,
        }
    }

    fn step(&mut self, reference: f64, velocity: f64) -> f64 {
        let unclamped = self.integral + (self.kp * reference + (-self.kp) * velocity);
        let next = self.integral + (self.ki_dt * reference + (-self.ki_dt) * velocity);
        let push = next - self.integral;
        let (low, high) = self.anti_windup;
        if !((unclamped > high && push > 0.0) || (unclamped < low && push < 0.0)) {
            self.integral = next;
        }
        unclamped.clamp(self.command_range.0, self.command_range.1)
    }
}

/// How the run ended from our side.
enum Ended {
    Stopped(StopReason),
    OrchestratorGone,
    /// SIGINT or SIGTERM (Ctrl-C, `kill`).
    Signal(i32),
}

/// The termination signal received, 0 before one. The node's own signal handling is off: it
/// only sets a flag that iceoryx2 reads in `Node::wait`, which this loop never calls, so Ctrl-C
/// would go unnoticed until the run ends.
static TERMINATION: AtomicI32 = AtomicI32::new(0);

extern "C" fn on_termination(signal: libc::c_int) {
    TERMINATION.store(signal, Ordering::Relaxed);
}

fn install_termination_handlers() {
    for signal in [libc::SIGINT, libc::SIGTERM] {
        // SAFETY: the handler only stores into an atomic, which is async-signal-safe.
        unsafe { libc::signal(signal, on_termination as *const () as libc::sighandler_t) };
    }
}

/// `Err(Ended::Signal)` once SIGINT or SIGTERM has arrived.
fn terminated() -> Result<(), Ended> {
    match TERMINATION.load(Ordering::Relaxed) {
        0 => Ok(()),
        signal => Err(Ended::Signal(signal)),
    }
}

fn service_name(run_id: &str, channel: &str) -> Result<ServiceName, Error> {
    Ok(ServiceName::new(&format!("imp/{run_id}/{channel}"))?)
}

/// Handshake (protocol section 4): hello until the verdict for our nonce arrives.
fn join(node: &Node<ipc::Service>, args: &Args) -> Result<Result<(), Ended>, Error> {
    let started = Instant::now();
    let open =
        |channel: &str| service_name(&args.run_id, channel).map(|name| node.service_builder(&name));
    let (hello_service, verdict_service) = loop {
        let hello = open("hello")?.publish_subscribe::<Hello>().open();
        let verdict = open("verdict")?.publish_subscribe::<Verdict>().open();
        match (hello, verdict) {
            (Ok(hello), Ok(verdict)) => break (hello, verdict),
            _ if terminated().is_err() => return Ok(terminated()),
            _ if started.elapsed() > args.join_timeout => {
                return Err(format!(
                    "run {} did not appear within {:?}",
                    args.run_id, args.join_timeout
                )
                .into())
            }
            _ => std::thread::sleep(Duration::from_millis(10)),
        }
    };
    let verdicts = verdict_service.subscriber_builder().create()?;
    let hellos = hello_service.publisher_builder().create()?;
    let nonce = started.elapsed().as_nanos() as u64
        ^ (u64::from(std::process::id()) << 32)
        ^ 0x9E37_79B9_7F4A_7C15;
    let hello = Hello::new(
        Role::Controller,
        std::process::id(),
        nonce,
        "rust-external-pi",
    );
    let mut last_hello: Option<Instant> = None;
    while started.elapsed() < args.join_timeout {
        if let Err(ended) = terminated() {
            return Ok(Err(ended));
        }
        if last_hello.is_none_or(|t| t.elapsed() > Duration::from_millis(200)) {
            hellos.send_copy(hello)?;
            last_hello = Some(Instant::now());
        }
        while let Some(verdict) = verdicts.receive()? {
            if verdict.magic == HELLO_MAGIC && verdict.nonce == nonce {
                return match verdict.is_accepted() {
                    true => Ok(Ok(())),
                    false => {
                        Err(format!("refused by the orchestrator: {}", verdict.message()).into())
                    }
                };
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Err(format!(
        "no verdict from run {} within {:?}",
        args.run_id, args.join_timeout
    )
    .into())
}

/// The control channel and the orchestrator watchdog.
struct Control {
    subscriber: Subscriber<ipc::Service, ControlSample, ()>,
    last_heard: Instant,
    /// The node of the control service's publisher: the orchestrator.
    orchestrator: Option<UniqueNodeId>,
    last_liveness_check: Instant,
}

impl Control {
    /// Drains control messages: `Ok(Some(start))` on Start, `Err(ended)` on Stop, silence or
    /// (if `ask_liveness`: the check costs ~0.2 ms, so not while a state is due) a dead node.
    fn poll(&mut self, ask_liveness: bool) -> Result<Result<Option<StartParams>, Ended>, Error> {
        if let Err(ended) = terminated() {
            return Ok(Err(ended));
        }
        let mut start = None;
        while let Some(message) = self.subscriber.receive()? {
            self.last_heard = Instant::now();
            if message.schema_version != SCHEMA_VERSION {
                return Err(
                    format!("control message of schema v{}", message.schema_version).into(),
                );
            }
            match message.kind() {
                Some(ControlKind::Stop) => {
                    return Ok(Err(Ended::Stopped(StopReason::from_wire(
                        message.stop_reason,
                    ))))
                }
                Some(ControlKind::Start) => start = message.start_params(),
                Some(ControlKind::Heartbeat) | None => {}
            }
        }
        if self.last_heard.elapsed() > ORCHESTRATOR_SILENCE_LIMIT
            || (ask_liveness && self.orchestrator_dead())
        {
            return Ok(Err(Ended::OrchestratorGone));
        }
        Ok(Ok(start))
    }

    /// Whether iceoryx2 reports the orchestrator's node dead (its process is gone), checked at
    /// most every [`LIVENESS_CHECK`].
    fn orchestrator_dead(&mut self) -> bool {
        let Some(node_id) = self.orchestrator else {
            return false;
        };
        if self.last_liveness_check.elapsed() < LIVENESS_CHECK {
            return false;
        }
        self.last_liveness_check = Instant::now();
        matches!(
            Node::<ipc::Service>::state_of(Config::global_config(), node_id),
            Ok(Some(NodeState::Dead(_)) | None)
        )
    }
}

fn run(args: &Args) -> Result<Ended, Error> {
    set_log_level_from_env_or(LogLevel::Error);
    install_termination_handlers();
    let node = NodeBuilder::new()
        .name(&NodeName::new("imp-rust-external-pi")?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()?;
    if let Err(ended) = join(&node, args)? {
        return Ok(ended);
    }

    // Every port right after admission, so the orchestrator can send Start.
    let open =
        |channel: &str| service_name(&args.run_id, channel).map(|name| node.service_builder(&name));
    let control_service = open("control")?
        .publish_subscribe::<ControlSample>()
        .open()?;
    let mut orchestrator = None;
    control_service
        .dynamic_config()
        .list_publishers(|publisher| {
            orchestrator = Some(publisher.node_id);
            CallbackProgression::Stop
        });
    let mut control = Control {
        subscriber: control_service.subscriber_builder().create()?,
        last_heard: Instant::now(),
        orchestrator,
        last_liveness_check: Instant::now(),
    };
    let states = open("state")?
        .publish_subscribe::<StateSample>()
        .open()?
        .subscriber_builder()
        .buffer_size(4)
        .create()?;
    let command_ready = open("command_ready")?
        .event()
        .open()?
        .notifier_builder()
        .create()?;
    let commands = open("command")?
        .publish_subscribe::<CommandSample>()
        .open()?
        .publisher_builder()
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .create()?;

    let start = loop {
        match control.poll(true)? {
            Err(ended) => return Ok(ended),
            Ok(Some(start)) => break start,
            Ok(None) => std::thread::sleep(Duration::from_millis(1)),
        }
    };
    eprintln!(
        "rust-external-controller: run {}: {} ticks of {} s, kp {}, ki {}",
        args.run_id, start.steps, start.dt_s, args.kp, args.ki
    );
    let mut pi = Pi::new(args.kp, args.ki, &start);
    for tick in 0..start.steps {
        let waiting_since = Instant::now();
        let mut last_check = Instant::now();
        let mut polls = 0u32;
        let state = loop {
            if let Some(sample) = states.receive()? {
                break *sample;
            }
            if last_check.elapsed() > CONTROL_CHECK {
                if let Err(ended) = control.poll(waiting_since.elapsed() > LIVENESS_CHECK)? {
                    return Ok(ended);
                }
                last_check = Instant::now();
            }
            polls = polls.saturating_add(1);
            match polls > SPIN_POLLS {
                true => std::thread::yield_now(),
                false => std::hint::spin_loop(),
            }
        };
        if state.tick != tick || state.is_final() {
            return Err(format!(
                "expected state {tick}, got {} (flags {:#x})",
                state.tick, state.flags
            )
            .into());
        }
        let command = pi.step(state.reference, state.velocity);
        commands.send_copy(CommandSample {
            schema_version: SCHEMA_VERSION,
            reserved: 0,
            tick,
            command,
            published_ns: 0,
        })?;
        command_ready.notify()?;
    }
    loop {
        if let Err(ended) = control.poll(true)? {
            return Ok(ended);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(args) => args,
        Err(message) => {
            eprintln!("rust-external-controller: {message}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(Ended::Stopped(StopReason::Completed)) => ExitCode::SUCCESS,
        Ok(Ended::Stopped(reason)) => {
            eprintln!("rust-external-controller: run stopped ({reason:?})");
            ExitCode::FAILURE
        }
        Ok(Ended::Signal(signal)) => {
            let name = if signal == libc::SIGINT {
                "SIGINT"
            } else {
                "SIGTERM"
            };
            eprintln!("rust-external-controller: {name}: leaving the run");
            ExitCode::from(128 + signal as u8)
        }
        Ok(Ended::OrchestratorGone) => {
            eprintln!("rust-external-controller: the orchestrator is gone (dead node or 2 s of silence); exiting");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("rust-external-controller: {e}");
            ExitCode::FAILURE
        }
    }
}
