//! `orchestrator`: see `imp_orchestrator::cli`.
fn main() -> std::process::ExitCode {
    imp_orchestrator::cli::main()
}
