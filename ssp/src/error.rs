//! Every way an SSP file can be refused. Each message names the file and, where there is one,
//! the line and element.

use std::path::PathBuf;

/// A place in an SSP file: `file` is the path shown to the user (`system.ssp:SystemStructure.ssd`
/// for a file inside an archive), `line` is 1-based.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    pub file: String,
    pub line: u32,
    /// The element's local name, e.g. `Connection`.
    pub element: String,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}: <{}>", self.file, self.line, self.element)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum SspError {
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{}: not a zip archive: {source}", path.display())]
    NotZip {
        path: PathBuf,
        source: zip::result::ZipError,
    },
    #[error("{}: {entry}: {source}", archive.display())]
    ArchiveEntry {
        archive: PathBuf,
        entry: String,
        source: zip::result::ZipError,
    },
    #[error("{}: no SystemStructure.ssd at the archive's root", archive.display())]
    NoSsdInArchive { archive: PathBuf },
    #[error("{file}: not well-formed XML: {source}")]
    Xml {
        file: String,
        source: roxmltree::Error,
    },
    /// The XML is not what the SSP schema allows: wrong root or namespace, a required attribute
    /// missing, a value outside its type.
    #[error("{at}: not valid {format}: {reason}")]
    Schema {
        at: Box<Location>,
        /// `SSD`, `SSV` or `SSM`.
        format: &'static str,
        reason: String,
    },
    #[error("{at}: {what} is not supported")]
    Unsupported { at: Box<Location>, what: String },
    #[error("{at}: component {component:?} has no source: an FMU is needed to run it")]
    NoSource {
        at: Box<Location>,
        component: String,
    },
    #[error("{at}: component {component:?}: FMU {source_uri:?} not found ({looked_for})")]
    FmuMissing {
        at: Box<Location>,
        component: String,
        source_uri: String,
        looked_for: String,
    },
    #[error("{at}: {source_uri:?} not found ({looked_for})")]
    ResourceMissing {
        at: Box<Location>,
        source_uri: String,
        looked_for: String,
    },
    #[error("{at}: two elements named {name:?} (the first on line {first_line})")]
    DuplicateElement {
        at: Box<Location>,
        name: String,
        first_line: u32,
    },
    #[error("{at}: {owner} has two connectors named {name:?} (the first on line {first_line})")]
    DuplicateConnector {
        at: Box<Location>,
        owner: String,
        name: String,
        first_line: u32,
    },
    #[error("{at}: no component named {element:?} in system {system:?}")]
    UnknownElement {
        at: Box<Location>,
        element: String,
        system: String,
    },
    #[error("{at}: {owner} has no connector named {connector:?} (it has: {known})")]
    UnknownConnector {
        at: Box<Location>,
        owner: String,
        connector: String,
        /// The connectors the owner has, comma-separated, or "none declared".
        known: String,
    },
    #[error("{at}: {reason}")]
    Direction { at: Box<Location>, reason: String },
    #[error("{at}: input {input} has two sources: {second} here and {first} on line {first_line}")]
    InputWithTwoSources {
        at: Box<Location>,
        input: String,
        first: String,
        second: String,
        first_line: u32,
    },
    #[error("{at}: parameter {name:?} names neither a connector of system {system:?} nor a component in it")]
    ParameterNamesNothing {
        at: Box<Location>,
        name: String,
        system: String,
    },
    #[error("{origin}: parameter {name:?} names no variable of component {component:?}")]
    ParameterNamesNoVariable {
        origin: String,
        component: String,
        name: String,
    },
}
