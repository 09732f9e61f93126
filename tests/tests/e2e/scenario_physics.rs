//! Every shipped scenario, run in-process, checked against the physics it is meant to show.
//! Expected values are closed forms derived here from the model equations (eqs. 5.9, 5.11,
//! 5.14, 5.19-5.21, 5.27) and Table 5.1, never numbers copied from a run.

use std::collections::BTreeSet;
use std::path::PathBuf;

use imp_orchestrator::inprocess::{run_in_process, sampling_report};
use imp_orchestrator::metrics::{response_metrics, ResponseMetrics};
use imp_orchestrator::scenario::Scenario;
use imp_orchestrator::trace::{TraceRow, TraceWriter};
use imp_plant::valve::DISSERTATION_VALVE_GAIN;
use imp_plant::{LinearParams, NonlinearParams};

/// The scenarios this file checks; `every_shipped_scenario_is_checked` keeps it complete.
const CHECKED: [&str; 16] = [
    "default",
    "fast-valve-pd",
    "hinf",
    "nonlinear-flow-cap",
    "nonlinear-load-reversal",
    "nonlinear-open-loop",
    "nonlinear-overrunning-load",
    "nonlinear-pi",
    "nonlinear-pi-fast",
    "open-loop",
    "pd",
    "pi",
    "pi-fast",
    "tdof",
    "tdof-limits",
    "valve-open-loop",
];

fn scenario_path(name: &str) -> PathBuf {
    crate::support::workspace_root()
        .join("scenarios")
        .join(format!("{name}.toml"))
}

struct Run {
    scenario: Scenario,
    rows: Vec<TraceRow>,
    metrics: ResponseMetrics,
}

fn run(name: &str) -> Run {
    let scenario = Scenario::load(&scenario_path(name)).unwrap();
    let mut trace = TraceWriter::in_memory();
    run_in_process(&scenario, &mut trace).unwrap();
    let rows = trace.rows().to_vec();
    let metrics = response_metrics(&rows, scenario.dt_s()).unwrap();
    Run {
        scenario,
        rows,
        metrics,
    }
}

/// Table 5.1 groups with η_a = 1 (docs/physics.md).
fn groups() -> LinearParams {
    LinearParams::default()
}

/// Velocity just before the disturbance switches on.
fn before_disturbance(run: &Run) -> &TraceRow {
    let onset = run
        .rows
        .iter()
        .position(|r| r.output.disturbance != 0.0)
        .unwrap();
    &run.rows[onset - 1]
}

/// Time the velocity first reaches 90 % of the reference.
fn rise_time_s(run: &Run) -> f64 {
    run.rows
        .iter()
        .find(|r| r.output.velocity >= 0.9 * r.output.reference && r.output.reference > 0.0)
        .unwrap()
        .output
        .t_s
}

fn close(actual: f64, expected: f64, relative: f64) -> bool {
    (actual - expected).abs() <= relative * expected.abs()
}

#[test]
fn every_shipped_scenario_is_checked() {
    let shipped: BTreeSet<String> =
        std::fs::read_dir(crate::support::workspace_root().join("scenarios"))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
            .collect();
    let checked: BTreeSet<String> = CHECKED.iter().map(|s| s.to_string()).collect();
    assert_eq!(shipped, checked);
}

