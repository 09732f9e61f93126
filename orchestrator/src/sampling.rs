//! Is the bus step fine enough for the controller? Checked before every run.
//!
//! Two linear checks on the loop linearised at rest (plant [`imp_plant::LinearModel`], valve dead
//! time as a first-order Padé, no saturation), both in the plant's nondimensional time t̂ = t/τ:
//! 1. the *sampled* loop — plant discretised exactly under zero-order hold, controller as it
//!    actually runs (its discrete realisation) — must have spectral radius < 1;
//! 2. the fastest pole p of the *continuous* closed loop must satisfy |p|·dt̂ ≤
//!    [`POLE_STEP_BOUND`]: beyond it the sampled response departs visibly from the
//!    continuous design even while it is stable (docs/validation.md shows the rate study that
//!    sets this bound).

use imp_controller::{continuous_model, Controller, ControllerConfig};
use imp_plant::LinearModel;
use nalgebra::DMatrix;

/// Largest |p|·dt̂ accepted without a warning (see module docs and docs/validation.md).
pub const POLE_STEP_BOUND: f64 = 0.5;

#[derive(Debug, Clone, serde::Serialize, Default)]
pub struct SamplingReport {
    /// |p| of the fastest continuous closed-loop pole [1/τ].
    pub fastest_pole_per_tau: Option<f64>,
    /// Largest real part of the continuous closed-loop poles [1/τ] (≥ 0: the continuous design
    /// itself is unstable on this plant, whatever the bus rate).
    pub continuous_max_real_part_per_tau: Option<f64>,
    /// |p|·dt̂ for that pole.
    pub pole_step_product: Option<f64>,
    /// Spectral radius of the sampled closed loop (< 1 is stable).
    pub sampled_spectral_radius: Option<f64>,
    pub warnings: Vec<String>,
}

/// Checks `controller` (built for bus step `dt_s`) against `plant`.
pub fn check_sampling(
    plant: &LinearModel,
    config: &ControllerConfig,
    controller: &dyn Controller,
    dt_s: f64,
) -> SamplingReport {
    let tau = plant.time_constant_s;
    let dt_nd = dt_s / tau;
    let mut report = SamplingReport::default();
    // When the continuous design itself is unstable, no bus rate helps: the other warnings
    // then state their figures without advising a faster bus.
    let mut continuous_unstable = false;
    if let Ok(Some(model)) = continuous_model(config) {
        let a_cl = continuous_closed_loop(plant, &model);
        let fastest = spectral_radius(&a_cl);
        let max_real = max_real_part(&a_cl);
        report.fastest_pole_per_tau = Some(fastest);
        report.continuous_max_real_part_per_tau = Some(max_real);
        continuous_unstable = max_real >= 0.0;
        if continuous_unstable {
            report.warnings.push(format!(
                "the CONTINUOUS closed loop is unstable on this plant (a pole at Re p = {max_real:.3}/τ, linearised, \
                 valve dead time as Padé): no bus rate will make this loop settle"
            ));
        }
        report.pole_step_product = Some(fastest * dt_nd);
        if fastest * dt_nd > POLE_STEP_BOUND && !continuous_unstable {
            report.warnings.push(format!(
                "bus step {dt_s:e} s is coarse for this controller: the continuous closed loop's fastest pole is \
                 {fastest:.1}/τ ({:.0} rad/s), so |p|·dt = {:.3} > {POLE_STEP_BOUND}; a bus rate of at least {:.0} Hz keeps it within the bound",
                fastest / tau,
                fastest * dt_nd,
                fastest / (POLE_STEP_BOUND * tau),
            ));
        }
    }
    if let Some(discrete) = controller.discrete_model() {
        let radius = spectral_radius(&sampled_closed_loop(plant, discrete, dt_nd));
        report.sampled_spectral_radius = Some(radius);
        if radius >= 1.0 {
            let remedy = match continuous_unstable {
                true => "the continuous loop is unstable too, so a faster bus cannot fix it: change the controller",
                false => "raise bus.rate_hz",
            };
            report.warnings.push(format!(
                "the sampled closed loop is UNSTABLE at bus step {dt_s:e} s: spectral radius {radius:.4} ≥ 1 \
                 (linearised loop, valve dead time as Padé); {remedy}"
            ));
        }
    }
    report
}

