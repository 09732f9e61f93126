//! The bus participant's physics: holds a command over one bus step and integrates.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::{check, Fidelity, LinearParams, PlantConfig, PlantConfigError};
use crate::cylinder::Cylinder;
use crate::delay::{DeadTime, DelayLine};
use crate::integrator::{rk4, Kinks};
use crate::linear_model::LinearModel;
use crate::signal::Signal;
use crate::valve::Valve;

/// One row of plant outputs. Loop signals (`reference`, `velocity`) are nondimensional for both
/// fidelities; physical channels are nondimensional for `linear`, SI for `nonlinear`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOutput {
    pub tick: u64,
    pub t_s: f64,
    /// r̂(t_k).
    pub reference: f64,
    /// v̂ = v/v_r.
    pub velocity: f64,
    /// P̂_d or P_d [Pa].
    pub pressure: f64,
    /// Â_v or A_v [m²].
    pub valve_area: f64,
    /// ŷ = y/(v_r τ) or y [m].
    pub position: f64,
    /// F̂ or F [N].
    pub disturbance: f64,
    /// Nonlinear only (NaN for linear): shaft torque [N·m], eq 3.31.
    pub shaft_torque_nm: f64,
    /// Nonlinear only: P_d Q_d [W].
    pub hydraulic_power_w: f64,
    /// Nonlinear only: overall efficiency [-], eq 3.32.
    pub pump_efficiency: f64,
}

impl PlantOutput {
    /// Every output but the tick, by field name (= trace column and FMU variable name).
    pub fn channels(&self) -> [(&'static str, f64); 10] {
        [
            ("t_s", self.t_s),
            ("reference", self.reference),
            ("velocity", self.velocity),
            ("pressure", self.pressure),
            ("valve_area", self.valve_area),
            ("position", self.position),
            ("disturbance", self.disturbance),
            ("shaft_torque_nm", self.shaft_torque_nm),
            ("hydraulic_power_w", self.hydraulic_power_w),
            ("pump_efficiency", self.pump_efficiency),
        ]
    }
}

/// State layout: [P, v, y, valve spool x, dx/dt].
const PRESSURE: usize = 0;
const VELOCITY: usize = 1;
const POSITION: usize = 2;
const SPOOL: usize = 3;
const SPOOL_RATE: usize = 4;

/// Everything that evolves during a run, so that a run can be saved, rolled back and branched
/// (the FMU state of imp-fmu-export). The configuration is not part of it: a state is restored
/// into a plant built from the same configuration and bus step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlantState {
    /// [P, v, y, spool x, dx/dt] in the fidelity's units.
    state: [f64; 5],
    tick: u64,
    bus_step_s: f64,
    /// F̂ added to the disturbance signal.
    load_force_hat: f64,
    transport: DelayLine,
    transport_ticks: usize,
    dead_time: DeadTime,
}

impl PlantState {
    /// The bus step the state was taken with [s]: restore it into a plant with this step.
    pub fn bus_step_s(&self) -> f64 {
        self.bus_step_s
    }
}

/// A saved state that does not fit the plant it is restored into.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum PlantStateError {
    #[error("the state was saved with bus step {saved_s} s, this plant steps {plant_s} s")]
    BusStep { saved_s: f64, plant_s: f64 },
    #[error("the state was saved with a different valve dead time")]
    DeadTime,
}

pub struct Plant {
    cylinder: Cylinder,
    groups: LinearParams,
    valve: Valve,
    state: [f64; 5],
    tick: u64,
    bus_step_s: f64,
    internal_step_s: f64,
    transport: DelayLine,
    transport_ticks: usize,
    dead_time: DeadTime,
    reference: Signal,
    disturbance: Signal,
    /// External load F̂, held over each step and added to `disturbance`.
    load_force_hat: f64,
    /// Spool positions where the right-hand side has a kink, ascending: the area clamp at 0
    /// and 1 and, for the nonlinear plant, the displacement flow cap if it lies between.
    kinks: Vec<f64>,
    /// Â_v from which on the displacement flow caps the ideal flow (infinite for linear).
    full_flow_area_hat: f64,
}

