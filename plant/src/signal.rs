//! Reference and disturbance test signals (nondimensional amplitudes: v̂ for the reference,
//! F̂ for the disturbance). Every signal is 0 before its `start_s`.

use serde::{Deserialize, Serialize};

use crate::config::{check, PlantConfigError};

/// Test signal, deserialised from a `[reference]` or `[disturbance]` table tagged by `kind`.
///
/// `start_s` may be omitted: the plant then fills in its own default (0 s for the reference,
/// 5 τ for the disturbance, as in §6.5.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Signal {
    /// Identically 0.
    None,
    /// `amplitude` for t ≥ start.
    Step {
        amplitude: f64,
        start_s: Option<f64>,
    },
    /// `slope_per_s · (t − start)` for t ≥ start.
    Ramp {
        slope_per_s: f64,
        start_s: Option<f64>,
    },
    /// `offset + amplitude · sin(2π f (t − start))` for t ≥ start.
    Sine {
        amplitude: f64,
        frequency_hz: f64,
        #[serde(default)]
        offset: f64,
        start_s: Option<f64>,
    },
    /// Linear chirp (the 0.1-30 Hz IMV test signal of §4.4): the instantaneous frequency rises
    /// linearly from `f0_hz` to `f1_hz` over `sweep_s`, then stays at `f1_hz` (phase-continuous).
    Chirp {
        amplitude: f64,
        #[serde(default)]
        offset: f64,
        #[serde(default = "default_chirp_f0_hz")]
        f0_hz: f64,
        #[serde(default = "default_chirp_f1_hz")]
        f1_hz: f64,
        sweep_s: f64,
        start_s: Option<f64>,
    },
}

fn default_chirp_f0_hz() -> f64 {
    0.1
}

fn default_chirp_f1_hz() -> f64 {
    30.0
}

impl Signal {
    /// §6.5.1: reference v̂ = 0.8 from t = 0.
    pub fn default_reference() -> Signal {
        Signal::Step {
            amplitude: 0.8,
            start_s: Some(0.0),
        }
    }

    /// §6.5.1: disturbance F̂ = 0.75 at five time constants (start filled in by the plant).
    pub fn default_disturbance() -> Signal {
        Signal::Step {
            amplitude: 0.75,
            start_s: None,
        }
    }

    /// The same signal with an omitted `start_s` replaced by `default_start_s`.
    pub fn with_default_start(&self, default_start_s: f64) -> Signal {
        let mut signal = self.clone();
        if let Some(start) = signal.start_mut() {
            start.get_or_insert(default_start_s);
        }
        signal
    }

    fn start_mut(&mut self) -> Option<&mut Option<f64>> {
        match self {
            Signal::None => None,
            Signal::Step { start_s, .. }
            | Signal::Ramp { start_s, .. }
            | Signal::Sine { start_s, .. }
            | Signal::Chirp { start_s, .. } => Some(start_s),
        }
    }

    fn declared_start_s(&self) -> Option<f64> {
        match *self {
            Signal::None => None,
            Signal::Step { start_s, .. }
            | Signal::Ramp { start_s, .. }
            | Signal::Sine { start_s, .. }
            | Signal::Chirp { start_s, .. } => start_s,
        }
    }

    /// Time [s] at which the signal switches on (None for `none`): the one instant where it may
    /// jump, so integrators should not step across it.
    pub fn switch_on_s(&self) -> Option<f64> {
        match self {
            Signal::None => None,
            _ => Some(self.declared_start_s().unwrap_or(0.0)),
        }
    }

    /// Value at time `t_s`; an omitted start counts as 0 s (call `with_default_start` first).
    pub fn value_at(&self, t_s: f64) -> f64 {
        let elapsed = t_s - self.declared_start_s().unwrap_or(0.0);
        if elapsed < 0.0 {
            return 0.0;
        }
        match *self {
            Signal::None => 0.0,
            Signal::Step { amplitude, .. } => amplitude,
            Signal::Ramp { slope_per_s, .. } => slope_per_s * elapsed,
            Signal::Sine {
                amplitude,
                frequency_hz,
                offset,
                ..
            } => offset + amplitude * (std::f64::consts::TAU * frequency_hz * elapsed).sin(),
            Signal::Chirp {
                amplitude,
                offset,
                f0_hz,
                f1_hz,
                sweep_s,
                ..
            } => {
                let sweep_rate = (f1_hz - f0_hz) / sweep_s;
                let cycles = if elapsed <= sweep_s {
                    f0_hz * elapsed + 0.5 * sweep_rate * elapsed * elapsed
                } else {
                    0.5 * (f0_hz + f1_hz) * sweep_s + f1_hz * (elapsed - sweep_s)
                };
                offset + amplitude * (std::f64::consts::TAU * cycles).sin()
            }
        }
    }

    /// Rejects non-finite values, negative start times and frequencies, and empty sweeps;
    /// `table` names the scenario table in the error (`reference` / `disturbance`).
    pub fn validate(&self, table: &str) -> Result<(), PlantConfigError> {
        let key = |field: &str| format!("{table}.{field}");
        if let Some(start) = self.declared_start_s() {
            check::non_negative(&key("start_s"), start)?;
        }
        match *self {
            Signal::None => Ok(()),
            Signal::Step { amplitude, .. } => check::finite(&key("amplitude"), amplitude),
            Signal::Ramp { slope_per_s, .. } => check::finite(&key("slope_per_s"), slope_per_s),
            Signal::Sine {
                amplitude,
                frequency_hz,
                offset,
                ..
            } => {
                check::finite(&key("amplitude"), amplitude)?;
                check::finite(&key("offset"), offset)?;
                check::non_negative(&key("frequency_hz"), frequency_hz)
            }
            Signal::Chirp {
                amplitude,
                offset,
                f0_hz,
                f1_hz,
                sweep_s,
                ..
            } => {
                check::finite(&key("amplitude"), amplitude)?;
                check::finite(&key("offset"), offset)?;
                check::non_negative(&key("f0_hz"), f0_hz)?;
                check::non_negative(&key("f1_hz"), f1_hz)?;
                check::positive(&key("sweep_s"), sweep_s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chirp_frequency_is_continuous_after_the_sweep() {
        let chirp = Signal::Chirp {
            amplitude: 1.0,
            offset: 0.0,
            f0_hz: 1.0,
            f1_hz: 3.0,
            sweep_s: 2.0,
            start_s: Some(0.0),
        };
        // Phase at the sweep end is (f0 + f1)/2 · T = 4 cycles: sin(2π·4) = 0, then f1 = 3 Hz.
        let t = 2.0 + 1.0 / 12.0; // a quarter period of 3 Hz past the end
        assert!((chirp.value_at(t) - 1.0).abs() < 1e-9);
    }

    #[test]
    fn omitted_start_takes_the_default() {
        let step = Signal::default_disturbance().with_default_start(0.3125);
        assert_eq!(step.value_at(0.31), 0.0);
        assert_eq!(step.value_at(0.3125), 0.75);
    }
}