#[test]
fn open_loop_is_the_underdamped_second_order_system_of_eq_5_14() {
    let g = groups();
    let run = run("open-loop");
    let (m, b, xi1, xi2, eta) = (
        g.mass_hat,
        g.damping_hat,
        g.xi_1,
        g.xi_2,
        g.force_efficiency,
    );
    // Characteristic polynomial of eq. 5.14: s² + (b/m + 1) s + (b + η ξ2)/m.
    let a1 = b / m + 1.0;
    let a2 = (b + eta * xi2) / m;
    let zeta = a1 / (2.0 * a2.sqrt());
    let overshoot_pct = 100.0 * (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
    // The zero-free eq. 5.14 has the textbook overshoot; the window ends at 5 τ, where the
    // envelope e^{-ζ ω_n t} has decayed to 3e-4, so v_f is the steady state.
    assert!(
        (run.metrics.overshoot_pct - overshoot_pct).abs() < 0.5,
        "overshoot {} vs {overshoot_pct}",
        run.metrics.overshoot_pct
    );
    let area = 0.8;
    let steady = eta * xi1 * area / (b + eta * xi2);
    assert!(close(
        before_disturbance(&run).output.velocity,
        steady,
        1e-3
    ));
    // With F̂ = 0.75: b v = η(ξ1 A − ξ2 v) − F  =>  v = (η ξ1 A − F)/(b + η ξ2).
    let loaded = (eta * xi1 * area - 0.75) / (b + eta * xi2);
    assert!(close(run.metrics.final_velocity, loaded, 1e-3));
}

#[test]
fn pd_has_no_overshoot_and_the_designed_one_percent_error() {
    let g = groups();
    let run = run("pd");
    let (b, xi1, xi2, eta) = (g.damping_hat, g.xi_1, g.xi_2, g.force_efficiency);
    let kp = 100.76;
    assert!(
        run.metrics.overshoot_pct < 0.1,
        "{}",
        run.metrics.overshoot_pct
    );
    // Eq. 5.20: DC gain η ξ1 K_p / (b + η ξ1 K_p + η ξ2).
    let denominator = b + eta * xi1 * kp + eta * xi2;
    let error = 1.0 - eta * xi1 * kp / denominator;
    assert!(
        (run.metrics.steady_state_error - error).abs() < 2e-4,
        "{}",
        run.metrics.steady_state_error
    );
    // Disturbance rejection, §5.4.1.2: the velocity drops by F/(b + η ξ1 K_p + η ξ2) ≈ 0.001 F.
    let loaded = (eta * xi1 * kp * 0.8 - 0.75) / denominator;
    assert!(close(run.metrics.final_velocity, loaded, 1e-3));
}

#[test]
fn fast_valve_pd_is_unstable_with_the_stated_dead_time() {
    // docs/validation.md: with t_d = τ/100 the linearised loop has a right-half-plane pole, and
    // the saturated loop ends in a limit cycle between the valve's stops.
    let run = run("fast-valve-pd");
    let report = sampling_report(&run.scenario).unwrap();
    assert!(report.continuous_max_real_part_per_tau.unwrap() > 0.0);
    let before = before_disturbance(&run).output.tick as usize;
    let tail = &run.rows[before * 4 / 5..before];
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
            (lo.min(r.output.valve_area), hi.max(r.output.valve_area))
        });
    assert_eq!(
        (lo, hi),
        (0.0, 1.0),
        "the valve area swings between its limits"
    );
}

#[test]
fn slow_valve_open_loop_has_the_exact_dead_time_and_the_valve_gain_of_eq_5_27() {
    let g = groups();
    let run = run("valve-open-loop");
    let dead_time_s = 0.015;
    for r in &run.rows {
        if r.output.t_s <= dead_time_s + 1e-12 {
            assert_eq!(
                r.output.valve_area, 0.0,
                "area moved at t = {} before the dead time",
                r.output.t_s
            );
        }
    }
    assert!(run
        .rows
        .iter()
        .any(|r| r.output.t_s > dead_time_s && r.output.valve_area > 0.0));
    let area = 0.8 * DISSERTATION_VALVE_GAIN;
    let steady = g.force_efficiency * g.xi_1 * area / (g.damping_hat + g.force_efficiency * g.xi_2);
    assert!(close(
        before_disturbance(&run).output.velocity,
        steady,
        2e-3
    ));
    assert!(close(
        before_disturbance(&run).output.valve_area,
        area,
        1e-3
    ));
}

