//! Scenario tables deserialise into the config types; meaningless values are rejected by key.

use imp_plant::{Fidelity, Plant, PlantConfig, PlantConfigError, Signal, ValveConfig, ValvePreset};

#[test]
fn scenario_tables_deserialise() {
    let mut config: PlantConfig = toml::from_str(
        r#"
        fidelity = "nonlinear"
        max_internal_step_s = 1e-4
        [nonlinear]
        bulk_modulus_pa = 1.5e9
        [nonlinear.torque]
        c_hat = 0.3
        "#,
    )
    .unwrap();
    assert_eq!(config.fidelity, Fidelity::Nonlinear);
    assert_eq!(config.nonlinear.bulk_modulus_pa, 1.5e9);
    assert_eq!(config.nonlinear.torque.c_hat, 0.3);
    assert_eq!(config.nonlinear.mass_kg, 50.0);
    assert_eq!(config.reference, Signal::default_reference());
    config.valve = toml::from_str("preset = \"fast\"\ndamping_ratio = 0.7").unwrap();
    assert_eq!(config.valve.preset, ValvePreset::Fast);
    config.reference =
        toml::from_str("kind = \"sine\"\namplitude = 0.1\nfrequency_hz = 2.0").unwrap();
    config.disturbance =
        toml::from_str("kind = \"chirp\"\namplitude = 0.2\nsweep_s = 10.0\nstart_s = 1.0").unwrap();
    assert!(
        matches!(config.disturbance, Signal::Chirp { f0_hz, f1_hz, .. } if f0_hz == 0.1 && f1_hz == 30.0)
    );
    assert!(Plant::new(&config, 0.001).is_ok());
    // The whole config survives a serde round trip (the orchestrator ships it to the plant).
    let text = toml::to_string(&config).unwrap();
    assert_eq!(toml::from_str::<PlantConfig>(&text).unwrap(), config);
}

#[test]
fn unknown_keys_are_rejected() {
    assert!(toml::from_str::<PlantConfig>("fidelty = \"linear\"").is_err());
    assert!(toml::from_str::<PlantConfig>("[linear]\nxi1 = 10.0").is_err());
    assert!(toml::from_str::<ValveConfig>("dead_time = 0.01").is_err());
    assert!(toml::from_str::<Signal>("kind = \"step\"\namplitude = 1.0\nstart = 0.0").is_err());
}

fn error_key(config: PlantConfig) -> String {
    match config.validate().unwrap_err() {
        PlantConfigError::OutOfRange { key, .. } | PlantConfigError::Inconsistent { key, .. } => {
            key
        }
    }
}

#[test]
fn meaningless_values_name_their_key() {
    let nonlinear = PlantConfig {
        fidelity: Fidelity::Nonlinear,
        ..PlantConfig::default()
    };
    let mut negative_bulk = nonlinear.clone();
    negative_bulk.nonlinear.bulk_modulus_pa = -2e9;
    assert_eq!(error_key(negative_bulk), "plant.nonlinear.bulk_modulus_pa");
    let mut nan_mass = nonlinear;
    nan_mass.nonlinear.mass_kg = f64::NAN;
    assert_eq!(error_key(nan_mass), "plant.nonlinear.mass_kg");
    let mut zero_mass = PlantConfig::default();
    zero_mass.linear.mass_hat = 0.0;
    assert_eq!(error_key(zero_mass), "plant.linear.mass_hat");
    let negative_dead_time = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Slow,
            dead_time_s: Some(-0.001),
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    assert_eq!(error_key(negative_dead_time), "valve.dead_time_s");
    let zero_damping = PlantConfig {
        valve: ValveConfig {
            preset: ValvePreset::Fast,
            damping_ratio: Some(0.0),
            ..ValveConfig::default()
        },
        ..PlantConfig::default()
    };
    assert_eq!(error_key(zero_damping), "valve.damping_ratio");
    let bad_reference = PlantConfig {
        reference: Signal::Step {
            amplitude: f64::INFINITY,
            start_s: None,
        },
        ..PlantConfig::default()
    };
    assert_eq!(error_key(bad_reference), "reference.amplitude");
    assert!(Plant::new(&PlantConfig::default(), 0.0).is_err());
}
