//! Scenario parsing and validation: every error names the offending key.

mod common;

use common::{parse, same_limits, UNSATURATED};
use imp_controller::dissertation::{HINF_DEN, HINF_NUM};
use imp_controller::{
    build, continuous_model, CommandLimits, ControllerConfig, ControllerConfigError, HinfConfig,
};
use nalgebra::Complex;

fn build_error(toml_text: &str) -> ControllerConfigError {
    match build(&parse(toml_text), 0.01, UNSATURATED) {
        Ok(_) => panic!("expected an error for {toml_text:?}"),
        Err(e) => e,
    }
}

fn assert_key(toml_text: &str, key: &str) {
    let error = build_error(toml_text);
    assert_eq!(error.key(), Some(key), "{error}");
    assert!(error.to_string().contains(key), "{error}");
}

#[test]
fn every_kind_parses_and_builds_with_its_defaults() {
    for (text, kind) in [
        ("kind = 'open_loop'", "open_loop"),
        ("kind = 'p'\nkp = 1.0", "p"),
        ("kind = 'pd'\nkp = 100.76\nkd = 11.0", "pd"),
        ("kind = 'pid'\nkp = 0.12\nki = 0.8", "pid"),
        ("kind = 'hinf'", "hinf"),
        ("kind = 'tdof'\nprewarp_rad_per_tau = 1.0", "tdof"),
        ("kind = 'lti'\nnum = [1.0]\nden = [1.0, 1.0]", "lti"),
    ] {
        let config = parse(text);
        assert_eq!(config.kind(), kind);
        assert_eq!(
            build(&config, 0.01, same_limits((0.0, 1.0)))
                .unwrap()
                .name(),
            kind
        );
    }
    assert_eq!(
        parse("kind = 'hinf'"),
        ControllerConfig::Hinf(HinfConfig::default())
    );
}

#[test]
fn open_loop_defaults_to_table_5_1_command() {
    let mut open_loop = build(&ControllerConfig::default(), 0.01, same_limits((0.0, 1.0))).unwrap();
    assert_eq!(open_loop.step(&common::sample(0, 0.0, 0.0)), 0.8);
    assert!(open_loop.discrete_model().is_none());
}

#[test]
fn unknown_keys_and_kinds_are_rejected() {
    let unknown_key = toml::from_str::<ControllerConfig>("kind = 'p'\nkp = 1.0\nki = 2.0");
    assert!(unknown_key.unwrap_err().to_string().contains("ki"));
    let unknown_kind = toml::from_str::<ControllerConfig>("kind = 'lqr'");
    assert!(unknown_kind.unwrap_err().to_string().contains("lqr"));
}

#[test]
fn invalid_values_name_their_key() {
    assert_key("kind = 'pd'\nkp = nan\nkd = 1.0", "kp");
    assert_key("kind = 'pid'\nkp = 1.0\nki = inf", "ki");
    assert_key("kind = 'open_loop'\ncommand = -inf", "command");
    assert_key(
        "kind = 'pd'\nkp = 1.0\nkd = 1.0\nderivative_filter_tau = -0.1",
        "derivative_filter_tau",
    );
    assert_key("kind = 'lti'\nnum = [1.0]\nden = [0.0, 1.0]", "den");
    assert_key(
        "kind = 'lti'\nnum = [1.0, 2.0, 3.0]\nden = [1.0, 1.0]",
        "num",
    );
    assert_key("kind = 'lti'\nnum = []\nden = [1.0]", "num");
    assert_key("kind = 'lti'\nnum = [1.0, nan]\nden = [1.0, 1.0]", "num[1]");
    assert_key(
        "kind = 'tdof'\nkr_num = [1.0, 0.0]\nkr_den = [1.0]",
        "kr_num",
    );
    assert_key("kind = 'tdof'\nky_den = [0.0]", "ky_den");
    assert_key(
        "kind = 'hinf'\nprewarp_rad_per_tau = -1.0",
        "prewarp_rad_per_tau",
    );
    // Nyquist at dt = 0.01 is pi / 0.01 = 314 rad/tau.
    assert_key(
        "kind = 'hinf'\nprewarp_rad_per_tau = 400.0",
        "prewarp_rad_per_tau",
    );
}

