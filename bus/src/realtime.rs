//! Realtime settings of a participant process: `SCHED_FIFO` priority, `mlockall` and CPU
//! affinity. A participant applies what its flags ask for, and a refusal (EPERM in a container,
//! a CPU that does not exist, ...) is reported, never fatal: the run goes on without that
//! setting. The orchestrator asks for [`DEFAULT_REALTIME_PRIORITY`] in realtime runs where
//! [`permitted_fifo_priority`] says the machine allows it; the rest is off unless asked for.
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

/// The `SCHED_FIFO` priority realtime runs get where the machine permits it: above every
/// ordinary process, below the kernel's threaded interrupt handlers (50), so disk and network
/// interrupts still preempt the loop.
pub const DEFAULT_REALTIME_PRIORITY: i32 = 40;

/// Whether this process may run threads under `SCHED_FIFO` at `priority`: tried on a short-lived
/// thread (root, `CAP_SYS_NICE` and a cgroup's realtime budget all decide, only the kernel
/// knows). Refused at `priority` but allowed by a lower `RLIMIT_RTPRIO`: that limit. `Err` says
/// why not.
pub fn permitted_fifo_priority(priority: i32) -> Result<i32, String> {
    let try_on_a_thread = |priority: i32| {
        std::thread::spawn(move || {
            let param = libc::sched_param {
                sched_priority: priority,
            };
            // SAFETY: valid sched_param; pid 0 = this short-lived thread only.
            os_result(unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) })
        })
        .join()
        .unwrap_or_else(|_| Err("the probe thread panicked".into()))
    };
    let refused = match try_on_a_thread(priority) {
        Ok(()) => return Ok(priority),
        Err(why) => why,
    };
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit writes into a valid rlimit.
    unsafe { libc::getrlimit(libc::RLIMIT_RTPRIO, &mut limit) };
    let rtprio = limit.rlim_cur.min(99) as i32;
    if (1..priority).contains(&rtprio) && try_on_a_thread(rtprio).is_ok() {
        return Ok(rtprio);
    }
    Err(format!(
        "{refused}: SCHED_FIFO needs root, CAP_SYS_NICE or an RLIMIT_RTPRIO (`ulimit -r`, now \
         {rtprio}) and a cgroup with a realtime budget"
    ))
}

/// The scheduling policy of process `pid` as `SCHED_FIFO 40`, `SCHED_RR 10` or `SCHED_OTHER`
/// (`None` if it cannot be read).
pub fn policy_of(pid: u32) -> Option<String> {
    // SAFETY: sched_getscheduler / sched_getparam only read the target's settings.
    let policy = unsafe { libc::sched_getscheduler(pid as libc::pid_t) };
    let mut param = libc::sched_param { sched_priority: 0 };
    if policy < 0 || unsafe { libc::sched_getparam(pid as libc::pid_t, &mut param) } != 0 {
        return None;
    }
    Some(match policy {
        libc::SCHED_FIFO => format!("SCHED_FIFO {}", param.sched_priority),
        libc::SCHED_RR => format!("SCHED_RR {}", param.sched_priority),
        libc::SCHED_BATCH => "SCHED_BATCH".into(),
        libc::SCHED_IDLE => "SCHED_IDLE".into(),
        _ => "SCHED_OTHER".into(),
    })
}

/// Whether the calling thread runs under a realtime policy (`SCHED_FIFO`, `SCHED_RR`): then
/// `sched_yield` hands the core only to other realtime threads, never to ordinary processes.
pub fn runs_realtime() -> bool {
    // SAFETY: sched_getscheduler has no preconditions; 0 = the calling thread.
    let policy = unsafe { libc::sched_getscheduler(0) };
    policy == libc::SCHED_FIFO || policy == libc::SCHED_RR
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
    fn a_permitted_priority_shows_in_the_policy_and_stays_on_its_thread() {
        // This machine and CI run as root, where SCHED_FIFO is permitted; elsewhere the
        // refusal must say why.
        match permitted_fifo_priority(DEFAULT_REALTIME_PRIORITY) {
            Ok(priority) => {
                assert!((1..=DEFAULT_REALTIME_PRIORITY).contains(&priority));
                let (pid, policy) = std::thread::spawn(move || {
                    RealtimeSettings {
                        priority: Some(priority),
                        ..RealtimeSettings::default()
                    }
                    .apply();
                    // SAFETY: gettid has no preconditions.
                    let tid = unsafe { libc::gettid() } as u32;
                    (tid, (runs_realtime(), policy_of(tid)))
                })
                .join()
                .unwrap();
                assert_eq!(
                    policy,
                    (true, Some(format!("SCHED_FIFO {priority}"))),
                    "{pid}"
                );
            }
            Err(why) => assert!(why.contains("CAP_SYS_NICE"), "{why}"),
        }
        // The probe ran on threads of its own: this one is untouched.
        assert!(!runs_realtime());
        assert_eq!(
            policy_of(std::process::id()).as_deref(),
            Some("SCHED_OTHER")
        );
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
