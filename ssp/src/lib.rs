//! Reads an SSP system — a `.ssp` archive or a bare `SystemStructure.ssd`, SSP 1.0 or 2.0 —
//! into a neutral description ([`SspSystem`]): components with their FMUs and connectors,
//! connections oriented from provider to receiver, and parameter values flattened to
//! (component, parameter, value, unit). Everything is checked while reading; each refusal is
//! an [`SspError`] naming the file, line and element. What is read and what is not:
//! docs/ssp.md.
//!
//! ```no_run
//! let system = imp_ssp::read("system.ssp".as_ref(), "run/fmus".as_ref())?;
//! for component in &system.components {
//!     println!("{} from {}", component.name, component.fmu_path.display());
//! }
//! # Ok::<(), imp_ssp::SspError>(())
//! ```

use std::path::Path;

mod error;
mod model;
mod package;
mod ssd;
mod ssv;
mod xml;

pub use error::{Location, SspError};
pub use model::{
    Component, Connection, Connector, ConnectorKind, Endpoint, Experiment, LinearTransformation,
    ParameterValue, SspSystem, SspVersion, StepSize, StepSizeAnnotation, Value, ValueType,
};

/// Reads the system at `path`: a `.ssp` archive (told by its zip signature, whatever its
/// name), a `SystemStructure.ssd`, or a folder holding one. The FMUs of an archive are
/// extracted under `extract_dir` at their path in the archive (`extract_dir/resources/a.fmu`);
/// those of a bare SSD are used where they are, and `extract_dir` is not touched.
pub fn read(path: &Path, extract_dir: &Path) -> Result<SspSystem, SspError> {
    let (mut package, text, shown) = package::Package::open(path)?;
    ssd::read_ssd(&mut package, &text, &shown, extract_dir)
}

impl SspSystem {
    pub fn component(&self, name: &str) -> Option<&Component> {
        self.components.iter().find(|c| c.name == name)
    }

    /// The parameter values bound to `component`'s variables.
    pub fn parameters_of<'a>(
        &'a self,
        component: &'a str,
    ) -> impl Iterator<Item = &'a ParameterValue> + 'a {
        self.parameters
            .iter()
            .filter(move |p| p.element.as_deref() == Some(component))
    }

    /// Refuses a parameter value of `component` whose name is none of `variables` (the FMU's
    /// variable names, which only the FMU's modelDescription.xml knows). SSP itself would ignore
    /// such a value; a run here refuses it, since it is almost always a typo.
    pub fn check_parameter_names<'v>(
        &self,
        component: &str,
        variables: impl IntoIterator<Item = &'v str>,
    ) -> Result<(), SspError> {
        let variables: std::collections::HashSet<&str> = variables.into_iter().collect();
        match self
            .parameters_of(component)
            .find(|p| !variables.contains(p.name.as_str()))
        {
            Some(unknown) => Err(SspError::ParameterNamesNoVariable {
                origin: unknown.origin.clone(),
                component: component.to_string(),
                name: unknown.name.clone(),
            }),
            None => Ok(()),
        }
    }
}
