//! Fixed-step classical Runge-Kutta (RK4) on a stack-allocated state, for right-hand sides that
//! are smooth except where one state coordinate crosses given values (kinks).

/// Where a right-hand side has its kinks: it is smooth on each piece between consecutive
/// `breakpoints` (sorted ascending) of the state coordinate `coordinate`. Piece i holds the
/// states with exactly i breakpoints ≤ x[coordinate].
#[derive(Debug, Clone, Copy)]
pub struct Kinks<'a> {
    pub coordinate: usize,
    pub breakpoints: &'a [f64],
}

impl Kinks<'_> {
    /// The piece a state lies on.
    pub fn piece<const N: usize>(&self, state: &[f64; N]) -> usize {
        let x = state[self.coordinate];
        self.breakpoints.iter().filter(|&&b| b <= x).count()
    }
}

/// Bisection-safeguarded regula falsi iterations per crossing; each halves the bracket at
/// least every other iteration, so 120 reach the resolution of f64 on any step.
const MAX_LOCATE_ITERATIONS: usize = 120;

/// Integrates ẋ = f(t, x, piece) from `t0_s` over `duration_s` with n = ceil(duration/h_max)
/// equal steps (fixed step: deterministic cost and bit-identical runs; no allocation).
///
/// Each step is taken on the piece its start lies on, with that piece's formula at every
/// stage (also at stages beyond the piece), so RK4 always sees a smooth right-hand side. A
/// step that ends on another piece is cut where it crosses the first breakpoint: the crossing
/// is located on the step length (Illinois regula falsi, down to the last representable
/// fraction of the step), the step is retaken up to just past it, and the rest of the step
/// continues on the new piece. Without the cut a kink inside a step costs RK4 two orders.
pub fn rk4<const N: usize>(
    state: &mut [f64; N],
    t0_s: f64,
    duration_s: f64,
    max_step_s: f64,
    kinks: Kinks<'_>,
    derivative: impl Fn(f64, &[f64; N], usize) -> [f64; N],
) {
    if duration_s <= 0.0 {
        return;
    }
    let steps = (duration_s / max_step_s).ceil().max(1.0) as usize;
    let h = duration_s / steps as f64;
    for step in 0..steps {
        let mut t = t0_s + step as f64 * h;
        let mut remaining = h;
        // Every cut moves the state across one breakpoint; more cuts than breakpoints in one
        // step only happen for a trajectory that grazes one, whose rest is taken uncut.
        for _ in 0..=kinks.breakpoints.len() {
            let piece = kinks.piece(state);
            let trial = rk4_step(state, t, remaining, piece, &derivative);
            let reached = kinks.piece(&trial);
            if reached == piece {
                *state = trial;
                remaining = 0.0;
                break;
            }
            let level = if reached > piece {
                kinks.breakpoints[piece]
            } else {
                kinks.breakpoints[piece - 1]
            };
            let fraction = crossing_fraction(
                state,
                &trial,
                t,
                remaining,
                piece,
                level,
                kinks,
                &derivative,
            );
            let cut = fraction * remaining;
            *state = rk4_step(state, t, cut, piece, &derivative);
            t += cut;
            remaining -= cut;
        }
        if remaining > 0.0 {
            let piece = kinks.piece(state);
            *state = rk4_step(state, t, remaining, piece, &derivative);
        }
    }
}

/// The smallest located fraction θ ∈ (0, 1] of the step such that the step of length θ·h on
/// `piece` ends beyond `level` (on another piece). f(θ) = x(θ h) − level changes sign on
/// [0, 1]; the bracket's far end is returned, so the cut always leaves the old piece.
#[allow(clippy::too_many_arguments)]
fn crossing_fraction<const N: usize>(
    start: &[f64; N],
    end: &[f64; N],
    t: f64,
    h: f64,
    piece: usize,
    level: f64,
    kinks: Kinks<'_>,
    derivative: &impl Fn(f64, &[f64; N], usize) -> [f64; N],
) -> f64 {
    let offset = |x: &[f64; N]| x[kinks.coordinate] - level;
    let (mut near, mut far) = (0.0_f64, 1.0_f64);
    let (mut f_near, mut f_far) = (offset(start), offset(end));
    // Which end was replaced last (Illinois: halve the other end's value when one end sticks).
    let mut last_moved_far = None;
    for _ in 0..MAX_LOCATE_ITERATIONS {
        let secant = far - f_far * (far - near) / (f_far - f_near);
        let theta = if secant > near && secant < far {
            secant
        } else {
            0.5 * (near + far)
        };
        if theta <= near || theta >= far {
            break;
        }
        let x = rk4_step(start, t, theta * h, piece, derivative);
        let f = offset(&x);
        if kinks.piece(&x) != piece {
            far = theta;
            f_far = f;
            if last_moved_far == Some(true) {
                f_near *= 0.5;
            }
            last_moved_far = Some(true);
        } else {
            near = theta;
            f_near = f;
            if last_moved_far == Some(false) {
                f_far *= 0.5;
            }
            last_moved_far = Some(false);
        }
    }
    far
}

