//! P/PD/PID: derivative on the measurement and anti-windup.

mod common;

use approx::assert_relative_eq;
use common::{built, parse, same_limits, sample, UNSATURATED};
use imp_controller::{continuous_model, CommandLimits};

const PD: &str = "kind = 'pd'\nkp = 100.76\nkd = 11.0";

#[test]
fn reference_step_gives_no_derivative_kick() {
    let dt = 1e-4;
    let mut pd = built(PD, dt, UNSATURATED);
    for tick in 0..5 {
        assert_eq!(pd.step(&sample(tick, 0.0, 0.0)), 0.0);
    }
    // Derivative on the error would add K_d / dt = 1.1e5 here.
    assert_relative_eq!(pd.step(&sample(5, 1.0, 0.0)), 100.76, epsilon = 1e-9);
    assert_relative_eq!(pd.step(&sample(6, 1.0, 0.0)), 100.76, epsilon = 1e-9);
}

#[test]
fn measurement_step_is_differentiated_by_backward_difference() {
    let dt = 1e-3;
    let mut pd = built(PD, dt, UNSATURATED);
    // The first sample primes y_{k-1}, so a nonzero initial velocity gives no kick either.
    assert_relative_eq!(pd.step(&sample(0, 0.5, 0.5)), 0.0, epsilon = 1e-12);
    let u = pd.step(&sample(1, 0.5, 0.51));
    assert_relative_eq!(u, -100.76 * 0.01 - 11.0 * 0.01 / dt, epsilon = 1e-9);
}

#[test]
fn filtered_derivative_decays_with_its_time_constant() {
    // d_k = a d_{k-1} + (y_k - y_{k-1})/(T_f + dt), a = T_f/(T_f + dt): after a unit
    // measurement step at k = 1, d_k = a^(k-1)/(T_f + dt).
    let (dt, tf) = (0.01, 0.1);
    let mut pd = built(
        "kind = 'pd'\nkp = 0.0\nkd = 1.0\nderivative_filter_tau = 0.1",
        dt,
        UNSATURATED,
    );
    pd.step(&sample(0, 0.0, 0.0));
    let a = tf / (tf + dt);
    for k in 1..20 {
        let u = pd.step(&sample(k, 0.0, 1.0));
        assert_relative_eq!(u, -a.powi(k as i32 - 1) / (tf + dt), epsilon = 1e-12);
    }
}

#[test]
fn p_has_no_states_and_pd_reports_its_ideal_derivative() {
    let p = built("kind = 'p'\nkp = 2.0", 0.01, UNSATURATED);
    assert_eq!(p.discrete_model().unwrap().n_states(), 0);
    let model = continuous_model(&parse(PD)).unwrap().unwrap();
    assert!(!model.is_proper());
    assert_eq!(model.measurement_derivative_gain, 11.0);
    assert_eq!(model.state_space.d.as_slice(), &[100.76, -100.76]);
}

/// Time, after the reference drops, until the command the plant receives leaves the upper
/// limit. Plant: exact ZOH of the lag y' = -y + u, with u clamped to [0, 1] by the plant.
/// Reference 2 (unreachable: y <= 1) for 10 tau, then 0.5.
fn recovery_time(controller_limits: CommandLimits) -> f64 {
    let dt = 0.01;
    let pi = "kind = 'pid'\nkp = 0.12\nki = 0.8";
    let mut controller = built(pi, dt, controller_limits);
    let decay = (-dt).exp();
    let mut y = 0.0;
    let drop_tick = (10.0 / dt) as u64;
    for tick in 0..(60.0 / dt) as u64 {
        let r = if tick < drop_tick { 2.0 } else { 0.5 };
        let u = controller.step(&sample(tick, r, y)).clamp(0.0, 1.0);
        if tick >= drop_tick && u < 1.0 {
            return (tick - drop_tick) as f64 * dt;
        }
        y = decay * y + (1.0 - decay) * u;
    }
    f64::INFINITY
}

#[test]
fn conditional_integration_prevents_windup() {
    // Without anti-windup: y <= 1, so over 10 tau the integrator gathers >= K_i * 1 * 10 = 8;
    // after the drop e >= -0.5 so it unwinds at <= 0.4 per tau, and u = K_p e + I >= I - 0.06
    // stays >= 1 for at least (8 - 1.06)/0.4 = 17.3 tau.
    let unprotected = recovery_time(UNSATURATED);
    assert!(unprotected >= 17.3, "{unprotected}");
    // With it: I froze when K_p e + I crossed 1, so after the drop u <= 1 - 1.5 K_p + O(dt):
    // the command leaves saturation on the first tick.
    let protected = recovery_time(same_limits((0.0, 1.0)));
    assert!(protected <= 0.01, "{protected}");
}

#[test]
fn output_reaches_the_driver_range_while_the_integrator_stops_at_the_area_limit() {
    // The dissertation valve: driver range [0, 5/3.7], area limit [0, 1/g], g = 1.2295.
    let limits = CommandLimits {
        range: (0.0, 5.0 / 3.7),
        area_limit: (0.0, 1.0 / 1.2295),
    };
    let (kp, ki, dt) = (0.4, 1.2, 0.016);
    let mut pi = built(&format!("kind = 'pid'\nkp = {kp}\nki = {ki}"), dt, limits);
    // e = 3 held: u_0 = K_p e = 1.2 lies between 1/g and 5/3.7, so it passes unclamped and the
    // integrator is frozen from tick 0 on (u is beyond the area limit, the update pushes out).
    for tick in 0..50 {
        let u = pi.step(&sample(tick, 3.0, 0.0));
        assert_eq!(u, kp * 3.0, "tick {tick}");
    }
    // e = 4: K_p e = 1.6 is beyond the driver range and is clamped to it.
    assert_eq!(pi.step(&sample(50, 4.0, 0.0)), 5.0 / 3.7);
    // Back inside the area limit (e = 1: u = 0.4 + I with I still 0), integration resumes.
    assert_eq!(pi.step(&sample(51, 1.0, 0.0)), kp * 1.0);
    let resumed = pi.step(&sample(52, 1.0, 0.0));
    assert!((resumed - (kp + ki * dt)).abs() < 1e-15, "{resumed}");
}
