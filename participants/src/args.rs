//! Command-line flags: [`ParticipantArgs`], shared by every participant binary, and
//! [`LaunchArgs`], shared by every orchestrator command that starts participants.

use core::time::Duration;
use std::path::PathBuf;

use imp_bus::realtime::RealtimeSettings;
use imp_bus::wait::{parse_wait_choice, SpinMargin, WaitSettings, WaitStrategy};
use imp_bus::{BusError, RunId};
use imp_loop_wire::JoinOptions;

/// A wait strategy or `None` for "auto". An alias, so clap does not treat the flag as optional.
type WaitChoice = Option<WaitStrategy>;

#[derive(clap::Args, Debug, Clone)]
pub struct ParticipantArgs {
    /// Run to join; its services live under imp/<run-id>/.
    #[arg(long)]
    pub run_id: String,
    /// Wait strategy: auto (sleep-spin in realtime, spin-yield in afap), spin, spin-yield,
    /// sleep-spin or event.
    #[arg(long, default_value = "auto", value_parser = parse_wait_choice)]
    pub wait: WaitChoice,
    /// How long before a known deadline a sleeping strategy wakes up to spin: whole µs, or
    /// `auto` (measured: the 99th percentile of this process's wake-up overshoot, at most a
    /// quarter of the bus step).
    #[arg(long, default_value_t = SpinMargin::default())]
    pub spin_margin_us: SpinMargin,
    /// How long to wait for the run to appear and admit us [s].
    #[arg(long, default_value_t = 10.0)]
    pub join_timeout_s: f64,
    /// Name shown in the orchestrator's log [default: the binary's role].
    #[arg(long)]
    pub name: Option<String>,
    /// Run under SCHED_FIFO with this priority (1-99); reported and ignored when refused.
    #[arg(long)]
    pub realtime_priority: Option<i32>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE); reported and ignored when refused.
    #[arg(long)]
    pub lock_memory: bool,
    /// Pin this process to CPU number CPU; reported and ignored when refused.
    #[arg(long)]
    pub cpu: Option<usize>,
}

impl ParticipantArgs {
    /// The realtime settings asked for on the command line.
    pub fn realtime(&self) -> RealtimeSettings {
        RealtimeSettings {
            priority: self.realtime_priority,
            lock_memory: self.lock_memory,
            cpu: self.cpu,
        }
    }

    /// The join options. Also applies the requested realtime settings to this process first
    /// (before any iceoryx2 port exists, so `mlockall` covers them), printing one stderr line
    /// per setting; a refused setting is reported, never fatal.
    pub fn join_options(&self, default_name: &str) -> Result<JoinOptions, BusError> {
        let name = self.name.as_deref().unwrap_or(default_name);
        for applied in self.realtime().apply() {
            eprintln!("{name}: {applied}");
        }
        Ok(JoinOptions {
            run_id: RunId::new(&self.run_id)?,
            name: self
                .name
                .clone()
                .unwrap_or_else(|| default_name.to_string()),
            join_timeout: Duration::from_secs_f64(self.join_timeout_s.max(0.0)),
            wait: WaitSettings {
                strategy: self.wait,
                spin_margin: self.spin_margin_us,
            },
        })
    }
}

/// How the orchestrator starts the participants (`orchestrator run`, `sweep` and `bench`): where
/// their binaries are, and optional realtime settings (SCHED_FIFO, mlockall, CPU affinity). Each
/// setting is passed to the participant, which applies it and reports a refusal (e.g. EPERM) on
/// stderr; none is required.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct LaunchArgs {
    /// Directory with the `plant` and `controller` binaries [default: next to this executable].
    #[arg(long)]
    pub bin_dir: Option<PathBuf>,
    /// Run plant and controller under SCHED_FIFO with this priority (1-99); 0 = never
    /// [default: 40 in realtime runs with a sleeping wait, where the machine permits it].
    #[arg(long, value_parser = clap::value_parser!(i32).range(0..=99))]
    pub realtime_priority: Option<i32>,
    /// mlockall in plant and controller (no page faults during the loop).
    #[arg(long)]
    pub lock_memory: bool,
    /// Pin the plant to this CPU.
    #[arg(long)]
    pub plant_cpu: Option<usize>,
    /// Pin the controller to this CPU.
    #[arg(long)]
    pub controller_cpu: Option<usize>,
}

impl LaunchArgs {
    pub fn plant(&self) -> RealtimeSettings {
        RealtimeSettings {
            priority: self.realtime_priority.filter(|&priority| priority > 0),
            lock_memory: self.lock_memory,
            cpu: self.plant_cpu,
        }
    }

    pub fn controller(&self) -> RealtimeSettings {
        RealtimeSettings {
            cpu: self.controller_cpu,
            ..self.plant()
        }
    }

    /// No `--realtime-priority`: the orchestrator's default applies.
    pub fn default_priority(&self) -> bool {
        self.realtime_priority.is_none()
    }
}