#[test]
fn pi_tracks_without_overshoot_and_rejects_the_disturbance() {
    let run = run("pi");
    assert!(
        run.metrics.overshoot_pct < 1.0,
        "{}",
        run.metrics.overshoot_pct
    );
    assert!(run.metrics.steady_state_error.abs() < 1e-3);
    assert!(
        close(run.metrics.final_velocity, 0.8, 5e-3),
        "{}",
        run.metrics.final_velocity
    );
}

#[test]
fn faster_pi_gains_rise_faster_and_overshoot() {
    // §6.5.2, Fig. 6.25: (0.4, 1.2) instead of (0.12, 0.8) speeds the response up at the price
    // of overshoot and oscillation.
    let slow = run("pi");
    let fast = run("pi-fast");
    assert!(rise_time_s(&fast) < 0.75 * rise_time_s(&slow));
    assert!(fast.metrics.overshoot_pct > slow.metrics.overshoot_pct + 5.0);
    assert!(fast.metrics.steady_state_error.abs() < 2e-3);
}

#[test]
fn hinf_settles_faster_than_pi_with_small_overshoot() {
    let pi = run("pi");
    let hinf = run("hinf");
    assert!(
        hinf.metrics.overshoot_pct < 5.0,
        "{}",
        hinf.metrics.overshoot_pct
    );
    assert!(hinf.metrics.settling_time_s.unwrap() < pi.metrics.settling_time_s.unwrap());
    // Eq. 5.37 has a pole at -0.01, not 0: a small residual error remains.
    assert!(hinf.metrics.steady_state_error.abs() < 0.02);
}

#[test]
fn tdof_removes_the_steady_error_and_overshoots_less_than_hinf() {
    let hinf = run("hinf");
    let tdof = run("tdof");
    assert!(tdof.metrics.steady_state_error.abs() < 1e-3);
    assert!(tdof.metrics.overshoot_pct < hinf.metrics.overshoot_pct);
    assert!(close(tdof.metrics.final_velocity, 0.8, 2e-3));
}

/// Overshoot [%] and settling time [s] of the continuous-time TDOF loop, integrated
/// independently by scipy (scripts/tdof_reference.py) on the ticks of `rate_hz`.
fn tdof_reference(rate_hz: f64) -> (f64, f64) {
    let script = crate::support::workspace_root().join("scripts/tdof_reference.py");
    let output = std::process::Command::new(crate::support::python())
        .arg(&script)
        .args(["--rate-hz", &rate_hz.to_string()])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let metrics: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    (
        metrics["overshoot_pct"].as_f64().unwrap(),
        metrics["settling_time_s"].as_f64().unwrap(),
    )
}

#[test]
fn tdof_without_the_projects_limits_reproduces_the_continuous_loop_and_keeps_hinf_speed() {
    // The dissertation's loop (§6.5.1: one saturation, the area; K_y of eq. 5.39 linear), as
    // an independent continuous-time integration gives it: the sampled 8 kHz loop agrees to a
    // tenth of a percentage point and a millisecond, the difference of sampling the
    // controller at dt = 2e-3 τ (docs/validation.md).
    let tdof = run("tdof");
    let (overshoot_pct, settling_s) = tdof_reference(1.0 / tdof.scenario.dt_s());
    assert!(
        (tdof.metrics.overshoot_pct - overshoot_pct).abs() < 0.15,
        "{} vs {overshoot_pct}",
        tdof.metrics.overshoot_pct
    );
    let settled = tdof.metrics.settling_time_s.unwrap();
    assert!(
        (settled - settling_s).abs() < 1e-3,
        "{settled} vs {settling_s}"
    );
    // Conclusion 18: the speed of H∞ is kept, and the overshoot is below H∞'s.
    let hinf = run("hinf");
    assert!(settled <= hinf.metrics.settling_time_s.unwrap());
    assert!(tdof.metrics.overshoot_pct < 0.5 * hinf.metrics.overshoot_pct);
}

