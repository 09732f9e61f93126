//! The participant processes: spawning the shipped binaries, watching them, CPU time, shutdown.

use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use imp_loop_wire::Role;

use super::BusRunError;

/// A spawned participant that does not exit this long after the Stop of a completed run is
/// killed (docs/protocol.md, section 7).
/// The exit status of a participant that refused its input before it joined (a library its
/// FMU needs not preloaded, a file it cannot read); `orchestrator` exits with it for bad
/// input too. Such a run is refused as bad input.
pub const BAD_INPUT_STATUS: i32 = 2;

pub const EXIT_GRACE: Duration = Duration::from_secs(5);
/// The same after a failed run: a healthy participant sees Stop within a millisecond, and one
/// that is hung (the usual reason for the failure) never will.
pub const EXIT_GRACE_AFTER_FAILURE: Duration = Duration::from_secs(1);
/// The same after a stall: the participant that stopped answering will not answer Stop either
/// (it is hung or stopped), and the other one exits within a millisecond of Stop; so a stalled
/// run ends this soon after its stall timeout.
pub const EXIT_GRACE_AFTER_STALL: Duration = Duration::from_millis(50);

/// Where the binaries the orchestrator spawns (`plant`, `controller`, the bench's `floor-peer`)
/// live: `dir`, or next to the running executable (also when that is a test harness or bench in
/// `target/<profile>/deps/`).
pub fn locate_binary(name: &str, dir: Option<&Path>) -> Result<PathBuf, BusRunError> {
    let candidates = beside_orchestrator(name, dir)?;
    candidates
        .iter()
        .find(|path| path.is_file())
        .cloned()
        .ok_or_else(|| {
            BusRunError::Spawn(format!(
                "`{name}` binary not found (looked at {candidates:?}); build it with `cargo build --bins`"
            ))
        })
}

/// The program of an external participant's command: a path as it is (relative to the working
/// directory), a bare name from beside our binaries (where `cargo build` puts a workspace's
/// programs) or else from PATH. `Err` says where it was looked for.
pub fn locate_program(program: &str, dir: Option<&Path>) -> Result<PathBuf, String> {
    if program.contains('/') {
        let path = PathBuf::from(program);
        return match path.is_file() {
            true => Ok(path),
            false => Err(format!("program `{program}` is not a file")),
        };
    }
    let beside = beside_orchestrator(program, dir).map_err(|e| e.to_string())?;
    let on_path: Vec<PathBuf> = std::env::var_os("PATH")
        .map(|path| {
            std::env::split_paths(&path)
                .map(|d| d.join(program))
                .collect()
        })
        .unwrap_or_default();
    beside
        .iter()
        .chain(&on_path)
        .find(|path| path.is_file())
        .cloned()
        .ok_or_else(|| {
            format!("program `{program}` found neither beside the orchestrator ({beside:?}) nor on PATH")
        })
}

/// Where a binary named `name` of ours would be: in `dir`, or beside the running one (and one
/// directory up, for a test binary in `target/*/deps`).
fn beside_orchestrator(name: &str, dir: Option<&Path>) -> Result<Vec<PathBuf>, BusRunError> {
    Ok(match dir {
        Some(dir) => vec![dir.join(name)],
        None => {
            let exe = std::env::current_exe().map_err(|e| BusRunError::Spawn(e.to_string()))?;
            exe.ancestors()
                .skip(1)
                .take(2)
                .map(|d| d.join(name))
                .collect()
        }
    })
}

/// One participant: spawned by us (`child`) or attached from outside (only its pid is known).
pub struct ParticipantProcess {
    /// The loop's side it plays (`None`: a participant of a system).
    pub role: Option<Role>,
    pub name: String,
    pub pid: u32,
    child: Option<Child>,
    /// Forwards a spawned participant's stderr to ours and returns its last line, which names
    /// why it gave up (an FMU call and its tick, a protocol error).
    stderr: Option<JoinHandle<Option<String>>>,
}

/// The last line an exited process wrote to stderr, as ": line" (empty if none).
fn last_words(stderr: &mut Option<JoinHandle<Option<String>>>) -> String {
    stderr
        .take()
        .and_then(|reader| reader.join().ok().flatten())
        .map_or(String::new(), |line| format!(": {line}"))
}

/// Copies `stderr` line by line to this process's stderr until it closes; returns the last
/// non-empty line.
fn forward_stderr(stderr: ChildStderr) -> JoinHandle<Option<String>> {
    std::thread::spawn(move || {
        let mut last = None;
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            eprintln!("{line}");
            if !line.trim().is_empty() {
                last = Some(line);
            }
        }
        last
    })
}

impl ParticipantProcess {
    /// Starts `binary` in its own process group (a Ctrl-C in the terminal reaches only the
    /// orchestrator, which then stops the run in order) with SIGTERM as its parent-death signal
    /// (an orchestrator killed outright still ends it within a millisecond or two).
    pub fn spawn(role: Role, binary: &Path, args: &[String]) -> Result<Self, BusRunError> {
        let mut process = Self::spawn_named(role.as_str(), binary, args, &[])?;
        process.role = Some(role);
        Ok(process)
    }

