//! Hung or only starved? The stall watchdog's second opinion, from `/proc` on this host.
//!
//! No tick for the stall timeout means the awaited participant either cannot go on (stopped by
//! SIGSTOP, blocked for good) or is alive but got no core on a loaded machine. The kernel tells
//! the two apart: a process that wants a core is runnable (`R`) or keeps collecting CPU time
//! and run-queue delay; a stopped one is `T`/`t`; a hung one sleeps without either.

use std::time::Duration;

use super::processes::proc_stat_fields;

/// One reading of a process's scheduler state and CPU time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Activity {
    /// The state letter of `/proc/<pid>/stat` (`R`, `S`, `D`, `T`, `t`, `Z`, ...).
    pub state: char,
    /// utime + stime of the whole process [clock ticks].
    pub cpu_ticks: u64,
    /// `/proc/<pid>/schedstat` of the main thread: time on a core and time runnable but
    /// waiting for one [ns] (absent without schedstats in the kernel).
    pub on_core_ns: Option<u64>,
    pub run_queue_ns: Option<u64>,
}

/// Reads `pid`'s [`Activity`]; `None` when it is not visible (gone, or another PID namespace).
pub fn activity(pid: u32) -> Option<Activity> {
    let fields = proc_stat_fields(pid)?;
    // proc(5): field 3 is the state, 14 and 15 utime and stime (indices 0, 11, 12 here).
    let number = |index: usize| fields.get(index)?.parse::<u64>().ok();
    let schedstat = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok();
    let sched: Vec<u64> = schedstat
        .as_deref()
        .unwrap_or("")
        .split_whitespace()
        .filter_map(|n| n.parse().ok())
        .collect();
    Some(Activity {
        state: fields.first()?.chars().next()?,
        cpu_ticks: number(11)? + number(12)?,
        on_core_ns: sched.first().copied(),
        run_queue_ns: sched.get(1).copied(),
    })
}

/// What the watchdog makes of an awaited participant that completed no tick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// It cannot go on: end the run now. The text says why.
    Hung(String),
    /// It wants a core or keeps running: wait longer (up to [`starved_limit`]).
    Busy(String),
}

/// How long a busy but tickless participant is waited for: max(10 s, 10 × stall timeout).
/// A loaded 2-core machine deschedules a process for a few hundred ms at worst (measured
/// stalls of 100-400 ms at load 10, docs/cross-host.md); ten seconds is far beyond that and
/// still ends a run whose participant spins in an endless loop.
pub fn starved_limit(stall_timeout: Duration) -> Duration {
    Duration::from_secs(10).max(10 * stall_timeout)
}

/// `earlier` and `now`: two readings of the awaited participant, one window apart (`earlier`
/// absent when the first reading failed).
pub fn judge(earlier: Option<Activity>, now: Option<Activity>) -> Verdict {
    let Some(now) = now else {
        return Verdict::Hung("is not visible in /proc on this host".into());
    };
    match now.state {
        'T' => return Verdict::Hung("is stopped (SIGSTOP)".into()),
        't' => return Verdict::Hung("is stopped by a tracer".into()),
        'Z' | 'X' => return Verdict::Hung("has exited".into()),
        'R' => return Verdict::Busy("is runnable, waiting for a core".into()),
        'D' => return Verdict::Busy("is in an uninterruptible wait (I/O)".into()),
        _ => {}
    }
    let grew = |field: fn(&Activity) -> Option<u64>| match (
        earlier.and_then(|e| field(&e)),
        field(&now),
    ) {
        (Some(before), Some(after)) => after > before,
        _ => false,
    };
    let ran = earlier.is_some_and(|e| now.cpu_ticks > e.cpu_ticks) || grew(|a| a.on_core_ns);
    if ran || grew(|a| a.run_queue_ns) {
        Verdict::Busy(format!(
            "is alive and got CPU time or waited for a core (state {})",
            now.state
        ))
    } else {
        Verdict::Hung(format!("sleeps without CPU progress (state {})", now.state))
    }
}

/// A run without a tick for long enough, and what the awaited participant looked like.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Stall {
    pub waited: Duration,
    pub verdict: String,
}

/// The per-tick watchdog: ends the run after `timeout` without a tick when the awaited
/// participant is [`Verdict::Hung`], after [`starved_limit`] when it stays busy.
pub struct Watchdog {
    timeout_ns: u64,
    rows: u64,
    last_tick_ns: u64,
    /// The awaited participant's pid and reading, taken half a timeout into the silence.
    baseline: Option<(u32, Option<Activity>)>,
    next_judgement_ns: u64,
    told_busy: bool,
}

impl Watchdog {
    pub fn new(timeout: Duration, rows: u64, now_ns: u64) -> Self {
        let timeout_ns = timeout.as_nanos() as u64;
        Watchdog {
            timeout_ns,
            rows,
            last_tick_ns: now_ns,
            baseline: None,
            next_judgement_ns: now_ns + timeout_ns,
            told_busy: false,
        }
    }

