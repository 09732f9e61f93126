//! Plant -> controller (and trace collector): the measured outputs at one tick.

use iceoryx2::prelude::ZeroCopySend;

/// Set on the sample published after the last tick: it carries the last tick's latency and
/// the state at `t = steps * dt`; it is not part of the trace and must not be answered.
pub const STATE_FLAG_FINAL: u32 = 1;

/// Published by the plant at the start of tick `tick` (all `PlantOutput` fields, bit-exact).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("imp::StateSample")]
#[repr(C)]
pub struct StateSample {
    pub schema_version: u32,
    /// Bit set of `STATE_FLAG_*`.
    pub flags: u32,
    pub tick: u64,
    pub t_s: f64,
    pub reference: f64,
    pub velocity: f64,
    pub pressure: f64,
    pub valve_area: f64,
    pub position: f64,
    pub disturbance: f64,
    pub shaft_torque_nm: f64,
    pub hydraulic_power_w: f64,
    pub pump_efficiency: f64,
    /// CLOCK_MONOTONIC [ns] just before `send` (system-wide, comparable across processes).
    pub published_ns: u64,
    /// CLOCK_MONOTONIC [ns] when the plant received command `tick - 1`; 0 at tick 0.
    pub prev_command_received_ns: u64,
    /// Loop latency of tick `tick - 1`: state published -> command received by the plant [ns].
    pub prev_loop_latency_ns: u64,
}

impl Default for StateSample {
    /// All outputs and timestamps zero, stamped with this build's [`imp_schemas::SCHEMA_VERSION`].
    fn default() -> Self {
        StateSample {
            schema_version: imp_schemas::SCHEMA_VERSION,
            flags: 0,
            tick: 0,
            t_s: 0.0,
            reference: 0.0,
            velocity: 0.0,
            pressure: 0.0,
            valve_area: 0.0,
            position: 0.0,
            disturbance: 0.0,
            shaft_torque_nm: 0.0,
            hydraulic_power_w: 0.0,
            pump_efficiency: 0.0,
            published_ns: 0,
            prev_command_received_ns: 0,
            prev_loop_latency_ns: 0,
        }
    }
}

impl StateSample {
    pub fn is_final(&self) -> bool {
        self.flags & STATE_FLAG_FINAL != 0
    }
}
