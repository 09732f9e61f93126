//! Runs a third-party co-simulation FMU (FMI 2.0 or 3.0) through the standard's C API
//! (docs/fmi.md, "Import").
//!
//! * [`Fmu::open`]: extracts the archive into a temporary directory (removed when the [`Fmu`]
//!   is dropped, also after an error), parses modelDescription.xml and finds the binary for
//!   this platform. Nothing of the FMU's code runs yet.
//! * [`Fmu::variable`]: a variable by name, checked for causality.
//! * [`Fmu::instantiate`]: loads the binary and instantiates; [`Instance`] then initialises,
//!   sets and gets values and steps. Every call's status is checked: Discard, Error and Fatal
//!   become [`FmuError::Call`], naming the FMU, the call and what the FMU logged.

mod api;
mod instance;
pub mod model_description;

use std::path::{Path, PathBuf};

pub use instance::{Instance, Value};
pub use model_description::{
    Causality, FmiVersion, ModelDescription, OutputDependencies, Variable, VariableType,
};

/// Why an FMU cannot be opened, loaded or run. Every variant names the FMU.
#[derive(Debug, thiserror::Error)]
pub enum FmuError {
    #[error("FMU {fmu}: {message}")]
    Io { fmu: String, message: String },
    #[error("FMU {fmu}: not an FMU: not a zip archive ({message})")]
    NotZip { fmu: String, message: String },
    #[error("FMU {fmu}: no modelDescription.xml in the archive")]
    NoModelDescription { fmu: String },
    #[error("FMU {fmu}: modelDescription.xml: {message}")]
    ModelDescription { fmu: String, message: String },
    #[error("FMU {fmu}: no co-simulation interface (only co-simulation FMUs can run on the bus)")]
    NoCoSimulation { fmu: String },
    #[error("FMU {fmu}: no binary for this platform: {expected} is not in the archive")]
    NoBinary { fmu: String, expected: String },
    #[error("FMU {fmu}: cannot load {library}: {message}")]
    Load {
        fmu: String,
        library: String,
        message: String,
    },
    #[error("FMU {fmu}: `{name}` is not a variable of the model")]
    NoSuchVariable { fmu: String, name: String },
    #[error("FMU {fmu}: `{name}` has causality {actual}, expected {expected}")]
    WrongCausality {
        fmu: String,
        name: String,
        actual: Causality,
        expected: String,
    },
    #[error("FMU {fmu}: `{name}` is of type {actual}, {expected}")]
    WrongType {
        fmu: String,
        name: String,
        actual: VariableType,
        expected: String,
    },
    #[error("FMU {fmu}: {call} returned {status}{}", log_suffix(.log))]
    Call {
        fmu: String,
        call: String,
        status: String,
        /// What the FMU logged since the previous call.
        log: Vec<String>,
    },
}

fn log_suffix(log: &[String]) -> String {
    if log.is_empty() {
        String::new()
    } else {
        format!(": {}", log.join("; "))
    }
}

/// An extracted FMU: its model description and where its binary is.
pub struct Fmu {
    /// The archive's path as given, for messages.
    name: String,
    model_description: ModelDescription,
    binary: PathBuf,
    /// Removed on drop (declared last: after everything that uses its files).
    directory: tempfile::TempDir,
}

/// The `binaries/<platform>` folder of this platform in `version`'s naming.
fn platform_folder(version: FmiVersion) -> &'static str {
    match (version, std::env::consts::ARCH) {
        (FmiVersion::V2, "x86_64") => "linux64",
        (FmiVersion::V2, _) => "linux32",
        (FmiVersion::V3, "aarch64") => "aarch64-linux",
        (FmiVersion::V3, _) => "x86_64-linux",
    }
}

impl Fmu {
    /// Extracts and checks the FMU at `path` (see the crate docs).
    pub fn open(path: &Path) -> Result<Fmu, FmuError> {
        let name = path.display().to_string();
        let io = |message: String| FmuError::Io {
            fmu: name.clone(),
            message,
        };
        let file = std::fs::File::open(path).map_err(|e| io(format!("cannot open: {e}")))?;
        let mut archive = zip::ZipArchive::new(file).map_err(|e| FmuError::NotZip {
            fmu: name.clone(),
            message: e.to_string(),
        })?;
        if archive.index_for_name("modelDescription.xml").is_none() {
            return Err(FmuError::NoModelDescription { fmu: name });
        }
        let directory = tempfile::Builder::new()
            .prefix("imp-fmu-")
            .tempdir()
            .map_err(|e| io(format!("cannot create a temporary directory: {e}")))?;
        archive
            .extract(directory.path())
            .map_err(|e| io(format!("cannot extract: {e}")))?;
        let xml = std::fs::read_to_string(directory.path().join("modelDescription.xml"))
            .map_err(|e| io(format!("modelDescription.xml: {e}")))?;
        let model_description =
            ModelDescription::parse(&xml).map_err(|message| FmuError::ModelDescription {
                fmu: name.clone(),
                message,
            })?;
        let Some(identifier) = &model_description.co_simulation_identifier else {
            return Err(FmuError::NoCoSimulation { fmu: name });
        };
        let relative = format!(
            "binaries/{}/{identifier}.so",
            platform_folder(model_description.fmi_version)
        );
        let binary = directory.path().join(&relative);
        if !binary.is_file() {
            return Err(FmuError::NoBinary {
                fmu: name,
                expected: relative,
            });
        }
        Ok(Fmu {
            name,
            model_description,
            binary,
            directory,
        })
    }

