//! docs/controllers.md "Exact evaluation order" against the code: the page's two blocks are
//! reproduced here verbatim (a changed page fails the text check), and an independent f64
//! implementation of exactly those steps must give `build`'s commands bit for bit (a changed
//! evaluation in the code fails the bit check).

mod common;

use common::parse;
use imp_controller::{build, CommandLimits, Controller, Measurement, StateSpace};

const TICK_BLOCK: &str = "\
if this is the first tick and the kind keeps a y_prev state: x[y_prev] = y
h    = H[0]*x[0], then h = H[j]*x[j] + h for j = 1 .. n-1   (h = 0.0 when n = 0)
u    = h + (J[0]*r + J[1]*y)
s[i] = Phi[i][0]*x[0], then s[i] = Phi[i][j]*x[j] + s[i] for j = 1 .. n-1
n[i] = s[i] + (Gam[i][0]*r + Gam[i][1]*y)
if the kind has an integrator state i:
    push = H[i]*(n[i] - x[i])
    if (u > aw_hi and push > 0) or (u < aw_lo and push < 0): n[i] = x[i]
x    = n
command = min(max(u, lo), hi)
";

const PID_BLOCK: &str = "\
a   = T_f / (T_f + dt_nd)
c   = 1 / (T_f + dt_nd)
Phi = [[1, 0, 0], [0, 0, 0], [0, -c, a]]
Gam = [[Ki*dt_nd, -(Ki*dt_nd)], [0, 1], [0, c]]
H   = [1, Kd*c, -(Kd*a)]
J   = [Kp, (-Kp) - Kd*c]
keep I iff Ki != 0; keep y_prev iff Kd != 0; keep d_prev iff Kd != 0 and T_f > 0
the integrator state is I
";

/// The dissertation valve: driver range [0, 5/3.7], area limit [0, 1/g].
const LIMITS: CommandLimits = CommandLimits {
    range: (0.0, 5.0 / 3.7),
    area_limit: (0.0, 0.8133),
};

/// The ```text blocks of the "Exact evaluation order" section, in order.
fn documented_blocks() -> Vec<String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/controllers.md");
    let doc = std::fs::read_to_string(path).unwrap();
    let section = doc
        .split("### Exact evaluation order")
        .nth(1)
        .expect("section present");
    let section = section.split("\n## ").next().unwrap();
    section
        .split("```text\n")
        .skip(1)
        .map(|block| block.split("```").next().unwrap().to_string())
        .collect()
}

#[test]
fn the_page_states_the_blocks_this_test_implements() {
    let blocks = documented_blocks();
    assert_eq!(blocks.len(), 2);
    assert_eq!(blocks[0], TICK_BLOCK);
    assert_eq!(blocks[1], PID_BLOCK);
}

/// The block of the page, written out: plain rows of f64, no nalgebra.
struct Block {
    phi: Vec<Vec<f64>>,
    gam: Vec<[f64; 2]>,
    h: Vec<f64>,
    j: [f64; 2],
    y_prev: Option<usize>,
    integrator: Option<usize>,
    x: Vec<f64>,
    first: bool,
}

impl Block {
    /// PID_BLOCK, line by line.
    fn pid(kp: f64, ki: f64, kd: f64, t_f: f64, dt_nd: f64) -> Block {
        let a = t_f / (t_f + dt_nd);
        let c = 1.0 / (t_f + dt_nd);
        let phi = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, -c, a]];
        let gam = [[ki * dt_nd, -(ki * dt_nd)], [0.0, 1.0], [0.0, c]];
        let h = [1.0, kd * c, -(kd * a)];
        let keep = [ki != 0.0, kd != 0.0, kd != 0.0 && t_f > 0.0];
        let kept: Vec<usize> = (0..3).filter(|&i| keep[i]).collect();
        let index_of = |state: usize| kept.iter().position(|&i| i == state);
        Block {
            phi: kept
                .iter()
                .map(|&i| kept.iter().map(|&j| phi[i][j]).collect())
                .collect(),
            gam: kept.iter().map(|&i| gam[i]).collect(),
            h: kept.iter().map(|&i| h[i]).collect(),
            j: [kp, (-kp) - kd * c],
            y_prev: index_of(1),
            integrator: index_of(0),
            x: vec![0.0; kept.len()],
            first: true,
        }
    }

    /// The same block with the matrices the code realised (the Tustin kinds).
    fn from_model(model: &StateSpace, integrator: Option<usize>) -> Block {
        let n = model.n_states();
        Block {
            phi: (0..n)
                .map(|i| (0..n).map(|j| model.a[(i, j)]).collect())
                .collect(),
            gam: (0..n).map(|i| [model.b[(i, 0)], model.b[(i, 1)]]).collect(),
            h: (0..n).map(|j| model.c[(0, j)]).collect(),
            j: [model.d[(0, 0)], model.d[(0, 1)]],
            y_prev: None,
            integrator,
            x: vec![0.0; n],
            first: true,
        }
    }

    /// TICK_BLOCK, line by line.
    fn step(&mut self, r: f64, y: f64, limits: CommandLimits) -> f64 {
        let (lo, hi) = limits.range;
        let (aw_lo, aw_hi) = (lo.max(limits.area_limit.0), hi.min(limits.area_limit.1));
        if self.first {
            if let Some(i) = self.y_prev {
                self.x[i] = y;
            }
            self.first = false;
        }
        let x = &self.x;
        // Σ_j a_j x_j from j = 0 up, each term added to the sum so far (a + b = b + a exactly).
        let dot = |a: &[f64]| {
            let mut terms = a.iter().zip(x).map(|(a, x)| a * x);
            let first = terms.next().unwrap_or(0.0);
            terms.fold(first, |sum, term| term + sum)
        };
        let u = dot(&self.h) + (self.j[0] * r + self.j[1] * y);
        let mut next: Vec<f64> = self
            .phi
            .iter()
            .zip(&self.gam)
            .map(|(row, gam)| dot(row) + (gam[0] * r + gam[1] * y))
            .collect();
        if let Some(i) = self.integrator {
            let push = self.h[i] * (next[i] - x[i]);
            if (u > aw_hi && push > 0.0) || (u < aw_lo && push < 0.0) {
                next[i] = x[i];
            }
        }
        self.x = next;
        u.max(lo).min(hi)
    }
}

