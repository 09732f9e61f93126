//! The real participant on the far host, watched there: a child the far side started, or a
//! process started separately and known by the pid it joined with.

use std::process::{Child, Command};
use std::time::Duration;

use imp_bus::clock::monotonic_ns;

use crate::session::LinkSession;
use crate::LinkError;

/// The exit status of a participant that refused its own input.
const BAD_INPUT_STATUS: i32 = 2;

enum Process {
    Spawned(Child),
    /// Started separately; known by the pid it joined with.
    Attached(u32),
    /// Not yet admitted.
    Unknown,
}

pub(crate) struct LocalParticipant {
    /// What messages call it: its role or its name in the system.
    label: String,
    process: Process,
    /// The orchestrator admitted it.
    joined: bool,
}

impl LocalParticipant {
    /// Starts `command` (program and arguments, with `environment` added), or, when it is
    /// empty, waits to learn the pid of one started separately ([`LocalParticipant::admitted`]).
    pub(crate) fn start(
        label: String,
        command: &[String],
        environment: &[(&str, String)],
    ) -> Result<LocalParticipant, LinkError> {
        let process = match command.split_first() {
            None => Process::Unknown,
            Some((program, args)) => Process::Spawned(
                Command::new(program)
                    .args(args)
                    .envs(environment.iter().map(|(key, value)| (key, value)))
                    .spawn()
                    .map_err(|e| LinkError::BadInput(format!("cannot start {program}: {e}")))?,
            ),
        };
        Ok(LocalParticipant {
            label,
            process,
            joined: false,
        })
    }

    /// The orchestrator admitted the participant that joined with `pid`.
    pub(crate) fn admitted(&mut self, pid: u32) {
        self.joined = true;
        if matches!(self.process, Process::Unknown) {
            self.process = Process::Attached(pid);
        }
    }

    /// The error once the participant has ended: bad input when one this side started exited
    /// with status 2 before it joined (it refused its own input, as on one host).
    pub(crate) fn gone(&mut self) -> Option<LinkError> {
        let label = &self.label;
        match &mut self.process {
            Process::Spawned(child) => match child.try_wait() {
                Ok(Some(status)) => {
                    let why = format!("{label} (pid {}) exited ({status})", child.id());
                    Some(
                        match status.code() == Some(BAD_INPUT_STATUS) && !self.joined {
                            true => LinkError::BadInput(why),
                            false => LinkError::Participant(why),
                        },
                    )
                }
                Ok(None) => None,
                Err(e) => Some(LinkError::Participant(format!(
                    "{label} (pid {}) cannot be watched: {e}",
                    child.id()
                ))),
            },
            Process::Attached(pid) => (!process_exists(*pid))
                .then(|| LinkError::Participant(format!("{label} (pid {pid}) is gone"))),
            Process::Unknown => None,
        }
    }

    /// After Stop: until the participant has exited (a spawned one is killed after `grace`)
    /// or, when started separately, has left the run (`left`). The link stays alive meanwhile,
    /// so the near side can tell a slow exit from a lost link.
    pub(crate) fn await_exit(
        &mut self,
        link: &mut LinkSession,
        grace: Duration,
        left: impl Fn() -> bool,
    ) -> String {
        let deadline_ns = monotonic_ns() + grace.as_nanos() as u64;
        loop {
            let now = monotonic_ns();
            link.say_alive();
            match &mut self.process {
                Process::Spawned(child) => match child.try_wait() {
                    Ok(Some(status)) => return format!("exited ({status})"),
                    Ok(None) if now < deadline_ns => {}
                    _ => {
                        let _ = child.kill();
                        let _ = child.wait();
                        return format!("did not exit within {grace:?} after Stop and was killed");
                    }
                },
                Process::Attached(pid) => {
                    let pid = *pid;
                    if !process_exists(pid) {
                        return format!("exited (pid {pid})");
                    }
                    if left() {
                        return format!("left the run (pid {pid})");
                    }
                    if now >= deadline_ns {
                        return format!("still attached {grace:?} after Stop (pid {pid})");
                    }
                }
                Process::Unknown => return "never joined".into(),
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for LocalParticipant {
    /// Never leave a spawned participant behind, whatever path ended the run.
    fn drop(&mut self) {
        if let Process::Spawned(child) = &mut self.process {
            if let Ok(None) = child.try_wait() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// The process exists on this host (kill with signal 0 only checks).
fn process_exists(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: signal 0 sends nothing; kill has no memory-safety preconditions.
    let alive = unsafe { libc::kill(pid, 0) } == 0;
    alive || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM)
}
