//! Scenario-file configuration of the controller (`[controller]` table, tagged by `kind`).

use serde::{Deserialize, Serialize};

use crate::dissertation;
use crate::error::{finite, ControllerConfigError};
use crate::transfer_function::TransferFunction;

/// One variant per control law; every variant's table rejects unknown keys.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerConfig {
    OpenLoop(OpenLoopConfig),
    P(PConfig),
    Pd(PdConfig),
    Pid(PidConfig),
    Hinf(HinfConfig),
    Tdof(TdofConfig),
    Lti(LtiConfig),
    External(ExternalConfig),
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self::OpenLoop(OpenLoopConfig::default())
    }
}

/// Constant valve command (no feedback).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenLoopConfig {
    #[serde(default = "open_loop_command")]
    pub command: f64,
}

impl Default for OpenLoopConfig {
    fn default() -> Self {
        Self {
            command: open_loop_command(),
        }
    }
}

fn open_loop_command() -> f64 {
    dissertation::OPEN_LOOP_COMMAND
}

/// u = K_p (r - y), Fig. 5.3.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PConfig {
    pub kp: f64,
}

/// u = K_p (r - y) - K_d dy/dt, derivative on the measurement (Fig. 5.4) so that a reference
/// step gives no derivative kick. dy/dt = backward difference, optionally low-pass filtered.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdConfig {
    pub kp: f64,
    pub kd: f64,
    /// Time constant of the derivative filter K_d s/(T_f s + 1), units of tau; none = ideal.
    #[serde(default)]
    pub derivative_filter_tau: Option<f64>,
}

/// u = K_p e + K_i int(e) - K_d dy/dt with conditional-integration anti-windup (§5.4.2.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidConfig {
    pub kp: f64,
    pub ki: f64,
    #[serde(default)]
    pub kd: f64,
    /// As for [`PdConfig::derivative_filter_tau`].
    #[serde(default)]
    pub derivative_filter_tau: Option<f64>,
}

/// H-infinity controller on e = r - y; defaults = eq. 5.37.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HinfConfig {
    #[serde(default = "hinf_num")]
    pub num: Vec<f64>,
    #[serde(default = "hinf_den")]
    pub den: Vec<f64>,
    /// Tustin pre-warp frequency (nondimensional rad per tau); none = plain Tustin.
    #[serde(default)]
    pub prewarp_rad_per_tau: Option<f64>,
}

impl Default for HinfConfig {
    fn default() -> Self {
        Self {
            num: hinf_num(),
            den: hinf_den(),
            prewarp_rad_per_tau: None,
        }
    }
}

fn hinf_num() -> Vec<f64> {
    dissertation::HINF_NUM.to_vec()
}
fn hinf_den() -> Vec<f64> {
    dissertation::HINF_DEN.to_vec()
}

/// Two-degree-of-freedom controller u = K_y (K_r r - y), Fig. 5.12;
/// defaults K_y = eq. 5.39, K_r = eq. 5.41.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TdofConfig {
    #[serde(default = "ky_num")]
    pub ky_num: Vec<f64>,
    #[serde(default = "ky_den")]
    pub ky_den: Vec<f64>,
    #[serde(default = "kr_num")]
    pub kr_num: Vec<f64>,
    #[serde(default = "kr_den")]
    pub kr_den: Vec<f64>,
    #[serde(default)]
    pub prewarp_rad_per_tau: Option<f64>,
}

impl Default for TdofConfig {
    fn default() -> Self {
        Self {
            ky_num: ky_num(),
            ky_den: ky_den(),
            kr_num: kr_num(),
            kr_den: kr_den(),
            prewarp_rad_per_tau: None,
        }
    }
}

fn ky_num() -> Vec<f64> {
    dissertation::TDOF_KY_NUM.to_vec()
}
fn ky_den() -> Vec<f64> {
    dissertation::TDOF_KY_DEN.to_vec()
}
fn kr_num() -> Vec<f64> {
    dissertation::TDOF_KR_NUM.to_vec()
}
fn kr_den() -> Vec<f64> {
    dissertation::TDOF_KR_DEN.to_vec()
}

