//! Plant tooling on top of the plant library: the steady-state pump maps of Figs. 6.7-6.16,
//! drawn from the eq. 3.29-3.32 model and the Appendix B measurements. The §6.2 fit they draw
//! is the plant library's own (`imp_plant::identification`).

mod pump_maps;
mod pump_sweeps;

pub use pump_maps::pump_maps;
