//! Helpers shared by the integration tests.
// Each test crate uses a subset of these helpers.
#![allow(dead_code)]

use imp_controller::{build, CommandLimits, Controller, ControllerConfig, Measurement};

/// Limits wide enough never to act.
pub const UNSATURATED: CommandLimits = same_limits((-1e12, 1e12));

/// The command range and the area limit both equal to `range` (a valve without a driver).
pub const fn same_limits(range: (f64, f64)) -> CommandLimits {
    CommandLimits {
        range,
        area_limit: range,
    }
}

pub fn parse(toml_text: &str) -> ControllerConfig {
    toml::from_str(toml_text).expect("valid controller table")
}

pub fn built(toml_text: &str, dt_nd: f64, limits: CommandLimits) -> Box<dyn Controller> {
    build(&parse(toml_text), dt_nd, limits).expect("controller builds")
}

pub fn sample(tick: u64, reference: f64, velocity: f64) -> Measurement {
    Measurement {
        tick,
        reference,
        velocity,
    }
}