/// Any proper SISO transfer function num(s)/den(s) acting on e = r - y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LtiConfig {
    pub num: Vec<f64>,
    pub den: Vec<f64>,
    #[serde(default)]
    pub prewarp_rad_per_tau: Option<f64>,
}

/// The law runs in a separate process on the bus; nothing to configure here.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExternalConfig {}

/// Gains of the P/PD/PID family (P and PD are PID with the missing gains zero).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
    /// 0 = ideal derivative (pure backward difference).
    pub filter_tau: f64,
}

/// What a validated configuration asks to be built.
pub(crate) enum Law {
    OpenLoop(f64),
    Pid(PidGains),
    /// `feedback` acts on e = r - y, or on K_r r - y when a `prefilter` is present.
    TransferFunctions {
        feedback: TransferFunction,
        prefilter: Option<TransferFunction>,
        prewarp_rad_per_tau: Option<f64>,
    },
    External,
}

impl ControllerConfig {
    /// Stable lower-case name, equal to the `kind` tag.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::OpenLoop(_) => "open_loop",
            Self::P(_) => "p",
            Self::Pd(_) => "pd",
            Self::Pid(_) => "pid",
            Self::Hinf(_) => "hinf",
            Self::Tdof(_) => "tdof",
            Self::Lti(_) => "lti",
            Self::External(_) => "external",
        }
    }

    /// Checks every key (finite, in range, proper transfer functions); `build` also checks
    /// the keys that depend on the bus step (`prewarp_rad_per_tau`).
    pub fn validate(&self) -> Result<(), ControllerConfigError> {
        self.law().map(|_| ())
    }

    pub(crate) fn law(&self) -> Result<Law, ControllerConfigError> {
        Ok(match self {
            Self::OpenLoop(c) => Law::OpenLoop(finite("command", c.command)?),
            Self::P(c) => Law::Pid(pid_gains(c.kp, 0.0, 0.0, None)?),
            Self::Pd(c) => Law::Pid(pid_gains(c.kp, 0.0, c.kd, c.derivative_filter_tau)?),
            Self::Pid(c) => Law::Pid(pid_gains(c.kp, c.ki, c.kd, c.derivative_filter_tau)?),
            Self::Hinf(c) => error_driven(&c.num, &c.den, c.prewarp_rad_per_tau)?,
            Self::Lti(c) => error_driven(&c.num, &c.den, c.prewarp_rad_per_tau)?,
            Self::Tdof(c) => Law::TransferFunctions {
                feedback: TransferFunction::new(&c.ky_num, &c.ky_den, ["ky_num", "ky_den"])?,
                prefilter: Some(TransferFunction::new(
                    &c.kr_num,
                    &c.kr_den,
                    ["kr_num", "kr_den"],
                )?),
                prewarp_rad_per_tau: prewarp(c.prewarp_rad_per_tau)?,
            },
            Self::External(_) => Law::External,
        })
    }
}

fn pid_gains(
    kp: f64,
    ki: f64,
    kd: f64,
    filter_tau: Option<f64>,
) -> Result<PidGains, ControllerConfigError> {
    let filter_tau = match filter_tau {
        Some(t) if finite("derivative_filter_tau", t)? < 0.0 => {
            return Err(ControllerConfigError::invalid(
                "derivative_filter_tau",
                "must be >= 0",
            ))
        }
        Some(t) => t,
        None => 0.0,
    };
    Ok(PidGains {
        kp: finite("kp", kp)?,
        ki: finite("ki", ki)?,
        kd: finite("kd", kd)?,
        filter_tau,
    })
}

fn error_driven(
    num: &[f64],
    den: &[f64],
    prewarp_rad_per_tau: Option<f64>,
) -> Result<Law, ControllerConfigError> {
    Ok(Law::TransferFunctions {
        feedback: TransferFunction::new(num, den, ["num", "den"])?,
        prefilter: None,
        prewarp_rad_per_tau: prewarp(prewarp_rad_per_tau)?,
    })
}

fn prewarp(w: Option<f64>) -> Result<Option<f64>, ControllerConfigError> {
    match w {
        Some(w) if finite("prewarp_rad_per_tau", w)? <= 0.0 => Err(ControllerConfigError::invalid(
            "prewarp_rad_per_tau",
            "must be > 0",
        )),
        other => Ok(other),
    }
}
