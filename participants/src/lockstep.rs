//! The participants' side of the lock-step loop (docs/protocol.md), one implementation for
//! every plant and every controller: our libraries and FMUs alike.

use anyhow::ensure;
use imp_bus::clock::monotonic_ns;
use imp_bus::BusError;
use imp_loop_wire::{CommandGate, ControllerParticipant, PlantParticipant};
use imp_plant::PlantOutput;

use crate::stepped::SteppedPlant;
use imp_loop_wire::{CommandSample, StartParams, StateSample, STATE_FLAG_FINAL};
use imp_schemas::{Pacing, StopReason};

/// When the previous tick's command arrived, and how long after its state.
#[derive(Default, Clone, Copy)]
struct PreviousTick {
    command_received_ns: u64,
    loop_latency_ns: u64,
}

/// Per tick k: publishes state k, waits for command k (bad commands filtered by
/// [`CommandGate`] before they reach the physics) and steps; then publishes the final state.
pub fn run_plant(
    bus: &mut PlantParticipant,
    start: &StartParams,
    plant: &mut dyn SteppedPlant,
) -> anyhow::Result<StopReason> {
    let mut gate = CommandGate::new(start.command_range);
    let mut previous = PreviousTick::default();
    for tick in 0..start.steps {
        if start.pacing == Pacing::Realtime {
            bus.wait_until(start.tick_start_ns(tick))?;
        }
        let published_ns = publish(bus, &plant.output(tick)?, 0, previous)?;
        let command = loop {
            let sample = match bus.receive() {
                Err(BusError::Stopped(reason)) => return Ok(reason),
                other => other?,
            };
            if let Some(command) = gate.admit(&sample)? {
                break command;
            }
        };
        let received_ns = monotonic_ns();
        previous = PreviousTick {
            command_received_ns: received_ns,
            loop_latency_ns: received_ns - published_ns,
        };
        plant.step(tick, command)?;
    }
    let final_output = plant.output(start.steps)?;
    publish(bus, &final_output, STATE_FLAG_FINAL, previous)?;
    Ok(bus.await_stop()?)
}

/// Publishes the outputs of the current tick; returns the publish timestamp [ns].
fn publish(
    bus: &mut PlantParticipant,
    output: &PlantOutput,
    flags: u32,
    previous: PreviousTick,
) -> Result<u64, BusError> {
    let published_ns = monotonic_ns();
    bus.send(StateSample {
        flags,
        published_ns,
        prev_command_received_ns: previous.command_received_ns,
        prev_loop_latency_ns: previous.loop_latency_ns,
        ..crate::wire::state_sample(output)
    })?;
    Ok(published_ns)
}

/// Per tick k: receives state k and answers with `law(state k)` as command k.
pub fn run_controller(
    bus: &mut ControllerParticipant,
    start: &StartParams,
    mut law: impl FnMut(&StateSample) -> anyhow::Result<f64>,
) -> anyhow::Result<StopReason> {
    answer_states(bus, start, |state, bus| {
        let command = law(state)?;
        bus.send(CommandSample::new(state.tick, command, monotonic_ns()))?;
        Ok(())
    })
}

/// Per tick k: receives state k and lets `answer` send whatever it answers with, so that a
/// stand-in can resend a recording's duplicates and stale commands as they were.
pub fn answer_states(
    bus: &mut ControllerParticipant,
    start: &StartParams,
    mut answer: impl FnMut(&StateSample, &mut ControllerParticipant) -> anyhow::Result<()>,
) -> anyhow::Result<StopReason> {
    for tick in 0..start.steps {
        if start.pacing == Pacing::Realtime {
            bus.nap_before(start.tick_start_ns(tick));
        }
        let state = match bus.receive() {
            Err(BusError::Stopped(reason)) => return Ok(reason),
            other => other?,
        };
        ensure!(
            state.tick == tick && !state.is_final(),
            "expected state {tick}, got state {} (flags {:#x})",
            state.tick,
            state.flags
        );
        answer(&state, bus)?;
    }
    Ok(bus.await_stop()?)
}

/// A participant binary's exit status, and the line that says why on stderr: success only for
/// a run that completed; a run the orchestrator stopped early, or an error, is a failure.
pub fn exit_code(name: &str, outcome: anyhow::Result<StopReason>) -> std::process::ExitCode {
    match outcome {
        Ok(StopReason::Completed) => std::process::ExitCode::SUCCESS,
        Ok(reason) => {
            eprintln!("{name}: run stopped by the orchestrator ({reason:?})");
            std::process::ExitCode::FAILURE
        }
        Err(e) => {
            eprintln!("{name}: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