    /// Called every poll with the rows written so far and the awaited participant's name and
    /// pid (`None`: not a process of this host); `Some` when the run must end.
    pub fn check(&mut self, rows: u64, now_ns: u64, awaited: Option<(&str, u32)>) -> Option<Stall> {
        if rows != self.rows {
            *self = Watchdog {
                told_busy: self.told_busy,
                ..Watchdog::new(Duration::from_nanos(self.timeout_ns), rows, now_ns)
            };
            return None;
        }
        let silent_ns = now_ns - self.last_tick_ns;
        let pid = awaited.map(|(_, pid)| pid);
        match (self.baseline, pid) {
            (None, Some(pid)) if silent_ns >= self.timeout_ns / 2 => {
                self.baseline = Some((pid, activity(pid)));
            }
            // The other participant is awaited now: its own window starts.
            (Some((before, _)), Some(pid)) if before != pid => {
                self.baseline = Some((pid, activity(pid)));
                self.next_judgement_ns = self.next_judgement_ns.max(now_ns + self.timeout_ns / 2);
            }
            _ => {}
        }
        if now_ns < self.next_judgement_ns {
            return None;
        }
        let waited = Duration::from_nanos(silent_ns);
        let Some((name, pid)) = awaited else {
            return Some(Stall {
                waited,
                verdict: "the awaited participant is not a process on this host".into(),
            });
        };
        let now = activity(pid);
        let verdict = judge(self.baseline.and_then(|(_, reading)| reading), now);
        match verdict {
            Verdict::Hung(why) => Some(Stall {
                waited,
                verdict: format!("the {name} (pid {pid}) {why}"),
            }),
            Verdict::Busy(why) => {
                let limit = starved_limit(Duration::from_nanos(self.timeout_ns));
                if waited >= limit {
                    return Some(Stall {
                        waited,
                        verdict: format!(
                            "the {name} (pid {pid}) {why}, but completed no tick within the \
                             {limit:?} a busy participant is given"
                        ),
                    });
                }
                if !self.told_busy {
                    self.told_busy = true;
                    eprintln!(
                        "orchestrator: no tick for {waited:.0?}, but the {name} (pid {pid}) {why}: \
                         a loaded machine, not a hang; waiting up to {limit:?} (said once per run)"
                    );
                }
                self.baseline = Some((pid, now));
                self.next_judgement_ns = now_ns + self.timeout_ns;
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::{Child, Command};

    fn reading(state: char, cpu_ticks: u64, on_core_ns: u64, run_queue_ns: u64) -> Activity {
        Activity {
            state,
            cpu_ticks,
            on_core_ns: Some(on_core_ns),
            run_queue_ns: Some(run_queue_ns),
        }
    }

    #[test]
    fn stopped_and_silent_sleepers_are_hung_runnable_and_progressing_ones_busy() {
        let before = reading('S', 10, 1_000, 500);
        let hung = |v: &Verdict| matches!(v, Verdict::Hung(_));
        assert!(hung(&judge(
            Some(before),
            Some(reading('T', 11, 2_000, 600))
        )));
        assert!(hung(&judge(
            Some(before),
            Some(reading('t', 10, 1_000, 500))
        )));
        assert!(hung(&judge(Some(before), Some(before))));
        assert!(hung(&judge(Some(before), None)));
        assert!(!hung(&judge(
            Some(before),
            Some(reading('R', 10, 1_000, 500))
        )));
        // Asleep now, but it ran (or queued for a core) since the earlier reading.
        assert!(!hung(&judge(
            Some(before),
            Some(reading('S', 10, 1_001, 500))
        )));
        assert!(!hung(&judge(
            Some(before),
            Some(reading('S', 10, 1_000, 501))
        )));
        assert!(!hung(&judge(
            Some(before),
            Some(reading('S', 11, 1_000, 500))
        )));
    }

    /// A child that is killed when the test ends, whatever happens.
    struct Reaped(Child);

    impl Drop for Reaped {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }

    fn two_readings(child: &Reaped) -> Verdict {
        let earlier = activity(child.0.id());
        std::thread::sleep(Duration::from_millis(100));
        judge(earlier, activity(child.0.id()))
    }

    #[test]
    fn real_processes_sleeping_stopped_and_spinning() {
        let sleeper = Reaped(Command::new("sleep").arg("30").spawn().unwrap());
        std::thread::sleep(Duration::from_millis(50));
        assert!(
            matches!(two_readings(&sleeper), Verdict::Hung(ref why) if why.contains("sleeps")),
            "{:?}",
            two_readings(&sleeper)
        );
        let spinner = Reaped(
            Command::new("sh")
                .args(["-c", "while :; do :; done"])
                .spawn()
                .unwrap(),
        );
        assert!(matches!(two_readings(&spinner), Verdict::Busy(_)));
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(spinner.0.id() as i32, libc::SIGSTOP) };
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(
            two_readings(&spinner),
            Verdict::Hung("is stopped (SIGSTOP)".into())
        );
    }

    #[test]
    fn the_starved_limit_is_at_least_ten_seconds() {
        assert_eq!(
            starved_limit(Duration::from_millis(100)),
            Duration::from_secs(10)
        );
        assert_eq!(
            starved_limit(Duration::from_secs(3)),
            Duration::from_secs(30)
        );
    }
}