#[test]
fn the_projects_anti_windup_and_command_clamp_slow_tdof_down() {
    // Holding K_y's integrator while the pre-filter's kick is outside [0, 1/g], and clamping
    // that kick to 0-5 V, cost the loop its speed: it settles in more than twice the time.
    let seed = run("tdof");
    let limited = run("tdof-limits");
    assert!(limited.scenario.anti_windup && !seed.scenario.anti_windup);
    let settled = |r: &Run| r.metrics.settling_time_s.unwrap();
    assert!(settled(&limited) > 2.0 * settled(&seed));
    assert!(limited.metrics.overshoot_pct > seed.metrics.overshoot_pct + 0.5);
    // The project's limits act: commands beyond 1/g and clamped at 5 V/3.7 V.
    let area_limit = 1.0 / DISSERTATION_VALVE_GAIN;
    assert!(limited.rows.iter().any(|r| r.command == 5.0 / 3.7));
    assert!(seed.rows.iter().any(|r| r.command > 5.0 / 3.7));
    assert!(limited
        .rows
        .iter()
        .all(|r| (0.0..=5.0 / 3.7).contains(&r.command)));
    // Held, K_y's integrator lags, and the command swings down to the clamp at 0.
    assert!(limited.rows.iter().any(|r| r.command == 0.0));
    assert!(seed.rows.iter().all(|r| r.command > 0.0));
    assert!(seed.rows.iter().any(|r| r.command > area_limit));
}

#[test]
fn nonlinear_open_loop_is_slowed_by_the_growing_volume_and_reports_pump_power() {
    let linear = run("valve-open-loop");
    let nonlinear = run("nonlinear-open-loop");
    // Same steady state within the small extra losses (k0, k2), but V_o + A_A y grows as the
    // cylinder extends, so the oscillation is slower and less overshooting.
    let v_lin = before_disturbance(&linear).output.velocity;
    let v_nl = before_disturbance(&nonlinear).output.velocity;
    assert!(v_nl < v_lin && v_nl > 0.97 * v_lin, "{v_nl} vs {v_lin}");
    let last = nonlinear.rows.last().unwrap();
    assert!(last.output.pump_efficiency > 0.0 && last.output.pump_efficiency < 1.0);
    assert!(last.output.shaft_torque_nm > 0.0);
    // Hydraulic power P_d Q_d with Q_d ≥ A_A v (leakage is lost): at least the piston power.
    let piston_power_w = last.output.pressure * 3.5e-4 * last.output.velocity;
    assert!(last.output.hydraulic_power_w >= piston_power_w);
}

#[test]
fn nonlinear_pi_holds_the_reference_against_the_load() {
    let run = run("nonlinear-pi");
    assert!(run.metrics.overshoot_pct < 1.0);
    assert!(close(run.metrics.final_velocity, 0.8, 2e-3));
    // Steady state under load: A_A P = b v + F (η_a = 1), so P = (1750·0.8 + 6562.5)/3.5e-4.
    let last = run.rows.last().unwrap();
    assert!(
        close(last.output.pressure, (1750.0 * 0.8 + 6562.5) / 3.5e-4, 2e-3),
        "{}",
        last.output.pressure
    );
}

#[test]
fn default_scenario_settles_on_the_reference_under_load() {
    let run = run("default");
    assert!(run.metrics.steady_state_error.abs() < 1e-3);
    assert!(close(run.metrics.final_velocity, 0.8, 2e-3));
}

