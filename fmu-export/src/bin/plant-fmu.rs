//! `plant-fmu`: writes imp_plant.fmu, the IMP plant as an FMI 3.0 co-simulation FMU.

use std::path::PathBuf;

use anyhow::Context;
use clap::Parser;
use imp_fmu_export::package::{library_beside, write_fmu};

#[derive(Parser)]
#[command(
    name = "plant-fmu",
    version,
    about = "Writes the IMP plant as an FMI 3.0 co-simulation FMU (docs/fmi.md)."
)]
struct Cli {
    /// Where to write the FMU.
    #[arg(long, default_value = "imp_plant.fmu")]
    out: PathBuf,
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let exe = std::env::current_exe().context("locating this binary")?;
    let library = library_beside(exe.parent().context("binary has no directory")?);
    write_fmu(&library, &cli.out)?;
    println!("{}", cli.out.display());
    Ok(())
}
