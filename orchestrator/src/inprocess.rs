//! The single-process runner: the same plant and controller libraries as the bus participants,
//! called in the same order (docs/architecture.md, "Tick semantics"), with no IPC at all.
//! It is the reference that multi-process runs are compared against, byte for byte. An FMU as
//! plant or controller runs here too, through the same library as `fmu-participant`.

use crate::scenario::Scenario;
use crate::trace::{TraceRow, TraceWriter};
use imp_controller::Measurement;
use imp_loop_wire::Role;
use imp_loop_wire::{CommandSample, StateSample, STATE_FLAG_FINAL};
use imp_participants::fmu::{FmuController, FmuRunError, MappedFmu};
use imp_participants::stepped::SteppedPlant;
use imp_participants::wire::state_sample;
use imp_plant::Plant;
use imp_recording::Recorder;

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
    #[error("{role} {source}", role = role.as_str())]
    Fmu { role: Role, source: FmuRunError },
    #[error("{key}: {message}")]
    FmuMapping { key: String, message: String },
    #[error("the controller is an FMU: this needs one of our control laws")]
    NotOurController,
    #[error("the scenario declares its own participants ([[participant]]): it runs as a system, not as the plant-controller loop")]
    SystemScenario,
}

impl RunError {
    fn fmu(role: Role) -> impl Fn(FmuRunError) -> RunError {
        move |source| RunError::Fmu { role, source }
    }
}

/// The FMU of `role` opened and checked again (the scenario was checked when loaded).
fn mapped(config: &imp_participants::fmu::FmuConfig, role: Role) -> Result<MappedFmu, RunError> {
    config.check(role).map_err(|e| RunError::FmuMapping {
        key: e.key,
        message: e.message,
    })
}

/// The controller of an in-process run: one of our laws or an FMU.
enum LoopController<'f> {
    Law(Box<dyn imp_controller::Controller>),
    Fmu(FmuController<'f>),
}

/// Builds plant and controller exactly as the bus participants do.
pub fn build_loop(
    scenario: &Scenario,
) -> Result<(Plant, Box<dyn imp_controller::Controller>), RunError> {
    if scenario.is_system() {
        return Err(RunError::SystemScenario);
    }
    let dt_s = scenario.dt_s();
    let mut plant = Plant::new(&scenario.plant_config(), dt_s)?;
    plant.set_transport_delay_ticks(scenario.transport_delay_ticks() as usize);
    let dt_nd = dt_s / plant.time_constant_s();
    let law = scenario
        .controller
        .law()
        .ok_or(RunError::NotOurController)?;
    let controller = imp_controller::build(law, dt_nd, command_limits(scenario, &plant))?;
    Ok((plant, controller))
}

/// The controller's two command limits (and the Start message's): the plant valve's command
/// range, and its area-limit range as the anti-windup limits when `scenario` asks for
/// anti-windup, no limit otherwise.
pub fn command_limits(scenario: &Scenario, plant: &Plant) -> imp_controller::CommandLimits {
    imp_controller::CommandLimits {
        range: plant.command_range(),
        area_limit: if scenario.anti_windup {
            plant.area_limit_command_range()
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        },
    }
}

/// The sampling check of [`crate::sampling`] for the loop this scenario builds.
pub fn sampling_report(scenario: &Scenario) -> Result<crate::sampling::SamplingReport, RunError> {
    let (plant, controller) = build_loop(scenario)?;
    Ok(crate::sampling::check_sampling(
        &plant.linear_model(),
        scenario
            .controller
            .law()
            .ok_or(RunError::NotOurController)?,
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
    if scenario.is_system() {
        return Err(RunError::SystemScenario);
    }
    let dt_s = scenario.dt_s();
    let steps = scenario.steps();
    let plant_fmu = scenario
        .plant
        .fmu
        .as_ref()
        .map(|config| mapped(config, Role::Plant))
        .transpose()?;
    let controller_fmu = match &scenario.controller {
        crate::scenario::ControllerTable::Fmu(config) => Some(mapped(config, Role::Controller)?),
        crate::scenario::ControllerTable::Law(_) => None,
    };
    // The plant library is the nominal model: its limits go to our control laws.
    let mut native = Plant::new(&scenario.plant_config(), dt_s)?;
    native.set_transport_delay_ticks(scenario.transport_delay_ticks() as usize);
    let mut controller = match &controller_fmu {
        Some(fmu) => {
            let instance = fmu
                .instantiate(Role::Controller)
                .map_err(RunError::fmu(Role::Controller))?;
            LoopController::Fmu(
                FmuController::new(fmu, instance, dt_s, steps)
                    .map_err(RunError::fmu(Role::Controller))?,
            )
        }
        None => {
            let law = scenario
                .controller
                .law()
                .ok_or(RunError::NotOurController)?;
            let dt_nd = dt_s / native.time_constant_s();
            LoopController::Law(imp_controller::build(
                law,
                dt_nd,
                command_limits(scenario, &native),
            )?)
        }
    };
    let mut fmu_plant = match &plant_fmu {
        Some(fmu) => {
            let instance = fmu
                .instantiate(Role::Plant)
                .map_err(RunError::fmu(Role::Plant))?;
            Some(
                imp_participants::fmu::FmuPlant::new(
                    fmu,
                    instance,
                    &scenario.reference,
                    dt_s,
                    steps,
                )
                .map_err(RunError::fmu(Role::Plant))?,
            )
        }
        None => None,
    };
    let plant: &mut dyn SteppedPlant = match fmu_plant.as_mut() {
        Some(fmu) => fmu,
        None => &mut native,
    };
    let dt_ns = (dt_s * 1e9).round() as u64;
    for tick in 0..steps {
        let output = plant.output(tick).map_err(RunError::fmu(Role::Plant))?;
        let command = match &mut controller {
            LoopController::Law(law) => law.step(&Measurement {
                tick: output.tick,
                reference: output.reference,
                velocity: output.velocity,
            }),
            LoopController::Fmu(fmu) => fmu
                .step(tick, output.reference, output.velocity)
                .map_err(RunError::fmu(Role::Controller))?,
        };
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
        plant
            .step(tick, command)
            .map_err(RunError::fmu(Role::Plant))?;
    }
    if let Some(recorder) = recorder {
        let output = plant.output(steps).map_err(RunError::fmu(Role::Plant))?;
        let final_state = StateSample {
            flags: STATE_FLAG_FINAL,
            ..state_sample(&output)
        };
        recorder.state(&final_state, output.tick * dt_ns)?;
    }
    Ok(())
}
