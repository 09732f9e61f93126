//! Optional realtime settings of a participant process: `SCHED_FIFO` priority, `mlockall` and
//! CPU affinity. Each is off unless asked for, and a refusal (EPERM in a container, a CPU that
//! does not exist, ...) is reported, never fatal: the run goes on without that setting.
//!
//! Participants take them as `--realtime-priority N`, `--lock-memory`, `--cpu CPU`
//! ([`RealtimeSettings::to_args`]); the orchestrator passes them through (`orchestrator run
//! --realtime-priority .. --lock-memory --plant-cpu .. --controller-cpu ..`).

/// Which realtime settings to apply to a process (all optional).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeSettings {
    /// `SCHED_FIFO` with this priority (1-99).
    pub priority: Option<i32>,
    /// `mlockall(MCL_CURRENT | MCL_FUTURE)`: no page faults in the loop.
    pub lock_memory: bool,
    /// Pin the process to this CPU.
    pub cpu: Option<usize>,
}

/// What happened to one requested setting.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Applied {
    /// e.g. `SCHED_FIFO priority 50`.
    pub setting: String,
    /// `Err(why)` when the kernel refused it.
    pub result: Result<(), String>,
}

impl core::fmt::Display for Applied {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match &self.result {
            Ok(()) => write!(f, "{}: applied", self.setting),
            Err(why) => write!(f, "{}: refused ({why})", self.setting),
        }
    }
}

fn os_result(code: libc::c_int) -> Result<(), String> {
    match code {
        0 => Ok(()),
        _ => Err(std::io::Error::last_os_error().to_string()),
    }
}

impl RealtimeSettings {
    pub fn is_empty(&self) -> bool {
        *self == RealtimeSettings::default()
    }

    /// Applies every requested setting to the calling process (thread, for priority and
    /// affinity: call it before spawning threads) and says what happened to each.
    pub fn apply(&self) -> Vec<Applied> {
        let mut applied = Vec::new();
        if let Some(cpu) = self.cpu {
            let result = if cpu >= libc::CPU_SETSIZE as usize {
                Err(format!("CPU {cpu} is out of range"))
            } else {
                // SAFETY: a zeroed cpu_set_t is a valid empty set; CPU_SET stays in bounds
                // (checked above); pid 0 = the calling thread.
                unsafe {
                    let mut set: libc::cpu_set_t = core::mem::zeroed();
                    libc::CPU_SET(cpu, &mut set);
                    os_result(libc::sched_setaffinity(
                        0,
                        core::mem::size_of::<libc::cpu_set_t>(),
                        &set,
                    ))
                }
            };
            applied.push(Applied {
                setting: format!("CPU affinity {cpu}"),
                result,
            });
        }
        if self.lock_memory {
            // SAFETY: mlockall has no memory-safety preconditions.
            let result = os_result(unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) });
            applied.push(Applied {
                setting: "mlockall".into(),
                result,
            });
        }
        if let Some(priority) = self.priority {
            let param = libc::sched_param {
                sched_priority: priority,
            };
            // SAFETY: valid sched_param; pid 0 = the calling thread.
            let result =
                os_result(unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) });
            applied.push(Applied {
                setting: format!("SCHED_FIFO priority {priority}"),
                result,
            });
        }
        applied
    }

    /// The participant flags that request these settings.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if let Some(priority) = self.priority {
            args.extend(["--realtime-priority".to_string(), priority.to_string()]);
        }
        if self.lock_memory {
            args.push("--lock-memory".into());
        }
        if let Some(cpu) = self.cpu {
            args.extend(["--cpu".to_string(), cpu.to_string()]);
        }
        args
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nothing_requested_nothing_applied() {
        assert!(RealtimeSettings::default().apply().is_empty());
        assert!(RealtimeSettings::default().to_args().is_empty());
    }

    #[test]
    fn a_refused_setting_is_reported_not_fatal() {
        let settings = RealtimeSettings {
            cpu: Some(100_000),
            ..RealtimeSettings::default()
        };
        let applied = settings.apply();
        assert_eq!(applied.len(), 1);
        assert!(applied[0].result.is_err(), "{}", applied[0]);
    }

    #[test]
    fn flags_round_trip() {
        let settings = RealtimeSettings {
            priority: Some(50),
            lock_memory: true,
            cpu: Some(1),
        };
        assert_eq!(
            settings.to_args(),
            ["--realtime-priority", "50", "--lock-memory", "--cpu", "1"]
        );
    }
}