/// The cylinder (with its pump) of `config`'s fidelity.
fn cylinder_of(config: &PlantConfig) -> Cylinder {
    match config.fidelity {
        Fidelity::Linear => Cylinder::linear(config.groups()),
        Fidelity::Nonlinear => Cylinder::nonlinear(config.nonlinear),
    }
}

/// The spool positions where the plant's right-hand side kinks, ascending: the area clamp at 0
/// and 1 and, between them, Â_v from which on the displacement caps the flow.
fn spool_kinks(full_flow_area_hat: f64) -> Vec<f64> {
    std::iter::once(0.0)
        .chain(Some(full_flow_area_hat).filter(|&x| x > 0.0 && x < 1.0))
        .chain(std::iter::once(1.0))
        .collect()
}

/// The kinks the plant of `config` cuts its RK4 steps at ([`crate::integrator::rk4`]): a valve
/// integrated on its own cuts at the same spool positions, so that its opening stays the whole
/// plant's bit for bit.
pub(crate) fn spool_kinks_of(config: &PlantConfig) -> Vec<f64> {
    spool_kinks(cylinder_of(config).full_flow_area_hat())
}

impl Plant {
    /// `bus_step_s`: communication step; the internal RK4 step is chosen independently.
    pub fn new(config: &PlantConfig, bus_step_s: f64) -> Result<Plant, PlantConfigError> {
        config.validate()?;
        check::positive("bus step (s)", bus_step_s)?;
        let groups = config.groups();
        let tau = groups.time_constant_s;
        let valve = config.valve.resolve(tau)?;
        let cylinder = cylinder_of(config);
        let full_flow_area_hat = cylinder.full_flow_area_hat();
        let kinks = spool_kinks(full_flow_area_hat);
        Ok(Plant {
            kinks,
            full_flow_area_hat,
            cylinder,
            groups,
            valve,
            state: [0.0; 5],
            tick: 0,
            bus_step_s,
            internal_step_s: config
                .max_internal_step_s
                .unwrap_or_else(|| default_internal_step_s(&groups, &valve)),
            transport: DelayLine::new(0),
            transport_ticks: 0,
            dead_time: DeadTime::new(valve.dead_time_s, bus_step_s),
            reference: config.reference.with_default_start(0.0),
            disturbance: config.disturbance.with_default_start(5.0 * tau),
            load_force_hat: 0.0,
        })
    }

    /// Time scale τ [s] that maps plant time to the controllers' nondimensional time.
    pub fn time_constant_s(&self) -> f64 {
        self.groups.time_constant_s
    }

    /// The communication step [s].
    pub fn bus_step_s(&self) -> f64 {
        self.bus_step_s
    }

    /// Upper bound on the RK4 step actually used [s].
    pub fn internal_step_s(&self) -> f64 {
        self.internal_step_s
    }

    fn t_s(&self) -> f64 {
        self.tick as f64 * self.bus_step_s
    }

    /// Outputs at the current tick (before the command of this tick is applied).
    pub fn output(&self) -> PlantOutput {
        let t_s = self.t_s();
        let area_hat = Valve::area(self.state[SPOOL]);
        let power = self.cylinder.power_outputs(self.state[PRESSURE], area_hat);
        PlantOutput {
            tick: self.tick,
            t_s,
            reference: self.reference.value_at(t_s),
            velocity: self.cylinder.velocity_hat(self.state[VELOCITY]),
            pressure: self.state[PRESSURE],
            valve_area: self.cylinder.valve_area(area_hat),
            position: self.state[POSITION],
            disturbance: self
                .cylinder
                .disturbance(self.disturbance.value_at(t_s) + self.load_force_hat),
            shaft_torque_nm: power.shaft_torque_nm,
            hydraulic_power_w: power.hydraulic_power_w,
            pump_efficiency: power.pump_efficiency,
        }
    }

