//! The linear cross-check of a delay sweep: how much extra loop delay the loop linearised at
//! rest tolerates, from its phase margin. The loop is the one that runs: the controller's
//! discrete realisation and the plant (valve lag included) under zero-order hold at the bus
//! step, with every dead time pulled out as a phase term,
//! L(e^{jωdt}) = −K(z)·P_zoh(z)·e^{−jω(t_d + N·dt)}, t_d the valve dead time, N the transport
//! delay in ticks. Extra delay Δ destabilises the loop once ω_c·Δ reaches the phase margin at
//! a gain crossover ω_c, so the delay margin is the smallest PM/ω_c. Saturation is not in the
//! model, so this is a small-signal answer.

use crate::inprocess::build_loop;
use crate::scenario::Scenario;
use imp_controller::StateSpace;
use imp_plant::LinearModel;
use nalgebra::{Complex, DMatrix, DVector};
use std::f64::consts::PI;

/// Points of the crossover scan, log-spaced from [`SCAN_LOWEST`] up to the Nyquist frequency.
const SCAN_POINTS: usize = 4000;
/// Lowest frequency scanned [1/τ].
const SCAN_LOWEST: f64 = 1e-3;

/// Margins of the linearised sampled loop, in seconds and rad/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopMargins {
    /// Gain crossover that limits the delay margin [rad/s].
    pub crossover_rad_s: f64,
    /// Phase margin there, all loop delays included [deg].
    pub phase_margin_deg: f64,
    /// Extra delay the loop tolerates before it goes unstable [s] (negative: already unstable).
    pub delay_margin_s: f64,
    /// Extra delay after which the phase margin falls below [`MARGIN_FOR_10_PCT_DEG`] [s]:
    /// the textbook second-order estimate of the 10 % overshoot point.
    pub delay_to_10_pct_s: f64,
}

/// Phase margin of a second-order loop that overshoots by 10 % (ζ ≈ 0.59, PM ≈ 100·ζ deg).
pub const MARGIN_FOR_10_PCT_DEG: f64 = 59.0;

/// The margins of `scenario`'s loop; `None` when it has no linear feedback law (open loop,
/// external controller) or its gain never crosses 1 below the Nyquist frequency.
pub fn loop_margins(scenario: &Scenario) -> Option<LoopMargins> {
    let (_, controller) = build_loop(scenario).ok()?;
    let controller = controller.discrete_model()?;
    let config = scenario.plant_config();
    let groups = config.groups();
    let tau_s = groups.time_constant_s;
    let mut valve = config.valve.resolve(tau_s).ok()?;
    let dt_hat = scenario.dt_s() / tau_s;
    let delay_hat =
        (valve.dead_time_s + scenario.transport_delay_ticks() as f64 * scenario.dt_s()) / tau_s;
    valve.dead_time_s = 0.0;
    let (phi, gamma, c, d) = zero_order_hold(&LinearModel::new(&groups, &valve), dt_hat);
    let open_loop = |w: f64| {
        let z = Complex::from_polar(1.0, w * dt_hat);
        let plant = response(&phi, &gamma, &c, d, z);
        -controller_response(controller, z) * plant * Complex::from_polar(1.0, -w * delay_hat)
    };
    let nyquist = PI / dt_hat;
    let frequencies: Vec<f64> = (0..SCAN_POINTS)
        .map(|i| SCAN_LOWEST * (nyquist / SCAN_LOWEST).powf(i as f64 / (SCAN_POINTS - 1) as f64))
        .collect();
    let above_one = |w: f64| open_loop(w).norm() > 1.0;
    frequencies
        .windows(2)
        .filter(|w| above_one(w[0]) != above_one(w[1]))
        .map(|w| {
            let crossover = bisect(|x| open_loop(x).norm() - 1.0, w[0], w[1]);
            let phase_margin = wrap(PI + open_loop(crossover).arg());
            let per_s = crossover / tau_s;
            LoopMargins {
                crossover_rad_s: per_s,
                phase_margin_deg: phase_margin.to_degrees(),
                delay_margin_s: phase_margin / per_s,
                delay_to_10_pct_s: (phase_margin - MARGIN_FOR_10_PCT_DEG.to_radians()) / per_s,
            }
        })
        .min_by(|a, b| a.delay_margin_s.total_cmp(&b.delay_margin_s))
}

