//! Helpers shared by the integration tests.
// Each test crate uses a subset of these helpers.
#![allow(dead_code)]

use imp_controller::{build, Controller, ControllerConfig, Measurement};

/// Saturation wide enough never to act.
pub const UNSATURATED: (f64, f64) = (-1e12, 1e12);

pub fn parse(toml_text: &str) -> ControllerConfig {
    toml::from_str(toml_text).expect("valid controller table")
}

pub fn built(toml_text: &str, dt_nd: f64, saturation: (f64, f64)) -> Box<dyn Controller> {
    build(&parse(toml_text), dt_nd, saturation).expect("controller builds")
}

pub fn sample(tick: u64, reference: f64, velocity: f64) -> Measurement {
    Measurement {
        tick,
        reference,
        velocity,
    }
}
