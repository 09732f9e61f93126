//! The raw zenoh floor: request/reply round trips with nothing of ours in between, over the
//! same kind of session the link uses (express, reliable, blocking, polled FIFO), with the
//! link's message sizes (a state out, a command back). A link tick can not be faster than this.
//!
//! Both sides poll the FIFO and yield the core between polls: zenoh's own threads, which carry
//! the message, may need the very core the waiting thread is on, and a pure spin keeps them off
//! it until the scheduler preempts the spinner (docs/cross-host.md, "Where the link runs").

use std::time::Duration;

use crate::session::{LinkSession, Side};
use crate::{LinkError, LinkSettings};
use imp_bus::clock::monotonic_ns;

/// Bytes of a state message on the link (tag + `StateSample`).
const REQUEST_BYTES: usize = 1 + size_of::<imp_loop_wire::StateSample>();
/// Bytes of a command message on the link (tag + `CommandSample`).
const REPLY_BYTES: usize = 1 + size_of::<imp_loop_wire::CommandSample>();
/// The run the floor's keys carry (it has no bus run).
const FLOOR_RUN: &str = "floor";
/// Round trips before measuring (connection warm-up).
const WARM_UP: usize = 200;

/// Round-trip times of one floor measurement.
#[derive(Debug, Clone)]
pub struct Floor {
    pub round_trips: usize,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub p999_ns: u64,
    pub max_ns: u64,
    pub per_s: f64,
}

impl Floor {
    pub fn json(&self) -> String {
        format!(
            "{{\"round_trips\":{},\"p50_us\":{:.1},\"p99_us\":{:.1},\"p999_us\":{:.1},\"max_us\":{:.1},\"round_trips_per_s\":{:.0}}}",
            self.round_trips,
            self.p50_ns as f64 / 1e3,
            self.p99_ns as f64 / 1e3,
            self.p999_ns as f64 / 1e3,
            self.max_ns as f64 / 1e3,
            self.per_s
        )
    }
}

/// Nearest-rank percentile of sorted values.
fn percentile(sorted: &[u64], fraction: f64) -> u64 {
    let rank = ((fraction * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// The asking side (it sends the state-sized request): `round_trips` measured round trips after
/// a warm-up; waits up to `connect_timeout` for the answering side.
pub fn ask(
    settings: &LinkSettings,
    round_trips: usize,
    connect_timeout: Duration,
) -> Result<Floor, LinkError> {
    let prepared = settings.prepare()?;
    eprintln!("imp-link floor-ask: {}", prepared.security);
    let mut link = LinkSession::open(Side::Near, settings, prepared.config, Some(FLOOR_RUN))?;
    let request = vec![0u8; REQUEST_BYTES];
    // Until the answering side replies at all.
    let deadline_ns = monotonic_ns() + connect_timeout.as_nanos() as u64;
    loop {
        link.put_raw(request.clone())?;
        if wait_reply(&mut link, Duration::from_millis(100))? {
            break;
        }
        if monotonic_ns() > deadline_ns {
            return Err(LinkError::Timeout(format!(
                "{}: no reply within {connect_timeout:?}",
                link.description()
            )));
        }
    }
    let mut rtt_ns = Vec::with_capacity(round_trips);
    let began = monotonic_ns();
    for i in 0..WARM_UP + round_trips {
        let sent = monotonic_ns();
        link.put_raw(request.clone())?;
        if !wait_reply(&mut link, Duration::from_secs(1))? {
            return Err(LinkError::Timeout(format!(
                "{}: round trip {i} got no reply within 1 s",
                link.description()
            )));
        }
        if i >= WARM_UP {
            rtt_ns.push(monotonic_ns() - sent);
        }
    }
    let elapsed_s = (monotonic_ns() - began) as f64 * 1e-9;
    link.put_raw(Vec::new())?; // tells the answering side to stop
    link.close();
    rtt_ns.sort_unstable();
    Ok(Floor {
        round_trips,
        p50_ns: percentile(&rtt_ns, 0.5),
        p99_ns: percentile(&rtt_ns, 0.99),
        p999_ns: percentile(&rtt_ns, 0.999),
        max_ns: *rtt_ns.last().unwrap_or(&0),
        per_s: (WARM_UP + round_trips) as f64 / elapsed_s,
    })
}

/// Polls for one reply of the answering side, yielding between polls; `false` on timeout.
fn wait_reply(link: &mut LinkSession, timeout: Duration) -> Result<bool, LinkError> {
    let deadline_ns = monotonic_ns() + timeout.as_nanos() as u64;
    while monotonic_ns() < deadline_ns {
        if link.try_receive_raw()?.is_some() {
            return Ok(true);
        }
        std::thread::yield_now();
    }
    Ok(false)
}

/// The answering side: replies to every request with a command-sized message until the asker
/// says it is done, or `idle_limit` passes without a request.
pub fn answer(settings: &LinkSettings, idle_limit: Duration) -> Result<usize, LinkError> {
    let prepared = settings.prepare()?;
    eprintln!("imp-link floor-answer: {}", prepared.security);
    let mut link = LinkSession::open(Side::Far, settings, prepared.config, None)?;
    let reply = vec![0u8; REPLY_BYTES];
    let mut answered = 0;
    let mut last_request_ns = monotonic_ns();
    loop {
        match link.try_receive_raw()? {
            Some(bytes) if bytes.is_empty() => break,
            Some(_) => {
                link.put_raw(reply.clone())?;
                answered += 1;
                last_request_ns = monotonic_ns();
            }
            None if monotonic_ns() - last_request_ns > idle_limit.as_nanos() as u64 => {
                return Err(LinkError::Timeout(format!(
                    "{}: no request for {idle_limit:?}",
                    link.description()
                )))
            }
            None => std::thread::yield_now(),
        }
    }
    link.close();
    Ok(answered)
}