/// The nonlinear plant's discharge flow Q_d(P) [m³/s] for valve area `area_m2` (eqs. 3.5-3.8 as
/// docs/physics.md writes them), from the SI parameters alone:
/// (1 − k0 P)·min(C_d A_v √(2 P_i/ρ), V_d ω) − k1 P − k2 sgn(P)√|P|.
fn discharge_flow(p: &NonlinearParams, pressure_pa: f64, area_m2: f64) -> f64 {
    let p_dr = p.reference_discharge_pressure_pa;
    let omega_r = p.reference_pump_speed_rpm * std::f64::consts::TAU / 60.0;
    let omega = p.pump_speed_rpm * std::f64::consts::TAU / 60.0;
    let k0 = p.compression_k0_hat / p_dr;
    let k2 = p.turbulent_leakage_k2_hat * p.displacement_m3_per_rad * omega_r / p_dr.sqrt();
    let orifice = p.discharge_coefficient
        * area_m2
        * (2.0 * p.inlet_pressure_pa / p.fluid_density_kg_per_m3).sqrt();
    let ideal = orifice.min(p.displacement_m3_per_rad * omega);
    (1.0 - k0 * pressure_pa) * ideal
        - p.laminar_leakage_m3_per_pa_s * pressure_pa
        - k2 * pressure_pa.signum() * pressure_pa.abs().sqrt()
}

/// Steady velocity [m/s] for a constant area and load: dv/dt = 0 gives η_a P A_A = b v + F,
/// dP/dt = 0 gives Q_d(P) = A_A v; Q_d(P(v)) − A_A v falls monotonically in v, so bisection
/// finds its root.
fn steady_velocity(p: &NonlinearParams, area_m2: f64, force_n: f64) -> f64 {
    let pressure =
        |v: f64| (p.damping_n_s_per_m * v + force_n) / (p.force_efficiency * p.piston_area_m2);
    let excess = |v: f64| discharge_flow(p, pressure(v), area_m2) - p.piston_area_m2 * v;
    let (mut low, mut high) = (-10.0, 10.0);
    for _ in 0..200 {
        let mid = 0.5 * (low + high);
        if excess(mid) > 0.0 {
            low = mid;
        } else {
            high = mid;
        }
    }
    0.5 * (low + high)
}

fn nonlinear_params(run: &Run) -> NonlinearParams {
    run.scenario.plant_config().nonlinear
}

/// F [N] of a nondimensional load F̂ (eq. 5.12: F = F̂ P_dr A_A).
fn load_n(p: &NonlinearParams, load_hat: f64) -> f64 {
    load_hat * p.reference_discharge_pressure_pa * p.piston_area_m2
}

#[test]
fn nonlinear_pi_fast_drives_the_area_into_its_clamp() {
    let run = run("nonlinear-pi-fast");
    let p = nonlinear_params(&run);
    let a_max = p.max_valve_area_m2;
    let area_limit_command = 1.0 / DISSERTATION_VALVE_GAIN;
    // The command goes beyond 1/g (legal: the driver accepts up to 5/3.7), the area stops at
    // A_max exactly and never beyond.
    assert!(run.rows.iter().any(|r| r.command > area_limit_command));
    assert!(run.rows.iter().all(|r| r.command <= 5.0 / 3.7));
    assert!(run.rows.iter().all(|r| r.output.valve_area <= a_max));
    let clamped = run
        .rows
        .iter()
        .filter(|r| r.output.valve_area == a_max)
        .count();
    assert!(clamped >= 10, "area at A_max on {clamped} ticks");
    // Back on the reference under the load: η_a P A_A = b v + F with v = 0.8.
    let last = run.rows.last().unwrap();
    let pressure = (p.damping_n_s_per_m * 0.8 + load_n(&p, 0.75)) / p.piston_area_m2;
    assert!(
        close(last.output.velocity, 0.8, 2e-3),
        "{}",
        last.output.velocity
    );
    assert!(
        close(last.output.pressure, pressure, 2e-3),
        "{}",
        last.output.pressure
    );
}

