//! The valve on its own: the same dynamics, dead time and RK4 step as inside [`crate::Plant`],
//! with the valve command as input and the opening Â_v as output, so that a system can put the
//! valve between the controller and a plant without its valve (`[valve] preset = "none"`).

use crate::config::{PlantConfig, PlantConfigError};
use crate::delay::DeadTime;
use crate::integrator::{rk4, Kinks};
use crate::plant::{default_internal_step_s, spool_kinks_of};
use crate::valve::Valve;

/// Spool state [x, dx/dt], as in the plant's state vector.
pub struct StandaloneValve {
    valve: Valve,
    dead_time: DeadTime,
    spool: [f64; 2],
    bus_step_s: f64,
    internal_step_s: f64,
    /// The whole plant's kinks in the spool position x, where its RK4 cuts a step.
    kinks: Vec<f64>,
}

impl StandaloneValve {
    /// The valve of `config` (its `[valve]` table), stepped every `bus_step_s` with the RK4
    /// step the whole plant of `config` would use.
    pub fn new(config: &PlantConfig, bus_step_s: f64) -> Result<StandaloneValve, PlantConfigError> {
        config.validate()?;
        let groups = config.groups();
        let valve = config.valve.resolve(groups.time_constant_s)?;
        Ok(StandaloneValve {
            valve,
            dead_time: DeadTime::new(valve.dead_time_s, bus_step_s),
            spool: [0.0; 2],
            bus_step_s,
            internal_step_s: config
                .max_internal_step_s
                .unwrap_or_else(|| default_internal_step_s(&groups, &valve)),
            kinks: spool_kinks_of(config),
        })
    }

    /// Whether the opening answers the same tick's command: only a valve without lag and
    /// without dead time does.
    pub fn has_feedthrough(&self) -> bool {
        self.valve.lag.is_none() && self.valve.dead_time_s == 0.0
    }

    /// Â_v = A_v/A_max at the current tick, before this tick's command acts (with
    /// feedthrough: after [`StandaloneValve::step`] has taken it).
    pub fn opening(&self) -> f64 {
        Valve::area(self.spool[0])
    }

    /// Holds `command` over one bus step behind the dead time, as the plant does. A valve
    /// without lag follows its delayed command at once, so with feedthrough
    /// [`StandaloneValve::opening`] is this tick's g·u.
    pub fn step(&mut self, command: f64) {
        let Self {
            valve,
            dead_time,
            spool,
            bus_step_s,
            internal_step_s,
            kinks,
        } = self;
        let kinks = Kinks {
            coordinate: 0,
            breakpoints: kinks,
        };
        for segment in dead_time.push(command) {
            let duration_s = segment.step_fraction * *bus_step_s;
            if duration_s <= 0.0 {
                continue;
            }
            if valve.lag.is_none() {
                *spool = [valve.static_gain * segment.command, 0.0];
            }
            rk4(
                spool,
                0.0,
                duration_s,
                *internal_step_s,
                kinks,
                |_, x, _| {
                    let (dx, dx_rate) = valve.derivative(x[0], x[1], segment.command);
                    [dx, dx_rate]
                },
            );
        }
    }

    /// The driver's command range, as [`crate::Plant::command_range`].
    pub fn command_range(&self) -> (f64, f64) {
        self.valve.command_range
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Plant, Signal, ValveConfig, ValvePreset};

    fn config(preset: ValvePreset) -> PlantConfig {
        PlantConfig {
            valve: ValveConfig {
                preset,
                ..ValveConfig::default()
            },
            disturbance: Signal::None,
            ..PlantConfig::default()
        }
    }

    /// The spool evolves on its own inside the plant's RK4 (nothing feeds back into it), with
    /// the same steps: the standalone valve gives the plant's own opening bit for bit.
    #[test]
    fn opening_is_the_plants_valve_area_bit_for_bit() {
        for preset in [ValvePreset::Slow, ValvePreset::Fast] {
            let config = config(preset);
            let mut plant = Plant::new(&config, 1e-3).unwrap();
            let mut valve = StandaloneValve::new(&config, 1e-3).unwrap();
            assert!(!valve.has_feedthrough());
            for tick in 0..200 {
                let command = if tick < 100 {
                    0.6
                } else {
                    0.2 + 1e-3 * tick as f64
                };
                assert_eq!(
                    valve.opening().to_bits(),
                    plant.output().valve_area.to_bits(),
                    "{preset:?} tick {tick}"
                );
                valve.step(command);
                plant.step(command);
            }
            assert!(valve.opening() > 0.1, "the valve opened");
        }
    }

    #[test]
    fn a_valve_without_lag_or_dead_time_answers_in_the_same_tick() {
        let mut valve = StandaloneValve::new(&config(ValvePreset::None), 1e-3).unwrap();
        assert!(valve.has_feedthrough());
        valve.step(0.4);
        assert_eq!(valve.opening(), 0.4);
        valve.step(1.7);
        assert_eq!(valve.opening(), 1.0, "the opening saturates at A_max");
    }
}
