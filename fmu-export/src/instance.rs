//! One FMU instance in safe Rust: parameters, inputs, the plant, and its saved states. The C
//! interfaces of both FMI versions (`ffi`) only translate pointers, types and statuses.

use imp_plant::{Plant, PlantState};
use serde::{Deserialize, Serialize};

use crate::model_description::{instantiation_token, DEFAULT_STEP_S};
use crate::variables::{catalogue, config_from_values, start_values, variable, Input, Kind};

/// Version of the serialised FMU state; bumped whenever `SavedState` changes shape.
pub const STATE_FORMAT_VERSION: u32 = 1;

/// Relative difference below which two communication steps (or times, in steps) are equal.
const STEP_TOLERANCE: f64 = 1e-9;

/// Where the instance is in the co-simulation state machine (the same in FMI 2.0 and 3.0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    Instantiated,
    Initialization,
    Step,
    Terminated,
}

/// An FMU state (fmi2GetFMUstate, fmi3GetFMUState) and what SerializeFMUState writes, after
/// the format version: the instantiation token, the variable values and the plant's own state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SavedState {
    token: String,
    phase: Phase,
    /// Indexed by value reference: inputs and parameters (the rest unused).
    values: Vec<f64>,
    plant: Option<PlantState>,
}

pub struct PlantFmu {
    phase: Phase,
    values: Vec<f64>,
    /// Present from ExitInitializationMode on.
    plant: Option<Plant>,
}

/// A failed call's message (the C layer logs it and returns Error).
pub type CallResult<T> = Result<T, String>;

impl Default for PlantFmu {
    fn default() -> Self {
        Self::new()
    }
}

impl PlantFmu {
    pub fn new() -> PlantFmu {
        PlantFmu {
            phase: Phase::Instantiated,
            values: start_values(),
            plant: None,
        }
    }

    pub fn reset(&mut self) {
        *self = PlantFmu::new();
    }

    /// The plant's signals, dead time and tick clock start at t = 0 (FMI 2.0 gives the start
    /// time in fmi2SetupExperiment, before initialisation).
    pub fn check_start_time(&self, start_time_s: f64) -> CallResult<()> {
        self.expect_phase(Phase::Instantiated)?;
        if start_time_s != 0.0 {
            return Err(format!(
                "startTime = {start_time_s} s: this FMU starts at t = 0 (its signals and dead \
                 time are defined from t = 0)"
            ));
        }
        Ok(())
    }