#[test]
fn nonlinear_flow_cap_binds_at_half_speed() {
    let run = run("nonlinear-flow-cap");
    let p = nonlinear_params(&run);
    // At 1250 rpm, V_d ω = half of A_A v_r: below what the 0.8 reference needs.
    let cap = p.displacement_m3_per_rad * p.pump_speed_rpm * std::f64::consts::TAU / 60.0;
    assert!(cap < 0.8 * p.piston_area_m2);
    // The area is at A_max and the capped flow sets the velocity, unloaded and loaded.
    let unloaded = steady_velocity(&p, p.max_valve_area_m2, 0.0);
    let loaded = steady_velocity(&p, p.max_valve_area_m2, load_n(&p, 0.75));
    let before = before_disturbance(&run);
    assert_eq!(before.output.valve_area, p.max_valve_area_m2);
    assert!(
        close(before.output.velocity, unloaded, 1e-4),
        "{} vs {unloaded}",
        before.output.velocity
    );
    let last = run.rows.last().unwrap();
    assert_eq!(last.output.valve_area, p.max_valve_area_m2);
    assert!(
        close(last.output.velocity, loaded, 1e-4),
        "{} vs {loaded}",
        last.output.velocity
    );
    // The anti-windup holds the command just above 1/g instead of running to the driver's 5 V.
    assert!(last.command < 0.9, "{}", last.command);
}

#[test]
fn nonlinear_load_reversal_pushes_the_piston_back() {
    let run = run("nonlinear-load-reversal");
    let p = nonlinear_params(&run);
    let area = (0.05 * DISSERTATION_VALVE_GAIN).clamp(0.0, 1.0) * p.max_valve_area_m2;
    let unloaded = steady_velocity(&p, area, 0.0);
    let loaded = steady_velocity(&p, area, load_n(&p, 0.75));
    assert!(unloaded > 0.0 && loaded < 0.0, "{unloaded}, {loaded}");
    let before = before_disturbance(&run);
    assert!(
        close(before.output.velocity, unloaded, 1e-3),
        "{} vs {unloaded}",
        before.output.velocity
    );
    let last = run.rows.last().unwrap();
    assert!(
        close(last.output.velocity, loaded, 1e-3),
        "{} vs {loaded}",
        last.output.velocity
    );
    // Q_d = A_A v < 0: the flow through the pump has reversed.
    assert!(discharge_flow(&p, last.output.pressure, last.output.valve_area) < 0.0);
}

#[test]
fn nonlinear_overrunning_load_takes_the_pressure_below_zero() {
    let run = run("nonlinear-overrunning-load");
    let p = nonlinear_params(&run);
    let force = load_n(&p, -0.5);
    // v = 0.8 held: P = (b v + F)/(η_a A_A) < 0, and the area that delivers Q_d(P) = A_A v.
    let pressure = (p.damping_n_s_per_m * 0.8 + force) / (p.force_efficiency * p.piston_area_m2);
    assert!(pressure < 0.0);
    let k0 = p.compression_k0_hat / p.reference_discharge_pressure_pa;
    let omega_r = p.reference_pump_speed_rpm * std::f64::consts::TAU / 60.0;
    let k2 = p.turbulent_leakage_k2_hat * p.displacement_m3_per_rad * omega_r
        / p.reference_discharge_pressure_pa.sqrt();
    let area = (p.piston_area_m2 * 0.8
        + p.laminar_leakage_m3_per_pa_s * pressure
        + k2 * pressure.signum() * pressure.abs().sqrt())
        / ((1.0 - k0 * pressure)
            * p.discharge_coefficient
            * (2.0 * p.inlet_pressure_pa / p.fluid_density_kg_per_m3).sqrt());
    let last = run.rows.last().unwrap();
    assert!(
        close(last.output.velocity, 0.8, 1e-4),
        "{}",
        last.output.velocity
    );
    assert!(
        close(last.output.pressure, pressure, 1e-3),
        "{} vs {pressure}",
        last.output.pressure
    );
    assert!(
        close(last.output.valve_area, area, 1e-3),
        "{} vs {area}",
        last.output.valve_area
    );
}
