//! Gain formulas of §5.4.1.2 as code, for the no-valve and fast-valve cases.
//!
//! The loop is eq. 5.19 with the command entering the pressure equation (eq. 5.9) through the
//! gain k = eta_a xi_1 sqrt(P_i) g, where g is the static gain of the valve (eq. 5.27 at s = 0,
//! g = 1 without a valve). The dissertation prints the case P_i = 1, g = 1.

/// Nondimensional plant groups of eqs. 5.9-5.12, named as the plant's `LinearParams` names them
/// (this crate does not depend on the plant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantGroups {
    pub xi_1: f64,
    pub xi_2: f64,
    pub mass_hat: f64,
    pub damping_hat: f64,
    pub force_efficiency: f64,
    pub inlet_pressure_hat: f64,
    /// Static gain from command to nondimensional valve area (1 = no valve).
    pub valve_gain: f64,
}

impl PlantGroups {
    /// Table 5.1 without valve dynamics: xi_1 = xi_2 = 10, m = 0.09, b = 0.2, eta_a = 1, P_i = 1.
    pub fn table_5_1() -> Self {
        Self {
            xi_1: 10.0,
            xi_2: 10.0,
            mass_hat: 0.09,
            damping_hat: 0.2,
            force_efficiency: 1.0,
            inlet_pressure_hat: 1.0,
            valve_gain: 1.0,
        }
    }

    /// k = eta_a xi_1 sqrt(P_i) g: steady velocity force per unit command, times m.
    pub fn command_gain(&self) -> f64 {
        self.force_efficiency * self.xi_1 * self.inlet_pressure_hat.sqrt() * self.valve_gain
    }

    /// Closed loop r -> v with u = K_p (r - v) - K_d dv/dt, eq. 5.19:
    /// returns (numerator k K_p / m, [1, a1, a0]) of num / (s^2 + a1 s + a0).
    pub fn pd_closed_loop(&self, kp: f64, kd: f64) -> (f64, [f64; 3]) {
        let k = self.command_gain();
        let a1 = self.damping_hat / self.mass_hat + k * kd / self.mass_hat + 1.0;
        let a0 = (self.damping_hat + k * kp + self.force_efficiency * self.xi_2) / self.mass_hat;
        (k * kp / self.mass_hat, [1.0, a1, a0])
    }
}

/// Static gain of the valve, eq. 5.27 at s = 0: g = k_v k_s V_r / A_r.
pub fn valve_static_gain(k_v: f64, k_s: f64, v_r: f64, a_r: f64) -> f64 {
    k_v * k_s * v_r / a_r
}

/// K_p giving the steady tracking error `e` (DC gain 1 - e), eqs. 5.20-5.21:
/// K_p = (1 - e)(b + eta_a xi_2) / (e k).
pub fn kp_for_steady_error(e: f64, plant: &PlantGroups) -> f64 {
    (1.0 - e) * (plant.damping_hat + plant.force_efficiency * plant.xi_2)
        / (e * plant.command_gain())
}

/// Smallest K_d for real closed-loop poles, inequality 5.22 solved as an equality
/// (a1 = 2 sqrt(a0)): K_d = (m (2 sqrt(a0) - 1) - b) / k. Returns 0 when the poles are already
/// real without derivative action.
pub fn kd_min_real_poles(kp: f64, plant: &PlantGroups) -> f64 {
    let (_, [_, _, a0]) = plant.pd_closed_loop(kp, 0.0);
    let kd = (plant.mass_hat * (2.0 * a0.sqrt() - 1.0) - plant.damping_hat) / plant.command_gain();
    kd.max(0.0)
}
