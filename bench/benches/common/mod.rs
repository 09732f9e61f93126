//! Criterion settings shared by the bench targets.

use std::time::Duration;

use criterion::Criterion;

/// Two shared cores: short, modest runs (each bench file takes well under a minute). No plots:
/// criterion's plotting backend needs system fonts this machine may not have.
pub fn config() -> Criterion {
    Criterion::default()
        .without_plots()
        .sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1))
}
