//! A deliberately broken external controller for the fault tests: a PI on the project's own
//! participant runtime that, from tick [`FIRST_BAD_TICK`] on, sends the wrong commands one
//! `--misbehave KIND` names. How the orchestrator answers each kind: docs/reliability.md.
//!
//! ```text
//! misbehaving-controller --run-id ID --misbehave KIND
//! ```

use std::process::ExitCode;
use std::time::Duration;

use imp_bus::clock::monotonic_ns;
use imp_bus::{BusError, RunId, WaitSettings};
use imp_controller::{ControllerConfig, Measurement};
use imp_loop_wire::participant::handshake;
use imp_loop_wire::{CommandSample, Hello, Role};
use imp_loop_wire::{ControllerParticipant, JoinOptions};
use imp_schemas::{StopReason, SCHEMA_VERSION};

/// The first bad command goes out at this tick, then one every [`BAD_TICK_EVERY`] ticks.
const FIRST_BAD_TICK: u64 = 100;
const BAD_TICK_EVERY: u64 = 50;
/// The PI of scenarios/pi.toml.
const PI: &str = r#"{"kind": "pid", "kp": 0.12, "ki": 0.8}"#;
const JOIN_TIMEOUT: Duration = Duration::from_secs(10);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Misbehave {
    /// NaN, +inf, -inf in turn instead of the command, on every bad tick.
    NonFinite,
    /// NaN instead of every command from the first bad tick on.
    NonFiniteStream,
    /// Beyond the command range by 10 (above and below in turn) on every bad tick.
    OutOfRange,
    /// On every bad tick, first the command of two ticks ago, then the right one.
    Stale,
    /// On every bad tick, the right command twice.
    Duplicate,
    /// On the first bad tick, the command for the next tick instead.
    Future,
    /// Says hello with the next schema version: a build against another schema.
    Schema,
}

impl Misbehave {
    const ALL: [(&'static str, Misbehave); 7] = [
        ("non-finite", Misbehave::NonFinite),
        ("non-finite-stream", Misbehave::NonFiniteStream),
        ("out-of-range", Misbehave::OutOfRange),
        ("stale", Misbehave::Stale),
        ("duplicate", Misbehave::Duplicate),
        ("future", Misbehave::Future),
        ("schema", Misbehave::Schema),
    ];

    fn parse(text: &str) -> Result<Misbehave, String> {
        Misbehave::ALL
            .iter()
            .find(|(name, _)| *name == text)
            .map(|&(_, kind)| kind)
            .ok_or_else(|| format!("unknown --misbehave {text:?}"))
    }

    /// The (tick, command) samples sent for `tick` in place of the one correct `command`.
    fn commands(self, tick: u64, command: f64, command_range: (f64, f64)) -> Vec<(u64, f64)> {
        let bad_tick =
            tick >= FIRST_BAD_TICK && (tick - FIRST_BAD_TICK).is_multiple_of(BAD_TICK_EVERY);
        let turn = (tick - FIRST_BAD_TICK.min(tick)) / BAD_TICK_EVERY;
        match self {
            Misbehave::NonFiniteStream if tick >= FIRST_BAD_TICK => vec![(tick, f64::NAN)],
            _ if !bad_tick => vec![(tick, command)],
            Misbehave::NonFinite => {
                let values = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
                vec![(tick, values[turn as usize % 3])]
            }
            Misbehave::OutOfRange => match turn % 2 {
                0 => vec![(tick, command_range.1 + 10.0)],
                _ => vec![(tick, command_range.0 - 10.0)],
            },
            Misbehave::Stale => vec![(tick - 2, command), (tick, command)],
            Misbehave::Duplicate => vec![(tick, command), (tick, command)],
            Misbehave::Future if turn == 0 => vec![(tick + 1, command)],
            Misbehave::Future | Misbehave::NonFiniteStream | Misbehave::Schema => {
                vec![(tick, command)]
            }
        }
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (run_id, kind) = match args.as_slice() {
        [flag_run, run_id, flag_kind, kind]
            if flag_run == "--run-id" && flag_kind == "--misbehave" =>
        {
            (run_id.clone(), kind.clone())
        }
        _ => {
            eprintln!("usage: misbehaving-controller --run-id ID --misbehave KIND");
            return ExitCode::from(2);
        }
    };
    let outcome = Misbehave::parse(&kind)
        .map_err(BusError::Protocol)
        .and_then(|kind| match kind {
            Misbehave::Schema => hello_with_next_schema(&run_id),
            kind => run(&run_id, kind),
        });
    match outcome {
        Ok(StopReason::Completed) => ExitCode::SUCCESS,
        Ok(reason) => {
            eprintln!("misbehaving-controller: run stopped ({reason:?})");
            ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("misbehaving-controller: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(run_id: &str, kind: Misbehave) -> Result<StopReason, BusError> {
    let mut bus = ControllerParticipant::join_as_controller(&join_options(run_id)?)?;
    let start = bus.wait_for_start()?;
    let config: ControllerConfig = serde_json::from_str(PI).expect("PI config parses");
    let limits = imp_controller::CommandLimits {
        range: start.command_range,
        area_limit: start.area_limit_command_range,
    };
    let mut pi = imp_controller::build(&config, start.dt_s / start.tau_s, limits)
        .map_err(|e| BusError::Protocol(e.to_string()))?;
    for tick in 0..start.steps {
        let state = match bus.receive() {
            Err(BusError::Stopped(reason)) => return Ok(reason),
            other => other?,
        };
        let command = pi.step(&Measurement {
            tick,
            reference: state.reference,
            velocity: state.velocity,
        });
        for (tick, command) in kind.commands(tick, command, start.command_range) {
            bus.send(CommandSample::new(tick, command, monotonic_ns()))?;
        }
    }
    bus.await_stop()
}

/// Says hello as a controller built against the next schema version; the orchestrator's
/// refusal comes back as the error.
fn hello_with_next_schema(run_id: &str) -> Result<StopReason, BusError> {
    use iceoryx2::prelude::*;
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| BusError::iceoryx("node", e))?;
    let options = join_options(run_id)?;
    let mut hello = Hello::new(
        Role::Controller,
        std::process::id(),
        monotonic_ns(),
        &options.name,
    );
    hello.schema_version = SCHEMA_VERSION + 1;
    handshake(&node, &options, hello)?;
    Err(BusError::Protocol("admitted with the wrong schema".into()))
}

fn join_options(run_id: &str) -> Result<JoinOptions, BusError> {
    Ok(JoinOptions {
        run_id: RunId::new(run_id)?,
        name: "misbehaving-controller".into(),
        join_timeout: JOIN_TIMEOUT,
        wait: WaitSettings::default(),
    })
}