    pub fn enter_initialization(&mut self, start_time_s: f64) -> CallResult<()> {
        self.check_start_time(start_time_s)?;
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// Builds the plant; a parameter the plant refuses fails here, named.
    pub fn exit_initialization(&mut self) -> CallResult<()> {
        self.expect_phase(Phase::Initialization)?;
        self.plant = Some(self.build_plant(DEFAULT_STEP_S)?);
        self.phase = Phase::Step;
        Ok(())
    }

    pub fn terminate(&mut self) -> CallResult<()> {
        self.expect_phase(Phase::Step)?;
        self.phase = Phase::Terminated;
        Ok(())
    }

    fn expect_phase(&self, phase: Phase) -> CallResult<()> {
        if self.phase == phase {
            Ok(())
        } else {
            Err(format!("not allowed in phase {:?}", self.phase))
        }
    }

    fn build_plant(&self, bus_step_s: f64) -> CallResult<Plant> {
        let config = config_from_values(&self.values)?;
        Plant::new(&config, bus_step_s).map_err(|e| format!("invalid parameter: {e}"))
    }

    fn input(&self, input: Input) -> f64 {
        let wanted = Kind::Input(input);
        let variable = catalogue()
            .iter()
            .find(|v| v.kind == wanted)
            .expect("every input is in the catalogue");
        self.values[variable.value_reference as usize]
    }

    /// fmi3GetFloat64, fmi2GetReal.
    pub fn get_float64(&self, value_references: &[u32], values: &mut [f64]) -> CallResult<()> {
        check_lengths(value_references.len(), values.len())?;
        let fresh;
        let plant = match &self.plant {
            Some(plant) => plant,
            None => {
                fresh = self.build_plant(DEFAULT_STEP_S)?;
                &fresh
            }
        };
        for (reference, value) in value_references.iter().zip(values) {
            let variable = known(*reference)?;
            *value = match &variable.kind {
                Kind::Time => plant.output().t_s,
                Kind::Output(output) => output.read(&plant.output()),
                Kind::Input(_) | Kind::Float { .. } => self.values[*reference as usize],
                Kind::Enumeration { .. } => {
                    return Err(format!(
                        "`{}` is an Enumeration (Int64/Integer)",
                        variable.name
                    ))
                }
            };
        }
        Ok(())
    }

    /// fmi3GetInt64, fmi2GetInteger (the enumerations).
    pub fn get_int64(&self, value_references: &[u32], values: &mut [i64]) -> CallResult<()> {
        check_lengths(value_references.len(), values.len())?;
        for (reference, value) in value_references.iter().zip(values) {
            let variable = known(*reference)?;
            let Kind::Enumeration { .. } = variable.kind else {
                return Err(format!("`{}` is not an Enumeration", variable.name));
            };
            *value = self.values[*reference as usize] as i64;
        }
        Ok(())
    }

    /// fmi3SetFloat64, fmi2SetReal: inputs any time before Terminate; tunable parameters also between steps
    /// (the plant continues from its state with the new value). A refused value changes nothing.
    pub fn set_float64(&mut self, value_references: &[u32], values: &[f64]) -> CallResult<()> {
        check_lengths(value_references.len(), values.len())?;
        let mut updated = self.values.clone();
        let mut parameters_changed = false;
        for (reference, value) in value_references.iter().zip(values) {
            let variable = known(*reference)?;
            match variable.kind {
                Kind::Input(_) => {}
                Kind::Float { .. } => parameters_changed = true,
                _ => return Err(format!("`{}` cannot be set as Float64/Real", variable.name)),
            }
            if !value.is_finite() {
                return Err(format!("`{}` = {value}: must be finite", variable.name));
            }
            updated[*reference as usize] = *value;
        }
        if self.phase == Phase::Terminated {
            return Err("not allowed after Terminate".into());
        }
        self.apply(updated, parameters_changed)
    }

    /// fmi3SetInt64, fmi2SetInteger (the enumerations): before ExitInitializationMode only.
    pub fn set_int64(&mut self, value_references: &[u32], values: &[i64]) -> CallResult<()> {
        check_lengths(value_references.len(), values.len())?;
        let mut updated = self.values.clone();
        for (reference, value) in value_references.iter().zip(values) {
            let variable = known(*reference)?;
            let Kind::Enumeration { items, .. } = &variable.kind else {
                return Err(format!("`{}` is not an Enumeration", variable.name));
            };
            if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                return Err(format!(
                    "`{}` is fixed after initialisation (it selects the model)",
                    variable.name
                ));
            }
            if !(0..items.len() as i64).contains(value) {
                return Err(format!(
                    "`{}` = {value}: not one of 0..{} ({})",
                    variable.name,
                    items.len() - 1,
                    items.join(", ")
                ));
            }
            updated[*reference as usize] = *value as f64;
        }
        self.apply(updated, false)
    }

    fn apply(&mut self, updated: Vec<f64>, parameters_changed: bool) -> CallResult<()> {
        if let (true, Some(plant)) = (parameters_changed, &self.plant) {
            let state = plant.state();
            let previous = std::mem::replace(&mut self.values, updated);
            let rebuilt = self
                .build_plant(plant.bus_step_s())
                .and_then(|mut new_plant| {
                    new_plant
                        .restore_state(&state)
                        .map_err(|e| format!("this parameter cannot change mid-run: {e}"))?;
                    Ok(new_plant)
                });
            match rebuilt {
                Ok(new_plant) => self.plant = Some(new_plant),
                Err(e) => {
                    self.values = previous;
                    return Err(e);
                }
            }
        } else {
            self.values = updated;
        }
        Ok(())
    }

