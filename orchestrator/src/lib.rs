//! Runs IMP velocity-loop scenarios: in one process ([`inprocess`]) or with plant and controller
//! as separate processes over iceoryx2. The only crate that knows plant, controller and bus.

pub mod bench;
pub mod bus;
pub mod cli;
pub mod figure_commands;
pub mod inprocess;
pub mod latency_csv;
pub mod metrics;
pub mod plot;
pub mod progress;
pub mod rate_study;
pub mod record;
pub mod replay_command;
pub mod sampling;
pub mod scenario;
pub mod summary;
pub mod sweep;
pub mod trace;