/// A reference that steps between values far apart and a first-order "plant" whose output
/// lags the command, so the command goes beyond the area limit (anti-windup acts) and down to
/// the lower end of the range.
fn compare(name: &str, ours: &mut dyn Controller, theirs: &mut Block) {
    let mut y = 0.0;
    let (mut above, mut below) = (0, 0);
    for tick in 0..4000u64 {
        let r = [0.8, 0.3, 3.0, -2.0, 0.55][(tick / 400) as usize % 5] + 1e-3 * (tick as f64).sin();
        let measurement = Measurement {
            tick,
            reference: r,
            velocity: y,
        };
        let expected = theirs.step(r, y, LIMITS);
        let command = ours.step(&measurement);
        assert_eq!(
            command.to_bits(),
            expected.to_bits(),
            "{name}, tick {tick}: {command} vs documented {expected}"
        );
        above += usize::from(command > LIMITS.area_limit.1);
        below += usize::from(command == LIMITS.range.0);
        y += 0.02 * (1.1 * command - y);
    }
    assert!(
        above > 0 && below > 0,
        "{name}: beyond the area limit {above} times, at the lower limit {below} times"
    );
}

#[test]
fn the_p_pd_pid_family_evaluates_as_documented() {
    let dt_nd = 0.001 / 0.0625;
    for (kp, ki, kd, t_f) in [
        (2.0, 0.0, 0.0, 0.0),
        (0.12, 0.8, 0.0, 0.0),
        (0.4, 1.2, 0.0, 0.0),
        (3.0, 0.0, 0.05, 0.0),
        (3.0, 0.0, 0.05, 0.02),
        (1.5, 2.0, 0.03, 0.01),
    ] {
        let toml = format!(
            "kind = 'pid'\nkp = {kp:?}\nki = {ki:?}\nkd = {kd:?}\nderivative_filter_tau = {t_f:?}"
        );
        let mut ours = build(&parse(&toml), dt_nd, LIMITS).unwrap();
        let mut theirs = Block::pid(kp, ki, kd, t_f, dt_nd);
        compare(&toml, ours.as_mut(), &mut theirs);
    }
}

#[test]
fn the_transfer_function_kinds_evaluate_as_documented() {
    let dt_nd = 0.000125 / 0.0625;
    for (toml, integrator) in [
        ("kind = 'hinf'", None),
        ("kind = 'lti'\nnum = [0.5, 2.0]\nden = [1.0, 0.0]", Some(0)),
        (
            "kind = 'lti'\nnum = [1.0, 3.0]\nden = [1.0, 4.0, 2.0]",
            None,
        ),
    ] {
        let mut ours = build(&parse(toml), dt_nd, LIMITS).unwrap();
        let mut theirs = Block::from_model(ours.discrete_model().unwrap(), integrator);
        compare(toml, ours.as_mut(), &mut theirs);
    }
    // TDOF: the six pre-filter states (K_r of eq. 5.41) come first, then K_y's integrator.
    let mut ours = build(&parse("kind = 'tdof'"), dt_nd, LIMITS).unwrap();
    let mut theirs = Block::from_model(ours.discrete_model().unwrap(), Some(6));
    compare("tdof", ours.as_mut(), &mut theirs);
}
