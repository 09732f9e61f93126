//! Command-line flags shared by every participant binary (feature `cli`).

use core::time::Duration;

use crate::wait::{WaitSettings, WaitStrategy, DEFAULT_SPIN_MARGIN_US};
use crate::{BusError, JoinOptions, RunId};

/// A wait strategy or `None` for "auto". An alias, so clap does not treat the flag as optional.
type WaitChoice = Option<WaitStrategy>;

#[derive(clap::Args, Debug, Clone)]
pub struct ParticipantArgs {
    /// Run to join; its services live under imp/<run-id>/.
    #[arg(long)]
    pub run_id: String,
    /// Wait strategy: auto (sleep-spin in realtime, spin-yield in afap), spin, spin-yield,
    /// sleep-spin or event.
    #[arg(long, default_value = "auto", value_parser = parse_wait)]
    pub wait: WaitChoice,
    /// How long before a known deadline a sleeping strategy wakes up to spin [µs].
    #[arg(long, default_value_t = DEFAULT_SPIN_MARGIN_US)]
    pub spin_margin_us: u64,
    /// How long to wait for the run to appear and admit us [s].
    #[arg(long, default_value_t = 10.0)]
    pub join_timeout_s: f64,
    /// Name shown in the orchestrator's log [default: the binary's role].
    #[arg(long)]
    pub name: Option<String>,
}

fn parse_wait(text: &str) -> Result<WaitChoice, String> {
    match text {
        "auto" => Ok(None),
        other => other.parse().map(Some),
    }
}

impl ParticipantArgs {
    pub fn join_options(&self, default_name: &str) -> Result<JoinOptions, BusError> {
        Ok(JoinOptions {
            run_id: RunId::new(&self.run_id)?,
            name: self
                .name
                .clone()
                .unwrap_or_else(|| default_name.to_string()),
            join_timeout: Duration::from_secs_f64(self.join_timeout_s.max(0.0)),
            wait: WaitSettings {
                strategy: self.wait,
                spin_margin_us: self.spin_margin_us,
            },
        })
    }
}
