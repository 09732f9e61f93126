//! Linear state-space models (continuous or discrete) and the operations the controllers need:
//! Tustin discretisation, the two-input [r, y] form, and sampled-loop analysis helpers.

use std::f64::consts::PI;

use nalgebra::{Complex, DMatrix};

/// Whether `a` is a derivative (s-plane) or a one-step map (z-plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Domain {
    Continuous,
    /// Sampled with step `dt_nd` (units of tau).
    Discrete {
        dt_nd: f64,
    },
}

/// dx = A x + B w, u = C x + D w (dx = dx/dt or x_{k+1}). Controller models use the inputs
/// w = [r, y] (reference, measured velocity) and the single output u (valve command).
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    pub domain: Domain,
}

impl StateSpace {
    /// A memoryless SISO gain.
    pub fn gain(k: f64, domain: Domain) -> Self {
        Self {
            a: DMatrix::zeros(0, 0),
            b: DMatrix::zeros(0, 1),
            c: DMatrix::zeros(1, 0),
            d: DMatrix::from_element(1, 1, k),
            domain,
        }
    }

    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }

    /// Eigenvalues of A: s-plane poles for continuous models, z-plane poles for discrete ones.
    pub fn poles(&self) -> Vec<Complex<f64>> {
        if self.n_states() == 0 {
            return Vec::new();
        }
        self.a.complex_eigenvalues().iter().copied().collect()
    }

    /// C (pI - A)^-1 B + D at p = j omega (continuous) or p = exp(j omega dt) (discrete);
    /// `None` if p is a pole.
    pub fn transfer_at(&self, p: Complex<f64>) -> Option<DMatrix<Complex<f64>>> {
        let n = self.n_states();
        let to_complex = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let resolvent = DMatrix::<Complex<f64>>::identity(n, n) * p - to_complex(&self.a);
        let x = resolvent.lu().solve(&to_complex(&self.b))?;
        Some(to_complex(&self.c) * x + to_complex(&self.d))
    }

    /// Tustin (bilinear) map s = c (z - 1)/(z + 1), c = 2/dt, or with pre-warp at omega_w
    /// c = omega_w / tan(omega_w dt / 2) so that the discrete frequency response equals the
    /// continuous one exactly at omega_w (requires 0 < omega_w dt < pi).
    /// Realisation with h = 2/c, N = (I - A h/2)^-1:
    /// Phi = N (I + A h/2), Gamma = h N B, H = C N, J = D + (h/2) C N B.
    /// `None` if A has an eigenvalue at s = c (the map is singular there).
    pub fn tustin(&self, dt_nd: f64, prewarp_rad_per_tau: Option<f64>) -> Option<Self> {
        assert_eq!(
            self.domain,
            Domain::Continuous,
            "tustin needs a continuous model"
        );
        let c = match prewarp_rad_per_tau {
            Some(w) => {
                debug_assert!(w > 0.0 && w * dt_nd < PI);
                w / (w * dt_nd / 2.0).tan()
            }
            None => 2.0 / dt_nd,
        };
        let h = 2.0 / c;
        let n = self.n_states();
        let identity = DMatrix::<f64>::identity(n, n);
        let inverse = (&identity - &self.a * (h / 2.0)).try_inverse()?;
        let c_n = &self.c * &inverse;
        Some(Self {
            a: &inverse * (&identity + &self.a * (h / 2.0)),
            b: &inverse * &self.b * h,
            d: &self.d + &c_n * &self.b * (h / 2.0),
            c: c_n,
            domain: Domain::Discrete { dt_nd },
        })
    }

    /// Fig. 5.12 structure u = K_y (K_r r - y) as one model with inputs [r, y]
    /// (same algebra in either domain; both blocks must share it):
    /// A = [A_r 0; B_y C_r A_y], B = [B_r 0; B_y D_r -B_y], C = [D_y C_r C_y], D = [D_y D_r -D_y].
    pub fn two_degree_of_freedom(prefilter: &Self, feedback: &Self) -> Self {
        assert_eq!(
            prefilter.domain, feedback.domain,
            "blocks must share a domain"
        );
        let (nr, ny) = (prefilter.n_states(), feedback.n_states());
        let mut a = DMatrix::zeros(nr + ny, nr + ny);
        a.view_mut((0, 0), (nr, nr)).copy_from(&prefilter.a);
        a.view_mut((nr, 0), (ny, nr))
            .copy_from(&(&feedback.b * &prefilter.c));
        a.view_mut((nr, nr), (ny, ny)).copy_from(&feedback.a);
        let mut b = DMatrix::zeros(nr + ny, 2);
        b.view_mut((0, 0), (nr, 1)).copy_from(&prefilter.b);
        b.view_mut((nr, 0), (ny, 1))
            .copy_from(&(&feedback.b * &prefilter.d));
        b.view_mut((nr, 1), (ny, 1)).copy_from(&(-&feedback.b));
        let mut c = DMatrix::zeros(1, nr + ny);
        c.view_mut((0, 0), (1, nr))
            .copy_from(&(&feedback.d * &prefilter.c));
        c.view_mut((0, nr), (1, ny)).copy_from(&feedback.c);
        let d = DMatrix::from_row_slice(1, 2, &[(&feedback.d * &prefilter.d)[0], -feedback.d[0]]);
        Self {
            a,
            b,
            c,
            d,
            domain: feedback.domain,
        }
    }

    /// A controller acting on e = r - y, rewritten with inputs [r, y].
    pub fn error_driven(&self) -> Self {
        Self::two_degree_of_freedom(&Self::gain(1.0, self.domain), self)
    }

    /// Keeps state i iff `keep[i]` (used to drop states that are unreachable or unobservable
    /// for particular gains, so that analysis sees no spurious poles).
    pub(crate) fn retain_states(&self, keep: &[bool]) -> Self {
        let keep: Vec<usize> = (0..keep.len()).filter(|&i| keep[i]).collect();
        let keep = keep.as_slice();
        Self {
            a: self.a.select_rows(keep).select_columns(keep),
            b: self.b.select_rows(keep),
            c: self.c.select_columns(keep),
            d: self.d.clone(),
            domain: self.domain,
        }
    }
}
