//! What the fault tests share: the real `orchestrator` binary as a child process, the
//! participants it spawns, signals, and a random moment to strike.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::support::{binaries_dir, unique_run_id, workspace_root};

/// Generous bound for anything the tests wait on (the machine is shared and noisy); the real
/// bounds are measured and printed, and docs/reliability.md has them.
pub const PATIENCE: Duration = Duration::from_secs(10);

/// `orchestrator run` as a child process, writing into a temporary directory.
pub struct OrchestratorRun {
    pub child: Child,
    pub run_id: String,
    pub out: PathBuf,
    _dir: tempfile::TempDir,
}

/// How an orchestrator run ended.
pub struct Ended {
    pub status: ExitStatus,
    pub stderr: String,
    /// From the signal (or start) to the exit.
    pub elapsed: Duration,
}

impl OrchestratorRun {
    /// `orchestrator run scenarios/<scenario> --out <tmp> --run-id <fresh> <extra..>`.
    pub fn start(scenario: &str, extra: &[&str]) -> OrchestratorRun {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let run_id = unique_run_id("fault");
        let child = Command::new(binaries_dir().join("orchestrator"))
            .arg("run")
            .arg(workspace_root().join("scenarios").join(scenario))
            .arg("--out")
            .arg(&out)
            .args(["--run-id", &run_id])
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("orchestrator starts");
        OrchestratorRun {
            child,
            run_id,
            out,
            _dir: dir,
        }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The pid of the spawned `plant` or `controller`, once it exists.
    pub fn participant(&self, name: &str) -> u32 {
        let give_up = Instant::now() + PATIENCE;
        loop {
            if let Some(pid) = children(self.pid()).into_iter().find(|(_, n)| n == name) {
                return pid.0;
            }
            assert!(Instant::now() < give_up, "no {name} spawned");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Waits for the exit (at most [`PATIENCE`]); `since` is when the fault was injected.
    pub fn wait(mut self, since: Instant) -> (Ended, Outputs) {
        let status = loop {
            if let Some(status) = self.child.try_wait().unwrap() {
                break status;
            }
            if since.elapsed() > PATIENCE {
                let _ = self.child.kill();
                panic!("orchestrator still running {PATIENCE:?} after the fault");
            }
            std::thread::sleep(Duration::from_millis(1));
        };
        let elapsed = since.elapsed();
        let mut stderr = String::new();
        std::io::Read::read_to_string(self.child.stderr.as_mut().unwrap(), &mut stderr).unwrap();
        let outputs = Outputs::read(&self.out, self._dir);
        (
            Ended {
                status,
                stderr,
                elapsed,
            },
            outputs,
        )
    }
}

/// `summary.json` and the number of trace rows of a run.
pub struct Outputs {
    pub summary: serde_json::Value,
    pub trace_rows: u64,
    /// trace.csv as written (empty when there is none).
    pub trace: String,
    /// run.mcap, when there is one that reads.
    pub recording: Option<imp_recording::Recording>,
    /// The run's output directory, there as long as these outputs are.
    pub out: PathBuf,
    _dir: tempfile::TempDir,
}

impl Outputs {
    fn read(out: &Path, dir: tempfile::TempDir) -> Outputs {
        let summary = std::fs::read_to_string(out.join("summary.json"))
            .map(|text| serde_json::from_str(&text).unwrap())
            .unwrap_or(serde_json::Value::Null);
        let trace = std::fs::read_to_string(out.join("trace.csv")).unwrap_or_default();
        let trace_rows = trace.lines().count().saturating_sub(1) as u64;
        Outputs {
            summary,
            trace_rows,
            trace,
            recording: imp_recording::Recording::read(&out.join("run.mcap")).ok(),
            out: out.to_path_buf(),
            _dir: dir,
        }
    }
}

/// (pid, name) of the processes whose parent is `parent`.
pub fn children(parent: u32) -> Vec<(u32, String)> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(|pid| {
            let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
            let name = stat[stat.find('(')? + 1..stat.rfind(')')?].to_string();
            let ppid: u32 = stat[stat.rfind(')')? + 1..]
                .split_whitespace()
                .nth(1)?
                .parse()
                .ok()?;
            (ppid == parent).then_some((pid, name))
        })
        .collect()
}

/// Exists and is not a zombie.
pub fn alive(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit(')')
            .next()
            .and_then(|s| s.split_whitespace().next())
            != Some("Z")
    })
}

/// Waits until `pid` has ended (at most [`PATIENCE`]); returns how long that took.
pub fn wait_gone(pid: u32, since: Instant) -> Duration {
    while alive(pid) {
        assert!(since.elapsed() < PATIENCE, "pid {pid} still alive");
        std::thread::sleep(Duration::from_millis(1));
    }
    since.elapsed()
}

/// Sends `signal` (`KILL`, `STOP`, `INT`, `TERM`) with kill(1); returns when it was sent.
pub fn send(signal: &str, pid: u32) -> Instant {
    let status = Command::new("kill")
        .args([&format!("-{signal}"), &pid.to_string()])
        .status()
        .unwrap();
    assert!(status.success(), "kill -{signal} {pid}");
    Instant::now()
}

/// A pseudo-random duration in [low, high): the moment of a fault, so it hits a random tick.
pub fn random_between(low: Duration, high: Duration) -> Duration {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .subsec_nanos() as u64;
    // SplitMix64 step: the clock's low bits alone are not well spread.
    let mut z = nanos.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    low + Duration::from_nanos(z % (high - low).as_nanos() as u64)
}
