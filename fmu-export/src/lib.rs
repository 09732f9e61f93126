//! The IMP plant (imp-plant) as an FMI 3.0 and FMI 2.0 co-simulation FMU: one instance in safe
//! Rust with FMU-state get/set/serialisation, the C interface of each version over it (one
//! shared library exports both), the model description generated from the plant's
//! configuration types, and the packager that writes `imp_plant.fmu` (docs/fmi.md).

mod ffi;
pub mod instance;
pub mod model_description;
pub mod package;
pub mod variables;
