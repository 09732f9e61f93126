//! Orchestrator -> the loop's participants: start, stop and heartbeat.

use iceoryx2::prelude::ZeroCopySend;
use imp_schemas::{Pacing, StopReason, SCHEMA_VERSION};

/// What a [`ControlSample`] means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ControlKind {
    Start = 1,
    Stop = 2,
    /// Sent at least every 100 ms so participants notice a vanished orchestrator.
    Heartbeat = 3,
}

/// One run-control message; fields not used by `kind` are zero.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("imp::ControlSample")]
#[repr(C)]
pub struct ControlSample {
    pub schema_version: u32,
    /// [`ControlKind`] as `u32`.
    pub kind: u32,
    pub steps: u64,
    /// Bus step [s].
    pub dt_s: f64,
    /// Plant time constant [s]; controllers discretise with `dt_s / tau_s`.
    pub tau_s: f64,
    /// CLOCK_MONOTONIC [ns] of tick 0 (realtime); informative in afap.
    pub epoch_ns: u64,
    /// Command range the valve driver accepts: controllers clamp their output to it, the plant
    /// clamps what it receives to it.
    pub command_min: f64,
    pub command_max: f64,
    /// [`Pacing`] as `u32`.
    pub pacing: u32,
    /// Extra command-path delay applied inside the plant [ticks].
    pub transport_delay_ticks: u32,
    /// [`StopReason`] as `u32` (Stop only).
    pub stop_reason: u32,
    pub reserved: u32,
    /// CLOCK_MONOTONIC [ns] when the orchestrator sent this message.
    pub sent_ns: u64,
    /// The anti-windup limits: the commands whose static valve output spans the area range
    /// [0, A_max] ([0, 1/g], beyond which the area saturates) when the scenario asks for
    /// anti-windup, (−∞, ∞) when it does not.
    pub area_limit_command_min: f64,
    pub area_limit_command_max: f64,
}

/// The schedule and loop parameters carried by a Start message.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StartParams {
    pub steps: u64,
    pub dt_s: f64,
    pub tau_s: f64,
    pub epoch_ns: u64,
    /// [`ControlSample::command_min`], [`ControlSample::command_max`].
    pub command_range: (f64, f64),
    /// [`ControlSample::area_limit_command_min`], [`ControlSample::area_limit_command_max`].
    pub area_limit_command_range: (f64, f64),
    pub pacing: Pacing,
    pub transport_delay_ticks: u32,
}

impl StartParams {
    /// Bus step in whole nanoseconds, the unit of the realtime schedule.
    pub fn dt_ns(&self) -> u64 {
        (self.dt_s * 1e9).round() as u64
    }

    /// Scheduled CLOCK_MONOTONIC start of tick `tick` [ns].
    pub fn tick_start_ns(&self, tick: u64) -> u64 {
        self.epoch_ns + tick * self.dt_ns()
    }
}

impl ControlSample {
    fn empty(kind: ControlKind, sent_ns: u64) -> ControlSample {
        ControlSample {
            schema_version: SCHEMA_VERSION,
            kind: kind as u32,
            steps: 0,
            dt_s: 0.0,
            tau_s: 0.0,
            epoch_ns: 0,
            command_min: 0.0,
            command_max: 0.0,
            pacing: 0,
            transport_delay_ticks: 0,
            stop_reason: 0,
            reserved: 0,
            sent_ns,
            area_limit_command_min: 0.0,
            area_limit_command_max: 0.0,
        }
    }

    pub fn start(params: &StartParams, sent_ns: u64) -> ControlSample {
        ControlSample {
            steps: params.steps,
            dt_s: params.dt_s,
            tau_s: params.tau_s,
            epoch_ns: params.epoch_ns,
            command_min: params.command_range.0,
            command_max: params.command_range.1,
            area_limit_command_min: params.area_limit_command_range.0,
            area_limit_command_max: params.area_limit_command_range.1,
            pacing: params.pacing as u32,
            transport_delay_ticks: params.transport_delay_ticks,
            ..ControlSample::empty(ControlKind::Start, sent_ns)
        }
    }

    pub fn stop(reason: StopReason, sent_ns: u64) -> ControlSample {
        ControlSample {
            stop_reason: reason as u32,
            ..ControlSample::empty(ControlKind::Stop, sent_ns)
        }
    }

    pub fn heartbeat(sent_ns: u64) -> ControlSample {
        ControlSample::empty(ControlKind::Heartbeat, sent_ns)
    }

    pub fn kind(&self) -> Option<ControlKind> {
        match self.kind {
            1 => Some(ControlKind::Start),
            2 => Some(ControlKind::Stop),
            3 => Some(ControlKind::Heartbeat),
            _ => None,
        }
    }

    /// The Start parameters, if this is a Start message.
    pub fn start_params(&self) -> Option<StartParams> {
        (self.kind() == Some(ControlKind::Start)).then_some(StartParams {
            steps: self.steps,
            dt_s: self.dt_s,
            tau_s: self.tau_s,
            epoch_ns: self.epoch_ns,
            command_range: (self.command_min, self.command_max),
            area_limit_command_range: (self.area_limit_command_min, self.area_limit_command_max),
            pacing: if self.pacing == Pacing::Realtime as u32 {
                Pacing::Realtime
            } else {
                Pacing::Afap
            },
            transport_delay_ticks: self.transport_delay_ticks,
        })
    }
}