fn rk4_step<const N: usize>(
    state: &[f64; N],
    t: f64,
    h: f64,
    piece: usize,
    derivative: &impl Fn(f64, &[f64; N], usize) -> [f64; N],
) -> [f64; N] {
    let offset = |x: &[f64; N], k: &[f64; N], scale: f64| -> [f64; N] {
        std::array::from_fn(|i| x[i] + scale * k[i])
    };
    let k1 = derivative(t, state, piece);
    let k2 = derivative(t + 0.5 * h, &offset(state, &k1, 0.5 * h), piece);
    let k3 = derivative(t + 0.5 * h, &offset(state, &k2, 0.5 * h), piece);
    let k4 = derivative(t + h, &offset(state, &k3, h), piece);
    std::array::from_fn(|i| state[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMOOTH: Kinks<'static> = Kinks {
        coordinate: 0,
        breakpoints: &[],
    };

    #[test]
    fn exponential_decay_is_fourth_order_accurate() {
        let mut x = [1.0];
        rk4(&mut x, 0.0, 1.0, 0.01, SMOOTH, |_, x, _| [-x[0]]);
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-10);
    }

    /// ẋ = 1, ẏ = max(x − 0.3, 0) from x = y = 0: y(t) = (t − 0.3)²/2 after t = 0.3, a kink
    /// inside the step [0.25, 0.5]. Cut there, RK4 is exact for these polynomials; uncut, the
    /// clamped right-hand side inside the step costs an error of order h².
    #[test]
    fn a_kink_inside_a_step_is_cut_at_its_crossing() {
        let ramp =
            |_: f64, x: &[f64; 2], piece: usize| [1.0, if piece == 1 { x[0] - 0.3 } else { 0.0 }];
        let kinks = Kinks {
            coordinate: 0,
            breakpoints: &[0.3],
        };
        let mut cut = [0.0, 0.0];
        rk4(&mut cut, 0.0, 1.0, 0.25, kinks, ramp);
        let exact = 0.7f64 * 0.7 / 2.0;
        assert!((cut[1] - exact).abs() < 1e-14, "{}", cut[1] - exact);
        let mut uncut = [0.0, 0.0];
        rk4(&mut uncut, 0.0, 1.0, 0.25, SMOOTH, |_, x, _| {
            [1.0, (x[0] - 0.3).max(0.0)]
        });
        assert!((uncut[1] - exact).abs() > 1e-4, "{}", uncut[1] - exact);
    }

    /// A trajectory leaving a piece and coming back within one integration (x = sin t through
    /// 0.5 and back): both crossings are located, and the result is fourth-order accurate.
    #[test]
    fn a_crossing_out_and_back_is_located_both_ways() {
        // x = sin t, v = cos t; y' = max(x − 0.5, 0).
        let f = |_: f64, s: &[f64; 3], piece: usize| {
            [s[1], -s[0], if piece == 1 { s[0] - 0.5 } else { 0.0 }]
        };
        let kinks = Kinks {
            coordinate: 0,
            breakpoints: &[0.5],
        };
        let (t_in, t_out) = (
            std::f64::consts::FRAC_PI_6,
            5.0 * std::f64::consts::FRAC_PI_6,
        );
        // ∫ (sin t − 0.5) dt over [π/6, 5π/6] = 2 cos(π/6) − 0.5 (5π/6 − π/6).
        let exact = 2.0 * t_in.cos() - 0.5 * (t_out - t_in);
        let error = |h: f64| {
            let mut s = [0.0, 1.0, 0.0];
            rk4(&mut s, 0.0, 3.0, h, kinks, f);
            (s[2] - exact).abs()
        };
        let (coarse, fine) = (error(0.05), error(0.025));
        assert!(coarse < 2e-7, "{coarse:e}");
        assert!(coarse / fine > 12.0, "order: {coarse:e} / {fine:e}");
    }
}