#[test]
fn leading_numerator_zeros_do_not_make_a_function_improper() {
    let config = parse("kind = 'lti'\nnum = [0.0, 0.0, 2.0]\nden = [1.0, 1.0]");
    assert!(build(&config, 0.01, UNSATURATED).is_ok());
}

#[test]
fn build_arguments_name_their_key() {
    let config = parse("kind = 'p'\nkp = 1.0");
    let key = |dt, range, area_limit| {
        build(&config, dt, CommandLimits { range, area_limit })
            .err()
            .unwrap()
            .key()
            .map(String::from)
    };
    let unit = (0.0, 1.0);
    assert_eq!(key(0.0, unit, unit).as_deref(), Some("dt_nd"));
    assert_eq!(key(f64::NAN, unit, unit).as_deref(), Some("dt_nd"));
    assert_eq!(
        key(0.01, (1.0, 0.0), unit).as_deref(),
        Some("command_range")
    );
    assert_eq!(
        key(0.01, (0.0, f64::NAN), unit).as_deref(),
        Some("command_range")
    );
    assert_eq!(
        key(0.01, unit, (0.0, f64::NAN)).as_deref(),
        Some("area_limit_command_range")
    );
    assert_eq!(
        key(0.01, (2.0, 3.0), unit).as_deref(),
        Some("command_range"),
        "a command range that misses the area range entirely"
    );
}

#[test]
fn an_infinite_limit_is_no_limit() {
    // The dissertation's loops have no command clamp and no anti-windup: both limits open.
    let config = parse("kind = 'pid'\nkp = 1.0\nki = 1.0");
    let open = (f64::NEG_INFINITY, f64::INFINITY);
    let limits = CommandLimits {
        range: open,
        area_limit: open,
    };
    let mut controller = build(&config, 0.01, limits).unwrap();
    let command = controller.step(&imp_controller::Measurement {
        tick: 0,
        reference: 1e6,
        velocity: 0.0,
    });
    assert_eq!(command, 1e6);
}

#[test]
fn external_is_not_built_in_process() {
    let error = build_error("kind = 'external'");
    assert_eq!(error, ControllerConfigError::External);
    assert!(error.to_string().contains("orchestrator must wait"));
    assert!(continuous_model(&parse("kind = 'external'"))
        .unwrap()
        .is_none());
}

#[test]
fn hinf_continuous_model_acts_on_the_error() {
    let model = continuous_model(&parse("kind = 'hinf'")).unwrap().unwrap();
    assert!(model.is_proper());
    let dc = model
        .state_space
        .transfer_at(Complex::new(0.0, 0.0))
        .unwrap();
    let k0 = HINF_NUM[5] / HINF_DEN[6];
    assert!((dc[0].re - k0).abs() < 1e-9 * k0 && (dc[1].re + k0).abs() < 1e-9 * k0);
}

#[test]
fn limits_with_open_ends_cross_json_unchanged() {
    for limits in [
        CommandLimits {
            range: (f64::NEG_INFINITY, f64::INFINITY),
            area_limit: (f64::NEG_INFINITY, f64::INFINITY),
        },
        CommandLimits {
            range: (0.0, 1.0),
            area_limit: (-0.25, f64::INFINITY),
        },
    ] {
        let json = serde_json::to_string(&limits).unwrap();
        let back: CommandLimits = serde_json::from_str(&json).unwrap();
        assert_eq!(back, limits, "{json}");
    }
    let open = serde_json::to_string(&CommandLimits {
        range: (f64::NEG_INFINITY, 2.0),
        area_limit: (0.0, f64::INFINITY),
    })
    .unwrap();
    assert_eq!(open, r#"{"range":[null,2.0],"area_limit":[0.0,null]}"#);
}
