//! The pong side of a floor measurement, started by `orchestrator bench` and the criterion
//! benches: `floor-peer SPEC_JSON` (`imp_bench::floor::PeerSpec`).

use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(spec) = std::env::args().nth(1) else {
        eprintln!("usage: floor-peer SPEC_JSON (started by orchestrator bench)");
        return ExitCode::from(2);
    };
    match imp_bench::floor::run_peer(&spec) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("floor-peer: {e}");
            ExitCode::FAILURE
        }
    }
}
