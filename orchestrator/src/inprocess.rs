//! The single-process runner: the same plant and controller libraries as the bus participants,
//! called in the same order (docs/architecture.md, "Tick semantics"), with no IPC at all.
//! It is the reference that multi-process runs are compared against, byte for byte.

use crate::scenario::Scenario;
use crate::trace::{TraceRow, TraceWriter};
use imp_controller::Measurement;
use imp_participants::wire::state_sample;
use imp_plant::Plant;
use imp_recording::Recorder;
use imp_schemas::{CommandSample, StateSample, STATE_FLAG_FINAL};

/// Why a run could not start or stopped early.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("plant: {0}")]
    Plant(#[from] imp_plant::PlantConfigError),
    #[error("controller: {0}")]
    Controller(#[from] imp_controller::ControllerConfigError),
    #[error("controller returned a non-finite command {command} at tick {tick}")]
    NonFiniteCommand { tick: u64, command: f64 },
    #[error("output file: {0}")]
    Trace(#[from] std::io::Error),
    #[error("recording: {0}")]
    Recording(#[from] imp_recording::RecordingError),
}

/// Builds plant and controller exactly as the bus participants do.
pub fn build_loop(
    scenario: &Scenario,
) -> Result<(Plant, Box<dyn imp_controller::Controller>), RunError> {
    let dt_s = scenario.dt_s();
    let mut plant = Plant::new(&scenario.plant_config(), dt_s)?;
    plant.set_transport_delay_ticks(scenario.transport_delay_ticks() as usize);
    let dt_nd = dt_s / plant.time_constant_s();
    let controller = imp_controller::build(&scenario.controller, dt_nd, command_limits(&plant))?;
    Ok((plant, controller))
}

/// The controller's two command limits, from the plant's valve.
pub fn command_limits(plant: &Plant) -> imp_controller::CommandLimits {
    imp_controller::CommandLimits {
        range: plant.command_range(),
        area_limit: plant.area_limit_command_range(),
    }
}

/// The sampling check of [`crate::sampling`] for the loop this scenario builds.
pub fn sampling_report(scenario: &Scenario) -> Result<crate::sampling::SamplingReport, RunError> {
    let (plant, controller) = build_loop(scenario)?;
    Ok(crate::sampling::check_sampling(
        &plant.linear_model(),
        &scenario.controller,
        controller.as_ref(),
        scenario.dt_s(),
    ))
}

/// Runs every tick of `scenario` in this process, pushing one row per tick into `trace`.
pub fn run_in_process(scenario: &Scenario, trace: &mut TraceWriter) -> Result<(), RunError> {
    run_in_process_recording(scenario, trace, None)
}

/// [`run_in_process`], also recording the state and command samples the bus would have carried
/// (timestamps 0; `log_time` = simulated time k·dt), the final state included.
pub fn run_in_process_recording(
    scenario: &Scenario,
    trace: &mut TraceWriter,
    mut recorder: Option<&mut Recorder>,
) -> Result<(), RunError> {
    let (mut plant, mut controller) = build_loop(scenario)?;
    let dt_ns = (scenario.dt_s() * 1e9).round() as u64;
    for _ in 0..scenario.steps() {
        let output = plant.output();
        let command = controller.step(&Measurement {
            tick: output.tick,
            reference: output.reference,
            velocity: output.velocity,
        });
        if let Some(recorder) = recorder.as_deref_mut() {
            let log_time_ns = output.tick * dt_ns;
            recorder.state(&state_sample(&output), log_time_ns)?;
            recorder.command(&CommandSample::new(output.tick, command, 0), log_time_ns)?;
        }
        if !command.is_finite() {
            return Err(RunError::NonFiniteCommand {
                tick: output.tick,
                command,
            });
        }
        trace.push(TraceRow::new(&output, command))?;
        plant.step(command);
    }
    if let Some(recorder) = recorder {
        let output = plant.output();
        let final_state = StateSample {
            flags: STATE_FLAG_FINAL,
            ..state_sample(&output)
        };
        recorder.state(&final_state, output.tick * dt_ns)?;
    }
    Ok(())
}
