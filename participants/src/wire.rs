//! The one mapping between plant outputs and the bus's state sample (docs/protocol.md), both
//! ways: the `plant` binary and the benches publish with it, the trace collector reads with it.
//! Plain data: no IPC happens here.

use imp_loop_wire::StateSample;

use imp_plant::PlantOutput;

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

/// The plant outputs exactly as they crossed the wire (inverse of [`state_sample`]).
pub fn plant_output(state: &StateSample) -> PlantOutput {
    PlantOutput {
        tick: state.tick,
        t_s: state.t_s,
        reference: state.reference,
        velocity: state.velocity,
        pressure: state.pressure,
        valve_area: state.valve_area,
        position: state.position,
        disturbance: state.disturbance,
        shaft_torque_nm: state.shaft_torque_nm,
        hydraulic_power_w: state.hydraulic_power_w,
        pump_efficiency: state.pump_efficiency,
    }
}
