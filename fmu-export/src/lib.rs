//! The IMP plant (imp-plant) as an FMI 3.0 co-simulation FMU: the C interface with FMU-state
//! get/set/serialisation, the model description generated from the plant's configuration
//! types, and the packager that writes `imp_plant.fmu` (docs/fmi.md).

mod ffi;
pub mod instance;
pub mod model_description;
pub mod package;
pub mod variables;
