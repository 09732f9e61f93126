//! `plant-fmu`: writes imp_plant.fmu, the IMP plant as an FMI 3.0 or FMI 2.0 co-simulation FMU.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, ValueEnum};
use imp_fmu_export::model_description::FmiVersion;
use imp_fmu_export::package::{library_beside, write_fmu, PackageError};

#[derive(Parser)]
#[command(
    name = "plant-fmu",
    version,
    about = "Writes the IMP plant as an FMI 3.0 or 2.0 co-simulation FMU (docs/fmi.md)."
)]
struct Cli {
    /// Where to write the FMU.
    #[arg(long, default_value = "imp_plant.fmu")]
    out: PathBuf,
    /// The FMI version of the FMU: 3 (x86_64-linux binary) or 2 (linux64 binary, for masters
    /// that run FMI 2.0 only).
    #[arg(long, value_enum, default_value = "3")]
    fmi_version: Version,
}

#[derive(Clone, Copy, ValueEnum)]
enum Version {
    #[value(name = "2")]
    Two,
    #[value(name = "3")]
    Three,
}

/// Exit code when the FMU's shared library has not been built: nothing was written.
const EXIT_NOT_BUILT: u8 = 2;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let version = match cli.fmi_version {
        Version::Two => FmiVersion::V2,
        Version::Three => FmiVersion::V3,
    };
    let library = match std::env::current_exe() {
        Ok(exe) => library_beside(exe.parent().unwrap_or(&exe)),
        Err(e) => {
            eprintln!("plant-fmu: locating this binary: {e}");
            return ExitCode::FAILURE;
        }
    };
    match write_fmu(&library, &cli.out, version) {
        Ok(()) => {
            println!("{}", cli.out.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("plant-fmu: {e}");
            match e {
                PackageError::MissingBinary(_) => ExitCode::from(EXIT_NOT_BUILT),
                _ => ExitCode::FAILURE,
            }
        }
    }
}
