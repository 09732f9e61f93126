//! Joining a run, for either wire: wait until the run's services exist, ask until the
//! orchestrator's verdict arrives, and notice SIGINT/SIGTERM while waiting.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::prelude::*;
use imp_schemas::{Verdict, HELLO_MAGIC};

use crate::clock::monotonic_ns;
use crate::orchestrator_watch::OrchestratorWatch;
use crate::services::PubSub;
use crate::{signals, BusError, RunId};

/// Control traffic, the watchdog and signals are checked this often while waiting.
pub const HOUSEKEEPING_PERIOD_NS: u64 = 1_000_000;
/// A participant re-sends its hello or join this often until it gets a verdict.
const ASK_RETRY: Duration = Duration::from_millis(200);

/// Tries `open` every 10 ms until the services of `run` exist, or until `deadline_ns` (then a
/// timeout naming `timeout` and the last error).
pub fn open_when_run_appears<T>(
    run: &RunId,
    deadline_ns: u64,
    timeout: Duration,
    mut open: impl FnMut() -> Result<T, BusError>,
) -> Result<T, BusError> {
    loop {
        match open() {
            Ok(services) => return Ok(services),
            Err(e) if monotonic_ns() >= deadline_ns => {
                return Err(BusError::Timeout(format!(
                    "run {run} did not appear within {timeout:?} ({e})"
                )))
            }
            Err(_) => pause(Duration::from_millis(10))?,
        }
    }
}

/// Sends `ask` on `asks` (a hello, a system participant's join) until the orchestrator's
/// [`Verdict`] for `nonce` arrives on `verdicts`, or until `deadline_ns` (then a timeout saying
/// `late()`). An orchestrator that dies meanwhile (its node, the verdict's publisher, is dead)
/// ends the wait at once.
pub fn ask_until_verdict<T: Debug + Copy + ZeroCopySend + 'static>(
    asks: &PubSub<T>,
    verdicts: &PubSub<Verdict>,
    ask: T,
    nonce: u64,
    deadline_ns: u64,
    late: impl FnOnce() -> String,
) -> Result<Verdict, BusError> {
    let subscriber = verdicts
        .subscriber_builder()
        .create()
        .map_err(|e| BusError::iceoryx("verdict subscriber", e))?;
    let publisher = asks
        .publisher_builder()
        .create()
        .map_err(|e| BusError::iceoryx("handshake publisher", e))?;
    let mut orchestrator = OrchestratorWatch::new(verdicts, monotonic_ns());
    let mut next_ask_ns = 0;
    loop {
        let now = monotonic_ns();
        orchestrator.find_publisher(verdicts);
        orchestrator.check_alive(now)?;
        if now >= next_ask_ns {
            publisher
                .send_copy(ask)
                .map_err(|e| BusError::iceoryx("send handshake", e))?;
            next_ask_ns = now + ASK_RETRY.as_nanos() as u64;
        }
        while let Some(verdict) = subscriber
            .receive()
            .map_err(|e| BusError::iceoryx("receive verdict", e))?
        {
            if verdict.magic == HELLO_MAGIC && verdict.nonce == nonce {
                return Ok(*verdict);
            }
        }
        if now >= deadline_ns {
            return Err(BusError::Timeout(late()));
        }
        pause(Duration::from_millis(1))?;
    }
}

/// `Err(Terminated)` once SIGINT or SIGTERM has arrived.
pub fn terminated() -> Result<(), BusError> {
    signals::termination_signal().map_or(Ok(()), |signal| Err(BusError::Terminated(signal)))
}

/// Sleeps, then reports a termination signal that arrived meanwhile.
pub fn pause(period: Duration) -> Result<(), BusError> {
    std::thread::sleep(period);
    terminated()
}
