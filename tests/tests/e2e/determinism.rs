//! The multi-process trace equals the in-process trace byte for byte, for every shipped scenario
//! and both pacing modes: the bus carries the exact f64 values and changes nothing else.

use crate::support::{bus_options, exclusive, run_bus, run_reference, scenario, workspace_root};
use imp_orchestrator::scenario::Pacing;

/// Realtime runs take their full wall-clock duration; cap them so the suite stays quick.
const REALTIME_DURATION_CAP_S: f64 = 0.5;

fn check_all_scenarios(pacing: Pacing) {
    let _one_at_a_time = exclusive();
    let mut paths: Vec<_> = std::fs::read_dir(workspace_root().join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty());
    for path in paths {
        let mut scenario = scenario(&path, pacing, None);
        if pacing == Pacing::Realtime {
            scenario.duration_s = scenario.duration_s.min(REALTIME_DURATION_CAP_S);
        }
        if scenario.controller.kind() == "external" {
            continue;
        }
        let dir = tempfile::tempdir().unwrap();
        let (bus_dir, reference_dir) = (dir.path().join("bus"), dir.path().join("in_process"));
        std::fs::create_dir_all(&bus_dir).unwrap();
        std::fs::create_dir_all(&reference_dir).unwrap();
        let report = run_bus(&scenario, &bus_options(), &bus_dir)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        run_reference(&scenario, &reference_dir);
        let bus = std::fs::read(bus_dir.join("trace.csv")).unwrap();
        let reference = std::fs::read(reference_dir.join("trace.csv")).unwrap();
        assert!(
            bus == reference,
            "{} ({pacing}): traces differ",
            path.display()
        );
        assert_eq!(report.ticks, scenario.steps());
        eprintln!(
            "{} ({pacing}): {} ticks identical; {}",
            path.display(),
            report.ticks,
            report.table_line()
        );
    }
}

#[test]
fn afap_traces_equal_in_process_traces() {
    check_all_scenarios(Pacing::Afap);
}

#[test]
fn realtime_traces_equal_in_process_traces() {
    check_all_scenarios(Pacing::Realtime);
}