    /// Hold `command` (nondimensional valve command) over one bus step and integrate.
    pub fn step(&mut self, command: f64) {
        self.transport.push(command);
        let at_valve = self.transport.lagged(self.transport_ticks);
        let mut t_s = self.t_s();
        for segment in self.dead_time.push(at_valve) {
            let duration_s = segment.step_fraction * self.bus_step_s;
            self.integrate(t_s, duration_s, segment.command);
            t_s += duration_s;
        }
        self.tick += 1;
    }

    /// Integrates over one segment with the delayed valve command held at `command`; the
    /// disturbance is evaluated at every RK4 stage time, and the segment is split where the
    /// disturbance switches on so that no RK4 step straddles its jump (which would cost the
    /// method its order: first-order error in the step size).
    fn integrate(&mut self, t0_s: f64, duration_s: f64, command: f64) {
        if duration_s <= 0.0 {
            return;
        }
        let t1_s = t0_s + duration_s;
        match self.disturbance.switch_on_s() {
            Some(jump_s) if jump_s > t0_s && jump_s < t1_s => {
                self.integrate_smooth(t0_s, jump_s - t0_s, command);
                self.integrate_smooth(jump_s, t1_s - jump_s, command);
            }
            _ => self.integrate_smooth(t0_s, duration_s, command),
        }
    }

    /// RK4 over the half-open piece [t0, t0 + duration) on which the disturbance is smooth: the
    /// last stage, at the piece end, sees the disturbance's left limit there.
    fn integrate_smooth(&mut self, t0_s: f64, duration_s: f64, command: f64) {
        let end_s = t0_s + duration_s;
        let Plant {
            cylinder,
            valve,
            state,
            disturbance,
            load_force_hat,
            internal_step_s,
            kinks,
            full_flow_area_hat,
            ..
        } = self;
        if valve.lag.is_none() {
            state[SPOOL] = valve.static_gain * command;
            state[SPOOL_RATE] = 0.0;
        }
        let kinks = Kinks {
            coordinate: SPOOL,
            breakpoints: kinks,
        };
        rk4(
            state,
            t0_s,
            duration_s,
            *internal_step_s,
            kinks,
            |t, x, piece| {
                let piece = SmoothPiece::of(kinks.breakpoints, piece, *full_flow_area_hat);
                let [dp, dv, dy] = cylinder.derivative(
                    [x[PRESSURE], x[VELOCITY], x[POSITION]],
                    piece.area(x[SPOOL]),
                    piece.full_flow,
                    disturbance.value_at(if t < end_s { t } else { end_s.next_down() })
                        + *load_force_hat,
                );
                let (dx, dx_rate) = valve.derivative(x[SPOOL], x[SPOOL_RATE], command);
                [dp, dv, dy, dx, dx_rate]
            },
        );
    }

    /// External load F̂ = F/(P_dr A_A) added to the configured disturbance from now on, held
    /// over every following step until set again (0 until then).
    pub fn set_load_force_hat(&mut self, load_force_hat: f64) {
        self.load_force_hat = load_force_hat;
    }

    /// A copy of everything that evolves during the run.
    pub fn state(&self) -> PlantState {
        PlantState {
            state: self.state,
            tick: self.tick,
            bus_step_s: self.bus_step_s,
            load_force_hat: self.load_force_hat,
            transport: self.transport.clone(),
            transport_ticks: self.transport_ticks,
            dead_time: self.dead_time.clone(),
        }
    }