fn max_real_part(a: &DMatrix<f64>) -> f64 {
    a.complex_eigenvalues()
        .iter()
        .map(|p| p.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    if a.nrows() == 0 {
        return 0.0;
    }
    a.complex_eigenvalues()
        .iter()
        .map(|p| p.norm())
        .fold(0.0, f64::max)
}

/// Closed loop with r = 0: ẋ = A x + B u, ż = A_c z + B_c,y y, y = C x,
/// u = C_c z + D_c,y y − K_d ẏ, where ẏ = C A x + C B u (the ideal derivative of PD/PID).
fn continuous_closed_loop(
    plant: &LinearModel,
    model: &imp_controller::ContinuousModel,
) -> DMatrix<f64> {
    let (a, b, c) = (&plant.a, &plant.b, &plant.c);
    let ss = &model.state_space;
    let kd = model.measurement_derivative_gain;
    let cb = (c * b)[(0, 0)];
    let g = 1.0 / (1.0 + kd * cb);
    let d_y = ss.d[(0, 1)];
    // u = g·(K_x x + C_c z)
    let k_x = (c * d_y - (c * a) * kd) * g;
    let k_z = &ss.c * g;
    let b_y = ss.b.column(1);
    let (n, m) = (a.nrows(), ss.a.nrows());
    let mut a_cl = DMatrix::zeros(n + m, n + m);
    a_cl.view_mut((0, 0), (n, n)).copy_from(&(a + b * &k_x));
    a_cl.view_mut((0, n), (n, m)).copy_from(&(b * &k_z));
    a_cl.view_mut((n, 0), (m, n)).copy_from(&(b_y * c));
    a_cl.view_mut((n, n), (m, m)).copy_from(&ss.a);
    a_cl
}

/// Sampled loop with r = 0: plant under zero-order hold (exact), controller
/// z⁺ = Φ_c z + Γ_c,y y, u = H_c z + J_c,y y.
fn sampled_closed_loop(
    plant: &LinearModel,
    controller: &imp_controller::StateSpace,
    dt_nd: f64,
) -> DMatrix<f64> {
    let n = plant.a.nrows();
    // exp([[A, B], [0, 0]]·dt) = [[Φ, Γ], [0, 1]]
    let mut augmented = DMatrix::zeros(n + 1, n + 1);
    augmented.view_mut((0, 0), (n, n)).copy_from(&plant.a);
    augmented.view_mut((0, n), (n, 1)).copy_from(&plant.b);
    let transition = (augmented * dt_nd).exp();
    let phi = transition.view((0, 0), (n, n)).into_owned();
    let gamma = transition.view((0, n), (n, 1)).into_owned();
    let c = &plant.c;
    let m = controller.a.nrows();
    let j_y = controller.d[(0, 1)];
    let gamma_y = controller.b.column(1);
    let mut a_cl = DMatrix::zeros(n + m, n + m);
    a_cl.view_mut((0, 0), (n, n))
        .copy_from(&(&phi + &gamma * c * j_y));
    a_cl.view_mut((0, n), (n, m))
        .copy_from(&(&gamma * &controller.c));
    a_cl.view_mut((n, 0), (m, n)).copy_from(&(gamma_y * c));
    a_cl.view_mut((n, n), (m, m)).copy_from(&controller.a);
    a_cl
}

#[cfg(test)]
mod tests {
    use super::*;
    use imp_plant::{Plant, PlantConfig};

    /// Table 5.1 linear plant without valve dynamics (the default plant configuration).
    fn no_valve_plant() -> Plant {
        Plant::new(&PlantConfig::default(), 1e-3).unwrap()
    }

    fn controller(toml_text: &str) -> ControllerConfig {
        toml::from_str(toml_text).unwrap()
    }

    fn report_for(config: &ControllerConfig, dt_s: f64) -> SamplingReport {
        let plant = no_valve_plant();
        let tau = plant.time_constant_s();
        // The sampling check reads the unsaturated discrete model: no anti-windup needed.
        let limits = imp_controller::CommandLimits {
            range: plant.command_range(),
            area_limit: (f64::NEG_INFINITY, f64::INFINITY),
        };
        let controller = imp_controller::build(config, dt_s / tau, limits).unwrap();
        check_sampling(&plant.linear_model(), config, controller.as_ref(), dt_s)
    }

    #[test]
    fn pd_closed_loop_pole_matches_the_characteristic_polynomial_of_eq_5_19() {
        // Eq. 5.19 with Table 5.1, η_a = 1, K_p = 100.76, K_d = 11:
        // s² + (b̂/m̂ + ξ1 K_d/m̂ + 1) s + (b̂ + ξ1 K_p + ξ2)/m̂; its larger root by the quadratic formula.
        let (m, b, xi1, xi2, kp, kd): (f64, f64, f64, f64, f64, f64) =
            (0.09, 0.2, 10.0, 10.0, 100.76, 11.0);
        let a1 = b / m + xi1 * kd / m + 1.0;
        let a2 = (b + xi1 * kp + xi2) / m;
        let fastest = (a1 + (a1 * a1 - 4.0 * a2).sqrt()) / 2.0;
        let config = controller(&format!("kind = 'pd'\nkp = {kp}\nkd = {kd}"));
        let report = report_for(&config, 1e-6);
        assert!((report.fastest_pole_per_tau.unwrap() - fastest).abs() < 1e-6 * fastest);
    }

    #[test]
    fn pd_at_one_kilohertz_is_flagged_unstable_and_fine_at_a_megahertz() {
        let config = controller("kind = 'pd'\nkp = 100.76\nkd = 11.0");
        let coarse = report_for(&config, 1e-3);
        assert!(coarse.sampled_spectral_radius.unwrap() > 1.0);
        assert!(coarse.warnings.iter().any(|w| w.contains("UNSTABLE")));
        let fine = report_for(&config, 1e-6);
        assert!(fine.sampled_spectral_radius.unwrap() < 1.0);
        assert!(fine.warnings.is_empty(), "{:?}", fine.warnings);
    }

    #[test]
    fn a_continuously_unstable_loop_is_never_told_to_raise_the_bus_rate() {
        let scenario = crate::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../scenarios/fast-valve-pd.toml"
        )))
        .unwrap();
        let report = crate::inprocess::sampling_report(&scenario).unwrap();
        assert!(report.continuous_max_real_part_per_tau.unwrap() >= 0.0);
        assert!(report.sampled_spectral_radius.unwrap() >= 1.0);
        assert!(
            report.warnings[0].contains("no bus rate will make this loop settle"),
            "{:?}",
            report.warnings
        );
        for warning in &report.warnings {
            assert!(!warning.contains("raise bus.rate_hz"), "{warning}");
            assert!(!warning.contains("a bus rate of at least"), "{warning}");
        }
    }

    #[test]
    fn slow_pi_on_the_bare_plant_is_quiet_at_one_kilohertz() {
        let config = controller("kind = 'pid'\nkp = 0.12\nki = 0.8\nkd = 0.0");
        let report = report_for(&config, 1e-3);
        assert!(report.sampled_spectral_radius.unwrap() < 1.0);
        assert!(report.warnings.is_empty(), "{:?}", report.warnings);
    }
}