    /// The archive path as given to [`Fmu::open`].
    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn model_description(&self) -> &ModelDescription {
        &self.model_description
    }

    /// Where the archive was extracted (removed when `self` is dropped).
    pub fn directory(&self) -> &Path {
        self.directory.path()
    }

    /// The variable `name`, if its causality is one of `allowed`.
    pub fn variable(&self, name: &str, allowed: &[Causality]) -> Result<&Variable, FmuError> {
        let variable =
            self.model_description
                .variable(name)
                .ok_or_else(|| FmuError::NoSuchVariable {
                    fmu: self.name.clone(),
                    name: name.to_string(),
                })?;
        if !allowed.contains(&variable.causality) {
            return Err(FmuError::WrongCausality {
                fmu: self.name.clone(),
                name: name.to_string(),
                actual: variable.causality,
                expected: allowed
                    .iter()
                    .map(Causality::to_string)
                    .collect::<Vec<_>>()
                    .join(" or "),
            });
        }
        Ok(variable)
    }

    /// Loads the binary and instantiates the model as `instance_name`. Each library in
    /// `preload` is loaded first with RTLD_GLOBAL, for FMUs whose binary uses symbols of a
    /// library it does not link (a pythonfmu FMU and libpython). The binary itself is loaded
    /// with RTLD_NOW, so a missing symbol is reported here, by name.
    pub fn instantiate(
        &self,
        instance_name: &str,
        preload: &[PathBuf],
    ) -> Result<Instance<'_>, FmuError> {
        instance::Instance::new(self, instance_name, preload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn archive(entries: &[(&str, &[u8])]) -> tempfile::NamedTempFile {
        let file = tempfile::Builder::new().suffix(".fmu").tempfile().unwrap();
        let mut zip = zip::ZipWriter::new(file.reopen().unwrap());
        for (name, data) in entries {
            zip.start_file(*name, zip::write::SimpleFileOptions::default())
                .unwrap();
            zip.write_all(data).unwrap();
        }
        zip.finish().unwrap();
        file
    }

    const CS: &str = r#"<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="t">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables><Float64 name="u" valueReference="1" causality="input"/></ModelVariables>
</fmiModelDescription>"#;

    fn open_error(path: &Path) -> String {
        Fmu::open(path).err().expect("refused").to_string()
    }

    #[test]
    fn bad_archives_are_refused_by_name() {
        let missing = Path::new("/nonexistent/x.fmu");
        assert!(open_error(missing).contains("/nonexistent/x.fmu: cannot open"));
        let not_zip = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(not_zip.path(), "plain text").unwrap();
        assert!(open_error(not_zip.path()).contains("not a zip archive"));
        let empty = archive(&[("readme.txt", b"x")]);
        assert!(open_error(empty.path()).contains("no modelDescription.xml"));
        let me_only = CS.replace("CoSimulation", "ModelExchange");
        let me = archive(&[("modelDescription.xml", me_only.as_bytes())]);
        assert!(open_error(me.path()).contains("no co-simulation interface"));
        let no_binary = archive(&[("modelDescription.xml", CS.as_bytes())]);
        let message = open_error(no_binary.path());
        assert!(
            message.contains("no binary for this platform: binaries/x86_64-linux/m.so"),
            "{message}"
        );
    }

    #[test]
    fn the_extracted_files_are_removed_on_drop_and_variables_are_checked() {
        let fmu_file = archive(&[
            ("modelDescription.xml", CS.as_bytes()),
            ("binaries/x86_64-linux/m.so", b"not a library"),
        ]);
        let fmu = Fmu::open(fmu_file.path()).unwrap();
        let directory = fmu.directory().to_path_buf();
        assert!(directory.join("modelDescription.xml").is_file());
        assert_eq!(
            fmu.variable("u", &[Causality::Input])
                .unwrap()
                .value_reference,
            1
        );
        let wrong = fmu.variable("u", &[Causality::Output]).unwrap_err();
        assert!(wrong
            .to_string()
            .contains("`u` has causality input, expected output"));
        let missing = fmu.variable("y", &[Causality::Output]).unwrap_err();
        assert!(missing.to_string().contains("`y` is not a variable"));
        let load = fmu.instantiate("i", &[]).err().unwrap().to_string();
        assert!(
            load.contains("cannot load") && load.contains("m.so"),
            "{load}"
        );
        drop(fmu);
        assert!(!directory.exists());
    }
}
