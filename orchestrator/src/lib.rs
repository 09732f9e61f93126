//! Runs IMP velocity-loop scenarios: in one process ([`inprocess`]) or with plant and controller
//! as separate processes over iceoryx2 ([`cosim`]). The only library that knows plant,
//! controller and bus; the `orchestrator` command (crate `imp-cli`) is glue over it.
//!
//! * [`scenario`]: scenario files (TOML), the one loader with command-line overrides;
//! * [`inprocess`], [`cosim`]: the two runners, tick for tick the same loop;
//! * [`trace`], [`latency_csv`], [`summary`], [`metrics`]: what a run writes and reports, in
//!   whole rows ([`row_file`]), after [`disk`] checked that it fits, into a directory one run
//!   owns at a time ([`run_dir`]);
//! * [`sampling`], [`rate_study`]: whether the bus rate is fine enough for the loop;
//! * [`sweep`]: runs over a grid of scenario parameters;
//! * [`system`]: a scenario as a system of participants, and its in-process run;
//! * [`fmu_model`], [`ssp_system`]: FMUs as system participants, SSP files as systems of them;
//! * [`progress`]: the progress bar on a terminal.

pub mod cosim;
pub mod disk;
pub mod fmu_model;
pub mod inprocess;
pub mod latency_csv;
pub mod metrics;
pub mod model_tables;
pub mod progress;
pub mod rate_study;
pub mod record;
pub mod row_file;
pub mod run_dir;
pub mod sampling;
pub mod scenario;
pub mod ssp_system;
pub mod summary;
pub mod sweep;
pub mod system;
pub mod trace;