/// (Φ, Γ, C, D) of the plant sampled under zero-order hold: exp([[A, B], [0, 0]]·dt).
fn zero_order_hold(
    plant: &LinearModel,
    dt_hat: f64,
) -> (DMatrix<f64>, DVector<f64>, DMatrix<f64>, f64) {
    let n = plant.a.nrows();
    let mut augmented = DMatrix::zeros(n + 1, n + 1);
    augmented.view_mut((0, 0), (n, n)).copy_from(&plant.a);
    augmented.view_mut((0, n), (n, 1)).copy_from(&plant.b);
    let transition = (augmented * dt_hat).exp();
    let c = DMatrix::from_row_slice(1, n, plant.c.as_slice());
    (
        transition.view((0, 0), (n, n)).into_owned(),
        transition.view((0, n), (n, 1)).column(0).into_owned(),
        c,
        plant.d,
    )
}

/// Angle in (−π, π].
fn wrap(angle: f64) -> f64 {
    let wrapped = angle.rem_euclid(2.0 * PI);
    if wrapped > PI {
        wrapped - 2.0 * PI
    } else {
        wrapped
    }
}

/// Root of `f` between `lo` and `hi` (opposite signs), geometric bisection.
fn bisect(f: impl Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let sign_lo = f(lo).signum();
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if f(mid).signum() == sign_lo {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (lo * hi).sqrt()
}

/// c (z I − A)⁻¹ b + d of a discrete system at the complex point `z`.
fn response(
    a: &DMatrix<f64>,
    b: &DVector<f64>,
    c: &DMatrix<f64>,
    d: f64,
    z: Complex<f64>,
) -> Complex<f64> {
    if a.nrows() == 0 {
        return Complex::new(d, 0.0);
    }
    let m = DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| {
        let diagonal = if i == j { z } else { Complex::new(0.0, 0.0) };
        diagonal - Complex::new(a[(i, j)], 0.0)
    });
    let rhs = b.map(|x| Complex::new(x, 0.0));
    let nan = || rhs.map(|_| Complex::new(f64::NAN, 0.0));
    let x = m.lu().solve(&rhs).unwrap_or_else(nan);
    let cx: Complex<f64> = (0..x.len()).map(|i| x[i] * c[(0, i)]).sum();
    cx + d
}

/// Controller from the measured v̂ (input column 1) to the command.
fn controller_response(controller: &StateSpace, z: Complex<f64>) -> Complex<f64> {
    let b_y = controller.b.column(1).into_owned();
    response(&controller.a, &b_y, &controller.c, controller.d[(0, 1)], z)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(text: &str) -> Scenario {
        Scenario::parse(text, "test").unwrap()
    }

    #[test]
    fn delay_margin_is_the_phase_margin_over_the_crossover() {
        let pi = scenario(
            "[valve]\npreset = \"slow\"\n[controller]\nkind = \"pid\"\nkp = 0.12\nki = 0.8\n",
        );
        let m = loop_margins(&pi).unwrap();
        assert!(m.phase_margin_deg > 0.0 && m.crossover_rad_s > 0.0, "{m:?}");
        let expected = m.phase_margin_deg.to_radians() / m.crossover_rad_s;
        assert!((m.delay_margin_s - expected).abs() < 1e-12);
        // Adding the margin as transport delay leaves (almost) none.
        let ticks = (m.delay_margin_s * 1000.0).floor();
        let delayed = scenario(&format!(
            "[valve]\npreset = \"slow\"\n[controller]\nkind = \"pid\"\nkp = 0.12\nki = 0.8\n\
             [bus]\ntransport_delay_ticks = {ticks}\n"
        ));
        let left = loop_margins(&delayed).unwrap().delay_margin_s;
        assert!((0.0..1.5e-3).contains(&left), "{left}");
    }

    #[test]
    fn open_loop_has_no_margins() {
        let open = scenario("[controller]\nkind = \"open_loop\"\ncommand = 0.8\n");
        assert!(loop_margins(&open).is_none());
    }
}