    /// DoStep: holds the inputs over [t, t + h) and integrates with the plant's RK4 and
    /// exact dead time. The step size is fixed by the first step (the dead time is split into
    /// whole and fractional steps of it).
    pub fn do_step(&mut self, current_time_s: f64, step_s: f64) -> CallResult<()> {
        self.expect_phase(Phase::Step)?;
        if !(step_s.is_finite() && step_s > 0.0) {
            return Err(format!(
                "communicationStepSize = {step_s}: must be positive"
            ));
        }
        let mut plant = self.plant.take().expect("Step phase has a plant");
        let result = self.step_plant(&mut plant, current_time_s, step_s);
        self.plant = Some(plant);
        result
    }

    fn step_plant(&self, plant: &mut Plant, current_time_s: f64, step_s: f64) -> CallResult<()> {
        let tick = plant.output().tick;
        if tick == 0 && plant.bus_step_s().to_bits() != step_s.to_bits() {
            *plant = self.build_plant(step_s)?;
        }
        // Importers compute h as t_{n+1} - t_n, which rounds: steps within this relative
        // tolerance are the same step.
        let tolerance_s = STEP_TOLERANCE * plant.bus_step_s();
        if (step_s - plant.bus_step_s()).abs() > tolerance_s {
            return Err(format!(
                "communicationStepSize = {step_s} s after steps of {} s: this FMU needs a \
                 constant step (canHandleVariableCommunicationStepSize = false)",
                plant.bus_step_s()
            ));
        }
        let plant_time_s = plant.output().t_s;
        if (current_time_s - plant_time_s).abs() > tolerance_s {
            return Err(format!(
                "currentCommunicationPoint = {current_time_s} s, but the FMU is at {plant_time_s} s"
            ));
        }
        plant.set_load_force_hat(self.input(Input::LoadForceHat));
        plant.step(self.input(Input::Command));
        Ok(())
    }

    /// GetFMUState.
    pub fn save(&self) -> SavedState {
        SavedState {
            token: instantiation_token().to_owned(),
            phase: self.phase,
            values: self.values.clone(),
            plant: self.plant.as_ref().map(Plant::state),
        }
    }

    /// SetFMUState: the instance continues exactly where `saved` was taken.
    pub fn restore(&mut self, saved: &SavedState) -> CallResult<()> {
        if saved.token != instantiation_token() {
            return Err(format!(
                "the state belongs to FMU {}, this is {}",
                saved.token,
                instantiation_token()
            ));
        }
        if saved.values.len() != self.values.len() {
            return Err("the state has a different number of variables".into());
        }
        let plant = match &saved.plant {
            None => None,
            Some(state) => {
                let mut plant = PlantFmu {
                    values: saved.values.clone(),
                    ..PlantFmu::new()
                }
                .build_plant(state.bus_step_s())?;
                plant
                    .restore_state(state)
                    .map_err(|e| format!("restoring the plant state: {e}"))?;
                Some(plant)
            }
        };
        self.phase = saved.phase;
        self.values = saved.values.clone();
        self.plant = plant;
        Ok(())
    }
}

impl SavedState {
    /// The format version, then the bincode encoding of the state.
    pub fn serialize(&self) -> Vec<u8> {
        bincode::serialize(&(STATE_FORMAT_VERSION, self)).expect("plain data serialises")
    }

    pub fn deserialize(bytes: &[u8]) -> CallResult<SavedState> {
        let version: u32 = bincode::deserialize(bytes)
            .map_err(|e| format!("not a serialised state of this FMU: {e}"))?;
        if version != STATE_FORMAT_VERSION {
            return Err(format!(
                "serialised state has format version {version}, this FMU reads version \
                 {STATE_FORMAT_VERSION}"
            ));
        }
        let (_, state): (u32, SavedState) =
            bincode::deserialize(bytes).map_err(|e| format!("corrupt serialised state: {e}"))?;
        Ok(state)
    }
}

