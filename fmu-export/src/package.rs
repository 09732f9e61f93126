//! Writes the .fmu archive: modelDescription.xml and binaries/x86_64-linux/imp_plant.so.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;
use zip::write::SimpleFileOptions;

use crate::model_description::{model_description, MODEL_IDENTIFIER};

/// The FMI platform tuple of this build.
pub const PLATFORM: &str = "x86_64-linux";

#[derive(Debug, Error)]
pub enum PackageError {
    #[error("FMU binary {path}: {source}")]
    Binary {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("writing {path}: {source}")]
    Zip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
}

/// The shared library cargo builds for this crate, next to `exe_dir` (target/<profile>).
pub fn library_beside(exe_dir: &Path) -> PathBuf {
    exe_dir.join("libimp_fmu_export.so")
}

/// Packs `library` (this crate's cdylib) into an FMU at `out`; a partly written file is
/// removed on failure.
pub fn write_fmu(library: &Path, out: &Path) -> Result<(), PackageError> {
    let binary = std::fs::read(library).map_err(|source| PackageError::Binary {
        path: library.to_owned(),
        source,
    })?;
    let result = write_archive(&binary, out);
    if result.is_err() {
        let _ = std::fs::remove_file(out);
    }
    result
}

fn write_archive(binary: &[u8], out: &Path) -> Result<(), PackageError> {
    let io_error = |source| PackageError::Write {
        path: out.to_owned(),
        source,
    };
    let zip_error = |source| PackageError::Zip {
        path: out.to_owned(),
        source,
    };
    let file = File::create(out).map_err(io_error)?;
    let mut archive = zip::ZipWriter::new(file);
    let options = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    archive
        .start_file("modelDescription.xml", options)
        .map_err(zip_error)?;
    archive
        .write_all(model_description().as_bytes())
        .map_err(io_error)?;
    archive
        .start_file(
            format!("binaries/{PLATFORM}/{MODEL_IDENTIFIER}.so"),
            options,
        )
        .map_err(zip_error)?;
    archive.write_all(binary).map_err(io_error)?;
    archive.finish().map_err(zip_error)?;
    Ok(())
}
