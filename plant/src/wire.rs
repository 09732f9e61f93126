//! The one mapping from plant outputs to the bus's state sample (docs/protocol.md), shared by
//! the `plant` binary and the benchmarks. Plain data: no IPC happens here.

use imp_schemas::StateSample;

use crate::PlantOutput;

/// `output` as a state sample: every output field bit-exact; flags and timestamps zero, for the
/// publisher to fill in.
pub fn state_sample(output: &PlantOutput) -> StateSample {
    StateSample {
        tick: output.tick,
        t_s: output.t_s,
        reference: output.reference,
        velocity: output.velocity,
        pressure: output.pressure,
        valve_area: output.valve_area,
        position: output.position,
        disturbance: output.disturbance,
        shaft_torque_nm: output.shaft_torque_nm,
        hydraulic_power_w: output.hydraulic_power_w,
        pump_efficiency: output.pump_efficiency,
        ..StateSample::default()
    }
}
