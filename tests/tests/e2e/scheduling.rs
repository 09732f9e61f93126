//! Which scheduling policy a realtime run's participants get, and the one line that says so.

use std::process::Command;

use crate::support::{binaries_dir, workspace_root};

/// `orchestrator run scenarios/pi.toml` in realtime for 0.2 s with `extra`; its stderr.
fn realtime_run(extra: &[&str]) -> String {
    let dir = tempfile::tempdir().unwrap();
    let ended = Command::new(binaries_dir().join("orchestrator"))
        .current_dir(workspace_root())
        .args(["run", "scenarios/pi.toml", "--pacing", "realtime"])
        .args(["--duration-s", "0.2", "--out"])
        .arg(dir.path())
        .args(extra)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&ended.stderr).into_owned();
    assert!(ended.status.success(), "{stderr}");
    stderr
}

fn scheduling_lines(stderr: &str) -> Vec<&str> {
    stderr
        .lines()
        .filter(|l| l.starts_with("orchestrator: scheduling: "))
        .collect()
}

#[test]
fn a_realtime_run_gets_sched_fifo_where_permitted_and_says_so_in_one_line() {
    let stderr = realtime_run(&[]);
    let lines = scheduling_lines(&stderr);
    assert_eq!(lines.len(), 1, "{stderr}");
    let permitted =
        imp_bus::realtime::permitted_fifo_priority(imp_bus::realtime::DEFAULT_REALTIME_PRIORITY);
    match permitted {
        Ok(priority) => assert!(
            lines[0].contains(&format!(
                "plant SCHED_FIFO {priority}, controller SCHED_FIFO {priority}; SCHED_FIFO \
                 {priority} is the default"
            )),
            "{}",
            lines[0]
        ),
        Err(_) => assert!(
            lines[0].contains("plant SCHED_OTHER, controller SCHED_OTHER; no realtime priority: "),
            "{}",
            lines[0]
        ),
    }
}

#[test]
fn realtime_priority_0_turns_the_default_off() {
    let stderr = realtime_run(&["--realtime-priority", "0"]);
    assert_eq!(
        scheduling_lines(&stderr),
        [
            "orchestrator: scheduling: plant SCHED_OTHER, controller SCHED_OTHER; \
          --realtime-priority 0: no realtime priority"
        ],
        "{stderr}"
    );
}

#[test]
fn a_spinning_wait_gets_no_default_priority() {
    let stderr = realtime_run(&["--wait", "spin-yield"]);
    let lines = scheduling_lines(&stderr);
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains(
            "controller SCHED_OTHER; no realtime priority by default with --wait spin-yield"
        ),
        "{}",
        lines[0]
    );
}