fn check_lengths(references: usize, values: usize) -> CallResult<()> {
    if references == values {
        Ok(())
    } else {
        Err(format!(
            "{references} value references but {values} values (this FMU has only scalars)"
        ))
    }
}

fn known(value_reference: u32) -> CallResult<&'static crate::variables::Variable> {
    variable(value_reference)
        .ok_or_else(|| format!("no variable has value reference {value_reference}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::reference_of;

    fn running() -> PlantFmu {
        let mut fmu = PlantFmu::new();
        fmu.set_int64(&[reference_of("valve.preset")], &[2])
            .unwrap();
        fmu.set_int64(&[reference_of("plant.fidelity")], &[1])
            .unwrap();
        fmu.enter_initialization(0.0).unwrap();
        fmu.exit_initialization().unwrap();
        fmu
    }

    fn steps(fmu: &mut PlantFmu, from: usize, count: usize) -> Vec<u64> {
        let command = reference_of("command");
        let velocity = reference_of("velocity");
        (from..from + count)
            .map(|k| {
                fmu.set_float64(&[command], &[0.4 + 0.1 * (k as f64).cos()])
                    .unwrap();
                fmu.do_step(k as f64 * 5e-4, 5e-4).unwrap();
                let mut v = [0.0];
                fmu.get_float64(&[velocity], &mut v).unwrap();
                v[0].to_bits()
            })
            .collect()
    }

    #[test]
    fn serialised_state_continues_bit_for_bit() {
        let mut fmu = running();
        steps(&mut fmu, 0, 30);
        let bytes = fmu.save().serialize();
        let continuation = steps(&mut fmu, 30, 30);
        let mut other = running();
        other
            .restore(&SavedState::deserialize(&bytes).unwrap())
            .unwrap();
        assert_eq!(steps(&mut other, 30, 30), continuation);
    }

    #[test]
    fn a_refused_parameter_changes_nothing() {
        let mut fmu = running();
        steps(&mut fmu, 0, 3);
        let before = fmu.save();
        let err = fmu
            .set_float64(&[reference_of("plant.nonlinear.mass_kg")], &[-1.0])
            .unwrap_err();
        assert!(err.contains("plant.nonlinear.mass_kg"), "{err}");
        assert_eq!(fmu.save(), before);
        let err = fmu.do_step(3.0 * 5e-4, 1e-3).unwrap_err();
        assert!(err.contains("constant step"), "{err}");
    }

    #[test]
    fn a_tunable_parameter_changes_the_continuation_not_the_past() {
        let mut fmu = running();
        steps(&mut fmu, 0, 20);
        let saved = fmu.save();
        let unchanged = steps(&mut fmu, 20, 20);
        fmu.restore(&saved).unwrap();
        fmu.set_float64(&[reference_of("plant.nonlinear.mass_kg")], &[80.0])
            .unwrap();
        let heavier = steps(&mut fmu, 20, 20);
        assert_ne!(heavier, unchanged);
        let err = fmu
            .set_int64(&[reference_of("plant.fidelity")], &[0])
            .unwrap_err();
        assert!(err.contains("fixed after initialisation"), "{err}");
    }

    #[test]
    fn corrupt_or_foreign_states_are_refused() {
        let mut bytes = running().save().serialize();
        bytes[0] = 99;
        let err = SavedState::deserialize(&bytes).unwrap_err();
        assert!(err.contains("format version 99"), "{err}");
        assert!(SavedState::deserialize(&[1, 0]).is_err());
        let mut saved = running().save();
        saved.token = "{other}".into();
        assert!(running().restore(&saved).unwrap_err().contains("{other}"));
    }
}