    /// Continues from `saved` as if the run had never left it. `saved` must come from a plant
    /// with the same bus step and valve dead time; other parameters may differ (a parameter
    /// change mid-run keeps the state and applies from then on).
    pub fn restore_state(&mut self, saved: &PlantState) -> Result<(), PlantStateError> {
        if saved.bus_step_s.to_bits() != self.bus_step_s.to_bits() {
            return Err(PlantStateError::BusStep {
                saved_s: saved.bus_step_s,
                plant_s: self.bus_step_s,
            });
        }
        if !saved.dead_time.same_delay(&self.dead_time) {
            return Err(PlantStateError::DeadTime);
        }
        self.state = saved.state;
        self.tick = saved.tick;
        self.load_force_hat = saved.load_force_hat;
        self.transport = saved.transport.clone();
        self.transport_ticks = saved.transport_ticks;
        self.dead_time = saved.dead_time.clone();
        Ok(())
    }

    /// Commands the valve driver accepts (nondimensional, V̂_in = V_in/V_r; the area itself
    /// without a valve): the gate and the controllers clamp to it.
    pub fn command_range(&self) -> (f64, f64) {
        self.valve.command_range
    }

    /// Commands whose static valve output spans the area range [0, A_max], i.e. [0, 1/g]:
    /// beyond it the area saturates once the lag has settled (the anti-windup signal).
    pub fn area_limit_command_range(&self) -> (f64, f64) {
        self.valve.area_limit_command_range()
    }

    /// Extra transport delay on the command path, in whole bus ticks (deterministic FIFO,
    /// refilled with zeros: call before the run).
    pub fn set_transport_delay_ticks(&mut self, ticks: usize) {
        self.transport = DelayLine::new(ticks);
        self.transport_ticks = ticks;
    }

    /// Linearisation (nondimensional, valve dead time as 1st-order Padé): continuous (A, B, C)
    /// from command to velocity.
    pub fn linear_model(&self) -> LinearModel {
        LinearModel::new(&self.groups, &self.valve)
    }
}

/// The formulas of one piece between consecutive kinks of the spool position x: each piece
/// evaluates its own branch of Â_v = clamp(x, 0, 1) and of q = min(orifice flow, V_d ω), also
/// slightly beyond the piece, so that every RK4 step sees a smooth right-hand side.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SmoothPiece {
    /// Â_v on this piece: 0 (closed), x (metering) or 1 (fully open).
    area: AreaBranch,
    /// The displacement flow V_d ω, not the orifice, sets the ideal flow (eq 3.7).
    full_flow: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum AreaBranch {
    Closed,
    Metering,
    Open,
}

impl SmoothPiece {
    /// Piece `index` of `breakpoints` = [0, (flow cap,) 1]: the states with x between
    /// breakpoints[index − 1] and breakpoints[index]; the flow is capped from
    /// `full_flow_area_hat` on.
    fn of(breakpoints: &[f64], index: usize, full_flow_area_hat: f64) -> SmoothPiece {
        let lower = index
            .checked_sub(1)
            .map_or(f64::NEG_INFINITY, |i| breakpoints[i]);
        let upper = breakpoints.get(index).copied().unwrap_or(f64::INFINITY);
        let area = if upper <= 0.0 {
            AreaBranch::Closed
        } else if lower >= 1.0 {
            AreaBranch::Open
        } else {
            AreaBranch::Metering
        };
        SmoothPiece {
            area,
            full_flow: lower >= full_flow_area_hat,
        }
    }

    fn area(&self, spool: f64) -> f64 {
        match self.area {
            AreaBranch::Closed => 0.0,
            AreaBranch::Metering => spool,
            AreaBranch::Open => 1.0,
        }
    }
}

/// h_max = 0.1/ω_max, ω_max [rad/s] the fastest of the valve ω_n and the open-loop plant
/// eigenvalue magnitudes: |λ h| ≤ 0.1, far inside RK4's stability region (|λ h| < 2.78) and
/// with a per-step error of order (λh)⁵/120 ≈ 1e-7.
pub(crate) fn default_internal_step_s(groups: &LinearParams, valve: &Valve) -> f64 {
    let plant_rate = groups.fastest_open_loop_rate() / groups.time_constant_s;
    let valve_rate = valve.lag.map_or(0.0, |lag| lag.natural_frequency_rad_s);
    0.1 / plant_rate.max(valve_rate)
}
