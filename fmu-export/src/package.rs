//! Writes the .fmu archive: modelDescription.xml and binaries/<platform>/imp_plant.so
//! (x86_64-linux for FMI 3.0, linux64 for FMI 2.0): the same shared library in both.

use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;
use zip::write::SimpleFileOptions;

use crate::model_description::{model_description, FmiVersion, MODEL_IDENTIFIER};

#[derive(Debug, Error)]
pub enum PackageError {
    /// The cdylib is built by `cargo build` of the library target; `--bins` alone skips it.
    #[error(
        "FMU binary {} is missing: build it with `cargo build --release --workspace` \
         (without `--bins`, which skips the shared library)",
        .0.display()
    )]
    MissingBinary(PathBuf),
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

/// Packs `library` (this crate's cdylib) into an FMU of `version` at `out`; a partly written
/// file is removed on failure.
pub fn write_fmu(library: &Path, out: &Path, version: FmiVersion) -> Result<(), PackageError> {
    let binary = std::fs::read(library).map_err(|source| {
        if source.kind() == std::io::ErrorKind::NotFound {
            PackageError::MissingBinary(library.to_owned())
        } else {
            PackageError::Binary {
                path: library.to_owned(),
                source,
            }
        }
    })?;
    let result = write_archive(&binary, out, version);
    if result.is_err() {
        let _ = std::fs::remove_file(out);
    }
    result
}

fn write_archive(binary: &[u8], out: &Path, version: FmiVersion) -> Result<(), PackageError> {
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
        .write_all(model_description(version).as_bytes())
        .map_err(io_error)?;
    archive
        .start_file(
            format!(
                "binaries/{}/{MODEL_IDENTIFIER}.so",
                version.platform_folder()
            ),
            options,
        )
        .map_err(zip_error)?;
    archive.write_all(binary).map_err(io_error)?;
    archive.finish().map_err(zip_error)?;
    Ok(())
}
