//! End-to-end tests: the real binaries as processes over real iceoryx2 shared memory. One test
//! binary, one module per concern; [`support`] and [`fault_support`] hold what they share.

mod bad_input;
mod bench;
mod bus_lifecycle;
mod bus_performance;
mod cli_plot_sweep;
mod determinism;
mod external_controller;
mod fault_support;
mod faults;
mod fmu;
mod integration_step;
mod layout;
mod output_size;
mod recording;
mod run_dir;
mod scenario_physics;
mod scheduling;
mod sdk;
mod ssp;
mod support;
mod system_link;
mod systems;
