//! The one place that turns a failed command into a message and an exit code.

use std::process::ExitCode;

/// Why a subcommand failed. Every subcommand returns it; `main` alone prints it and exits.
#[derive(Debug)]
pub enum CliError {
    /// Bad input (scenario, command line, input file): nothing was started. Exit code 2.
    BadInput(String),
    /// The command started and failed (a run that stopped early, a file that cannot be
    /// written). Exit code 1.
    Failed(String),
    /// A run ended by SIGINT or SIGTERM: exit code 128 + the signal, as a shell reports it.
    Signal { signal: i32, message: String },
}

/// Exit code for bad input (scenario or command line): nothing was started.
pub const EXIT_BAD_INPUT: u8 = 2;

impl CliError {
    pub fn bad_input(error: impl std::fmt::Display) -> Self {
        CliError::BadInput(error.to_string())
    }

    pub fn failed(error: impl std::fmt::Display) -> Self {
        CliError::Failed(error.to_string())
    }

    /// Prints `error: …` on stderr and returns the exit code.
    pub fn report(self) -> ExitCode {
        match self {
            CliError::BadInput(message) => {
                eprintln!("error: {message}");
                ExitCode::from(EXIT_BAD_INPUT)
            }
            CliError::Failed(message) => {
                eprintln!("error: {message}");
                ExitCode::FAILURE
            }
            CliError::Signal { signal, message } => {
                eprintln!("error: {message}");
                ExitCode::from(128 + signal as u8)
            }
        }
    }
}
