//! Fixed-step classical Runge-Kutta (RK4) on a stack-allocated state.

/// Integrates ẋ = f(t, x) from `t0_s` over `duration_s` with n = ceil(duration/h_max) equal steps
/// (fixed step: deterministic cost and bit-identical runs; no allocation).
pub fn rk4<const N: usize>(
    state: &mut [f64; N],
    t0_s: f64,
    duration_s: f64,
    max_step_s: f64,
    derivative: impl Fn(f64, &[f64; N]) -> [f64; N],
) {
    if duration_s <= 0.0 {
        return;
    }
    let steps = (duration_s / max_step_s).ceil().max(1.0) as usize;
    let h = duration_s / steps as f64;
    let offset = |x: &[f64; N], k: &[f64; N], scale: f64| -> [f64; N] {
        std::array::from_fn(|i| x[i] + scale * k[i])
    };
    for step in 0..steps {
        let t = t0_s + step as f64 * h;
        let k1 = derivative(t, state);
        let k2 = derivative(t + 0.5 * h, &offset(state, &k1, 0.5 * h));
        let k3 = derivative(t + 0.5 * h, &offset(state, &k2, 0.5 * h));
        let k4 = derivative(t + h, &offset(state, &k3, h));
        for i in 0..N {
            state[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exponential_decay_is_fourth_order_accurate() {
        let mut x = [1.0];
        rk4(&mut x, 0.0, 1.0, 0.01, |_, x| [-x[0]]);
        assert!((x[0] - (-1.0f64).exp()).abs() < 1e-10);
    }
}