    /// [`ParticipantProcess::spawn`] for a participant named `name` that plays no side of the
    /// loop (a participant of a system), with `env` added to its environment.
    pub fn spawn_named(
        name: &str,
        binary: &Path,
        args: &[String],
        env: &[(&str, String)],
    ) -> Result<Self, BusRunError> {
        // SAFETY: getpid has no preconditions.
        let parent = unsafe { libc::getpid() };
        let mut command = Command::new(binary);
        command
            .args(args)
            .envs(env.iter().map(|(key, value)| (key, value)))
            .process_group(0)
            .stderr(Stdio::piped());
        // SAFETY: the closure runs between fork and exec and only makes async-signal-safe calls.
        // The parent-death signal fires when the spawning *thread* ends; run_multi_process reaps
        // every child before it returns, so that is never before the run is over.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                // The parent may have died before prctl took effect.
                if libc::getppid() != parent {
                    return Err(std::io::Error::other("orchestrator exited during spawn"));
                }
                Ok(())
            })
        };
        let mut child = command
            .spawn()
            .map_err(|e| BusRunError::Spawn(format!("{}: {e}", binary.display())))?;
        Ok(ParticipantProcess {
            role: None,
            name: name.to_string(),
            pid: child.id(),
            stderr: child.stderr.take().map(forward_stderr),
            child: Some(child),
        })
    }

    pub fn attached(role: Option<Role>, name: String, pid: u32) -> Self {
        ParticipantProcess {
            role,
            name,
            pid,
            child: None,
            stderr: None,
        }
    }

    pub fn is_spawned(&self) -> bool {
        self.child.is_some()
    }

    /// Whether the process exited with [`BAD_INPUT_STATUS`]: it refused its own input.
    pub fn refused_its_input(&mut self) -> bool {
        let status = self
            .child
            .as_mut()
            .and_then(|child| child.try_wait().ok().flatten());
        status.and_then(|status| status.code()) == Some(BAD_INPUT_STATUS)
    }

    /// `Some(why)` once the process has ended.
    pub fn ended(&mut self) -> Option<String> {
        match self.child.as_mut() {
            Some(child) => match child.try_wait() {
                Ok(Some(status)) if status.success() => Some(format!(
                    "{} (pid {}) exited ({status})",
                    self.name, self.pid
                )),
                Ok(Some(status)) => Some(format!(
                    "{} (pid {}) exited ({status}){}",
                    self.name,
                    self.pid,
                    last_words(&mut self.stderr)
                )),
                Ok(None) => None,
                Err(e) => Some(format!(
                    "{} (pid {}) cannot be watched: {e}",
                    self.name, self.pid
                )),
            },
            None => {
                (!pid_alive(self.pid)).then(|| format!("{} (pid {}) is gone", self.name, self.pid))
            }
        }
    }

    /// After Stop: waits for a spawned process to exit (killing it after `grace`); returns
    /// `Some(why)` unless it exited successfully. Attached processes are not ours.
    pub fn reap(&mut self, grace: Duration) -> Option<String> {
        let child = self.child.as_mut()?;
        let give_up = Instant::now() + grace;
        loop {
            match child.try_wait() {
                Ok(Some(status)) if status.success() => return None,
                Ok(Some(status)) => {
                    return Some(format!(
                        "{} exited ({status}){}",
                        self.name,
                        last_words(&mut self.stderr)
                    ))
                }
                Ok(None) if Instant::now() < give_up => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                Ok(None) | Err(_) => {
                    let _ = child.kill();
                    let _ = child.wait();
                    return Some(format!(
                        "{} did not exit within {grace:?} after Stop and was killed",
                        self.name
                    ));
                }
            }
        }
    }
}

/// How long a participant still running when its run is dropped has for SIGTERM before SIGKILL.
const TERMINATE_GRACE: Duration = Duration::from_millis(200);

impl Drop for ParticipantProcess {
    /// Never leave a spawned participant behind, whatever path ended the run. SIGTERM first:
    /// a participant killed while it creates or removes its ports leaves half-made shared
    /// memory behind (see `imp_bus::cleanup`); on SIGTERM it drops them whole and exits.
    fn drop(&mut self) {
        let Some(child) = self.child.as_mut() else {
            return;
        };
        if !matches!(child.try_wait(), Ok(None)) {
            return;
        }
        // SAFETY: kill has no memory-safety preconditions; the pid is our unreaped child.
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
        let give_up = Instant::now() + TERMINATE_GRACE;
        while matches!(child.try_wait(), Ok(None)) && Instant::now() < give_up {
            std::thread::sleep(Duration::from_millis(1));
        }
        if matches!(child.try_wait(), Ok(None)) {
            let _ = child.kill();
        }
        let _ = child.wait();
    }
}

/// `/proc/<pid>/stat` split after the command name (which may contain spaces).
pub(super) fn proc_stat_fields(pid: u32) -> Option<Vec<String>> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let after_name = &text[text.rfind(')')? + 1..];
    Some(after_name.split_whitespace().map(str::to_string).collect())
}

/// Alive = exists and is not a zombie.
pub(crate) fn pid_alive(pid: u32) -> bool {
    proc_stat_fields(pid).is_some_and(|fields| fields.first().map(String::as_str) != Some("Z"))
}

/// User + system CPU time of a live process [s] (clock-tick resolution, usually 10 ms).
pub fn cpu_s(pid: u32) -> Option<f64> {
    let fields = proc_stat_fields(pid)?;
    // Fields 14 and 15 of proc(5); index 0 here is field 3 (state).
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    // SAFETY: sysconf has no preconditions.
    let ticks_per_s = unsafe { libc::sysconf(libc::_SC_CLK_TCK) } as f64;
    Some((utime + stime) / ticks_per_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_own_cpu_time_and_liveness() {
        let pid = std::process::id();
        assert!(pid_alive(pid));
        assert!(cpu_s(pid).is_some_and(|s| s >= 0.0));
        assert!(!pid_alive(u32::MAX));
    }
}
