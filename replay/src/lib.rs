//! Replay: a controller regression test against a recorded run.
//!
//! [`replay_controller`] feeds the recorded state samples, tick by tick, to a controller and
//! compares the commands it answers with the recorded ones. [`compare_commands`] compares
//! commands collected elsewhere (an external controller answering a replay on the bus), and
//! [`compare_states`] the states of a plant process fed the recorded commands on the bus. Values are compared bit for bit; the [`Comparison`] says
//! whether everything is identical, the first divergent tick, max |Δ|, and writes a diff CSV.

mod comparison;

use imp_controller::{Controller, Measurement};
use imp_loop_wire::{CommandSample, StateSample};
use imp_participants::wire::plant_output;
use imp_plant::PlantOutput;
use imp_recording::Recording;

pub use comparison::{Comparison, Divergence};

/// Why a recording cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("the recording is incomplete: {0}")]
    Incomplete(String),
}

/// The recorded (non-final) states in tick order, checked to be ticks 0, 1, 2, ...
fn loop_states(recording: &Recording) -> Result<Vec<&StateSample>, ReplayError> {
    let states: Vec<&StateSample> = recording
        .states
        .iter()
        .map(|stamped| &stamped.sample)
        .filter(|state| !state.is_final())
        .collect();
    if let Some((index, state)) = states
        .iter()
        .enumerate()
        .find(|(index, state)| state.tick != *index as u64)
    {
        return Err(ReplayError::Incomplete(format!(
            "state {index} of the recording is for tick {}",
            state.tick
        )));
    }
    Ok(states)
}

/// The command the controller sent first for each tick (the one the plant applied), in tick
/// order; `ticks` of them.
fn first_commands(recording: &Recording, ticks: usize) -> Result<Vec<f64>, ReplayError> {
    let mut commands = Vec::with_capacity(ticks);
    for stamped in &recording.commands {
        if stamped.sample.tick == commands.len() as u64 {
            commands.push(stamped.sample.command);
        }
    }
    if commands.len() != ticks {
        return Err(ReplayError::Incomplete(format!(
            "{ticks} states but commands for only the first {} ticks",
            commands.len()
        )));
    }
    Ok(commands)
}

/// Runs `controller` over the recorded states and compares its commands with the recorded
/// ones. The controller must be built as the recorded run built it (same dt_nd, saturation).
pub fn replay_controller(
    recording: &Recording,
    controller: &mut dyn Controller,
) -> Result<Comparison, ReplayError> {
    let states = loop_states(recording)?;
    let recorded = first_commands(recording, states.len())?;
    let mut comparison = Comparison::default();
    for (state, recorded) in states.iter().zip(recorded) {
        let replayed = controller.step(&Measurement {
            tick: state.tick,
            reference: state.reference,
            velocity: state.velocity,
        });
        comparison.tick(state.tick, &[("command", recorded, replayed)]);
    }
    Ok(comparison)
}

/// Compares `replayed` commands (tick, command), e.g. collected from a bus run, with the
/// recorded ones. Missing ticks on either side are an incomplete replay.
pub fn compare_commands(
    recording: &Recording,
    replayed: &[CommandSample],
) -> Result<Comparison, ReplayError> {
    let states = loop_states(recording)?;
    let recorded = first_commands(recording, states.len())?;
    let mut comparison = Comparison::default();
    let mut replayed = replayed.iter().peekable();
    for (tick, recorded) in recorded.into_iter().enumerate() {
        let tick = tick as u64;
        while replayed.next_if(|c| c.tick < tick).is_some() {}
        let Some(answer) = replayed.next_if(|c| c.tick == tick) else {
            return Err(ReplayError::Incomplete(format!(
                "the replayed controller sent no command for tick {tick}"
            )));
        };
        comparison.tick(tick, &[("command", recorded, answer.command)]);
    }
    Ok(comparison)
}

/// The plant outputs of a state, by trace column name.
fn outputs(output: &PlantOutput) -> [(&'static str, f64); 10] {
    [
        ("t_s", output.t_s),
        ("reference", output.reference),
        ("velocity", output.velocity),
        ("pressure", output.pressure),
        ("valve_area", output.valve_area),
        ("disturbance", output.disturbance),
        ("position", output.position),
        ("shaft_torque_nm", output.shaft_torque_nm),
        ("hydraulic_power_w", output.hydraulic_power_w),
        ("pump_efficiency", output.pump_efficiency),
    ]
}

/// Compares the states of a plant driven by the recorded commands (the plant process of a
/// replay on the bus, whose controller answers with the recorded commands) with the recorded
/// ones: every output of every state, the final one included.
pub fn compare_states(
    recording: &Recording,
    replayed: &[StateSample],
) -> Result<Comparison, ReplayError> {
    let final_state = recording
        .states
        .iter()
        .map(|stamped| &stamped.sample)
        .find(|state| state.is_final())
        .ok_or_else(|| ReplayError::Incomplete("no final state".into()))?;
    let recorded: Vec<&StateSample> = loop_states(recording)?
        .into_iter()
        .chain([final_state])
        .collect();
    if replayed.len() != recorded.len() {
        return Err(ReplayError::Incomplete(format!(
            "the replayed plant sent {} states, the recording has {}",
            replayed.len(),
            recorded.len()
        )));
    }
    let mut comparison = Comparison::default();
    for (recorded, replayed) in recorded.into_iter().zip(replayed) {
        if (replayed.tick, replayed.is_final()) != (recorded.tick, recorded.is_final()) {
            return Err(ReplayError::Incomplete(format!(
                "the replayed plant sent state {} where the recording has state {}",
                replayed.tick, recorded.tick
            )));
        }
        let values: Vec<(&str, f64, f64)> = outputs(&plant_output(recorded))
            .into_iter()
            .zip(outputs(&plant_output(replayed)))
            .map(|((name, recorded), (_, replayed))| (name, recorded, replayed))
            .collect();
        comparison.tick(recorded.tick, &values);
    }
    Ok(comparison)
}

#[cfg(test)]
mod tests;
