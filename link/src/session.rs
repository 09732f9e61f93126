//! The zenoh session between the two link processes: one key per direction, express puts
//! (never batched), reliable (zenoh's default) and blocking under congestion (lossless like the bus's state and
//! command services), received by polling a FIFO channel, so the per-tick path has no discovery
//! and no wake-up of our own thread. Both sides say [`LinkMessage::Alive`] every
//! [`ALIVE_PERIOD`]; silence for [`LinkSettings::silence_limit`] while the ticks run (for
//! [`SETUP_SILENCE_LIMIT`] before and after) means the other side, its host or the network
//! between them is gone. A process that ends (killed included) closes its TCP connection, and
//! zenoh withdraws its liveliness token at once: that is noticed within a poll, long before
//! the silence limit, which remains for a cut network or a hung host.

use std::path::PathBuf;
use std::time::Duration;

use imp_bus::clock::monotonic_ns;
use imp_bus::WaitStrategy;
use imp_schemas::Pacing;
use zenoh::handlers::FifoChannelHandler;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::{Sample, SampleKind};
use zenoh::{Config, Session, Wait};

use crate::wire::LinkMessage;
use crate::LinkError;

/// Each side sends at least one message this often.
pub const ALIVE_PERIOD: Duration = Duration::from_millis(10);

/// The default silence after which the other side counts as gone: six missed alive messages,
/// inside the orchestrator's 100 ms stall timeout, above the scheduling gaps of a loaded
/// 2-core machine while samples flow every tick (outside the loop [`SETUP_SILENCE_LIMIT`] holds).
pub const DEFAULT_SILENCE_LIMIT: Duration = Duration::from_millis(60);

/// The silence limit outside the tick loop (admission, Start, Stop and exit), where nothing is
/// time critical and creating ports or a process exit may take tens of milliseconds: the bus's
/// own limit for a silent orchestrator.
pub const SETUP_SILENCE_LIMIT: Duration = imp_bus::ORCHESTRATOR_SILENCE_LIMIT;

/// While a side's next input is due from the link and [`link_wait`] blocks, it blocks at most
/// this long per pass, then keeps the link alive and looks again.
pub const LINK_WAIT: Duration = Duration::from_millis(1);

/// How long to block on the link per pass while the next input is due from there; zero means
/// poll it with the wait strategy. In afap the loop never idles and its processes have work in
/// turn: a side spinning through a network round trip takes a core from the ones that work. In
/// realtime the loop idles most of each period, and spinning through the short round trip saves
/// a wake-up (docs/cross-host.md, "Where the link runs"). `spin` always polls, `event` always
/// blocks.
pub fn link_wait(strategy: WaitStrategy, pacing: Pacing) -> Duration {
    match (strategy, pacing) {
        (WaitStrategy::Spin, _) => Duration::ZERO,
        (WaitStrategy::Event, _) | (_, Pacing::Afap) => LINK_WAIT,
        (WaitStrategy::SpinYield | WaitStrategy::SleepSpin, Pacing::Realtime) => Duration::ZERO,
    }
}

/// Which end of the link this process is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Beside the orchestrator: the stand-in that joins the run.
    Near,
    /// On the other host: hosts the real participant.
    Far,
}

impl Side {
    fn key(self) -> &'static str {
        match self {
            Side::Near => "to-near",
            Side::Far => "to-far",
        }
    }

    fn other(self) -> Side {
        match self {
            Side::Near => Side::Far,
            Side::Far => Side::Near,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Side::Near => "near",
            Side::Far => "far",
        }
    }
}

/// How to reach the other side.
#[derive(Debug, Clone)]
pub struct LinkSettings {
    /// A zenoh config file (JSON5); endpoints below are added to it.
    pub zenoh_config: Option<PathBuf>,
    /// zenoh endpoints to listen on, e.g. `tcp/192.0.2.10:7447`.
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to.
    pub connect: Vec<String>,
    /// Both sides of one link use the same name; keys live under `imp/link/<name>/`.
    pub name: String,
    pub silence_limit: Duration,
    /// How long opening the session waits for the `connect` endpoints to answer.
    pub connect_timeout: Duration,
}

impl LinkSettings {
    /// The endpoints, for messages that must name the link.
    pub fn describe(&self) -> String {
        let endpoints: Vec<&str> = self
            .listen
            .iter()
            .chain(&self.connect)
            .map(String::as_str)
            .collect();
        format!("zenoh link {:?} ({})", self.name, endpoints.join(", "))
    }

    /// Peer mode with the endpoints listed explicitly: no multicast or gossip scouting, so the
    /// two sides find each other only where they are told to.
    pub fn zenoh_config(&self) -> Result<Config, LinkError> {
        let mut config = match &self.zenoh_config {
            Some(path) => Config::from_file(path).map_err(|e| {
                LinkError::BadInput(format!("zenoh config {}: {e}", path.display()))
            })?,
            None => Config::default(),
        };
        let json = |value: &Vec<String>| {
            format!(
                "[{}]",
                value
                    .iter()
                    .map(|e| format!("{e:?}"))
                    .collect::<Vec<_>>()
                    .join(",")
            )
        };
        let mut entries = vec![
            ("mode", "\"peer\"".to_string()),
            ("scouting/multicast/enabled", "false".into()),
            ("scouting/gossip/enabled", "false".into()),
            // The other side may start later: retry quickly, give up after the connect timeout.
            (
                "connect/timeout_ms",
                self.connect_timeout.as_millis().to_string(),
            ),
            ("connect/exit_on_failure", "true".into()),
            (
                "connect/retry",
                "{period_init_ms: 100, period_max_ms: 500, period_increase_factor: 2}".into(),
            ),
        ];
        if !self.listen.is_empty() || self.zenoh_config.is_none() {
            entries.push(("listen/endpoints", json(&self.listen)));
        }
        if !self.connect.is_empty() {
            entries.push(("connect/endpoints", json(&self.connect)));
        }
        for (key, value) in entries {
            config
                .insert_json5(key, &value)
                .map_err(|e| LinkError::BadInput(format!("zenoh config {key} = {value}: {e}")))?;
        }
        Ok(config)
    }
}

/// One open link end.
pub struct LinkSession {
    side: Side,
    description: String,
    /// [`LinkSettings::silence_limit`] while the ticks run.
    loop_silence_limit_ns: u64,
    /// The limit in force: the loop's or [`SETUP_SILENCE_LIMIT`].
    silence_limit_ns: u64,
    publisher: Publisher<'static>,
    subscriber: Subscriber<FifoChannelHandler<Sample>>,
    /// Withdrawn by zenoh when this process's session ends.
    _token: LivelinessToken,
    /// The other side's token: appears when it connects, is withdrawn when its session ends.
    other_token: Subscriber<FifoChannelHandler<Sample>>,
    /// `None` until the other side first speaks: silence counts only from then on.
    last_heard_ns: Option<u64>,
    /// Smallest `receipt here − sent_ns there` of the other side's alive messages.
    min_clock_offset_ns: Option<i64>,
    next_alive_ns: u64,
    // Declared last: dropped after the publisher and subscriber that use it.
    session: Session,
}

impl LinkSession {
    pub fn open(side: Side, settings: &LinkSettings) -> Result<LinkSession, LinkError> {
        let description = settings.describe();
        let failed = |what: &str, e: zenoh::Error| LinkError::Zenoh(format!("{what}: {e}"));
        let session = zenoh::open(settings.zenoh_config()?)
            .wait()
            .map_err(|e| failed("open session", e))?;
        let key = |to: Side| format!("imp/link/{}/{}", settings.name, to.key());
        let publisher = session
            .declare_publisher(key(side.other()))
            .express(true)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .wait()
            .map_err(|e| failed("declare publisher", e))?;
        let subscriber = session
            .declare_subscriber(key(side))
            .wait()
            .map_err(|e| failed("declare subscriber", e))?;
        let token_key = |of: Side| format!("imp/link/{}/session/{}", settings.name, of.as_str());
        let token = session
            .liveliness()
            .declare_token(token_key(side))
            .wait()
            .map_err(|e| failed("declare liveliness token", e))?;
        let other_token = session
            .liveliness()
            .declare_subscriber(token_key(side.other()))
            .wait()
            .map_err(|e| failed("declare liveliness subscriber", e))?;
        let now = monotonic_ns();
        Ok(LinkSession {
            side,
            description,
            loop_silence_limit_ns: settings.silence_limit.as_nanos() as u64,
            silence_limit_ns: SETUP_SILENCE_LIMIT.as_nanos() as u64,
            publisher,
            subscriber,
            _token: token,
            other_token,
            last_heard_ns: None,
            min_clock_offset_ns: None,
            next_alive_ns: now,
            session,
        })
    }

    /// `zenoh link "name" (endpoints)`.
    pub fn description(&self) -> &str {
        &self.description
    }

    pub fn send(&mut self, message: &LinkMessage) -> Result<(), LinkError> {
        self.put_raw(message.encode())?;
        self.next_alive_ns = monotonic_ns() + ALIVE_PERIOD.as_nanos() as u64;
        Ok(())
    }

    /// The next message from the other side, if one has arrived (alive messages included).
    pub fn try_receive(&mut self) -> Result<Option<LinkMessage>, LinkError> {
        self.receive_within(Duration::ZERO)
    }

    /// The next message from the other side, waiting up to `timeout` for it: the thread sleeps
    /// until zenoh's receiving thread hands the message over, so a side whose next input comes
    /// from the link leaves the cores to the processes that have work.
    pub fn receive_within(&mut self, timeout: Duration) -> Result<Option<LinkMessage>, LinkError> {
        let Some(bytes) = self.receive_raw_within(timeout)? else {
            return Ok(None);
        };
        let message = LinkMessage::decode(&bytes).ok_or_else(|| {
            LinkError::Protocol(format!(
                "{}: {} bytes that are no link message",
                self.description,
                bytes.len()
            ))
        })?;
        if let LinkMessage::Alive { sent_ns } = message {
            let offset = monotonic_ns().wrapping_sub(sent_ns) as i64;
            self.min_clock_offset_ns =
                Some(self.min_clock_offset_ns.map_or(offset, |m| m.min(offset)));
        }
        Ok(Some(message))
    }

    /// This host's CLOCK_MONOTONIC minus the other side's, as an upper bound: the smallest
    /// `receipt − sent` of `candidate_ns` and the alive messages so far (the true offset plus the
    /// fastest one-way delay among them).
    pub fn clock_offset_ns(&self, candidate_ns: i64) -> i64 {
        self.min_clock_offset_ns
            .map_or(candidate_ns, |m| m.min(candidate_ns))
    }

    /// One put of `bytes` (the raw floor uses it directly).
    pub(crate) fn put_raw(&self, bytes: Vec<u8>) -> Result<(), LinkError> {
        self.publisher
            .put(bytes)
            .wait()
            .map_err(|e| LinkError::Zenoh(format!("put on {}: {e}", self.description)))
    }

    /// The next payload from the other side, if one has arrived.
    pub(crate) fn try_receive_raw(&mut self) -> Result<Option<Vec<u8>>, LinkError> {
        self.receive_raw_within(Duration::ZERO)
    }

    /// The next payload from the other side, waiting up to `timeout` for it.
    fn receive_raw_within(&mut self, timeout: Duration) -> Result<Option<Vec<u8>>, LinkError> {
        let sample = match timeout.is_zero() {
            true => self.subscriber.try_recv(),
            false => self.subscriber.recv_timeout(timeout),
        }
        .map_err(|e| LinkError::Zenoh(format!("receive on {}: {e}", self.description)))?;
        Ok(sample.map(|sample| {
            self.last_heard_ns = Some(monotonic_ns());
            sample.payload().to_bytes().into_owned()
        }))
    }

    /// `true` while the ticks run: the short silence limit applies; otherwise
    /// [`SETUP_SILENCE_LIMIT`].
    pub fn set_ticking(&mut self, ticking: bool) {
        self.silence_limit_ns = match ticking {
            true => self.loop_silence_limit_ns,
            false => SETUP_SILENCE_LIMIT.as_nanos() as u64,
        };
    }

    /// Sends an alive message when one is due, ignoring the other side's silence and a failed
    /// put (for a side that is shutting down and only wants to be heard while it does).
    pub fn say_alive(&mut self) {
        if monotonic_ns() >= self.next_alive_ns {
            let _ = self.send(&LinkMessage::Alive {
                sent_ns: monotonic_ns(),
            });
        }
    }

    /// Sends an alive message when one is due; `Err(Closed)` once the other side's session has
    /// ended, `Err(Silent)` once the other side, after it first spoke, has said nothing for the
    /// silence limit. Cheap enough to call on every poll; call it after draining
    /// [`LinkSession::try_receive`], so the last messages of a side that closed are read first.
    pub fn keep_alive(&mut self) -> Result<(), LinkError> {
        let now = monotonic_ns();
        if now >= self.next_alive_ns {
            self.send(&LinkMessage::Alive { sent_ns: now })?;
        }
        while let Some(change) = self
            .other_token
            .try_recv()
            .map_err(|e| LinkError::Zenoh(format!("liveliness on {}: {e}", self.description)))?
        {
            if change.kind() == SampleKind::Delete {
                return Err(LinkError::Closed {
                    link: self.description.clone(),
                    side: self.side.other().as_str(),
                });
            }
        }
        let silent_ns = self
            .last_heard_ns
            .map_or(0, |heard| now.saturating_sub(heard));
        if silent_ns > self.silence_limit_ns {
            return Err(LinkError::Silent {
                link: self.description.clone(),
                side: self.side.other().as_str(),
                silent_ms: silent_ns / 1_000_000,
            });
        }
        Ok(())
    }

    /// After a failure: leaves the session without zenoh's goodbye, which waits for the other
    /// side; the process is about to exit, and the kernel closes the connection then. Those
    /// watching this process (the orchestrator, the far side's liveliness subscriber) see it gone
    /// at once instead of after a bounded close.
    pub fn abandon(self) {
        std::mem::forget(self);
    }

    /// Closes the session, bounded: a cut network must not hold the process.
    pub fn close(self) {
        let LinkSession {
            publisher,
            subscriber,
            _token,
            other_token,
            session,
            ..
        } = self;
        drop((publisher, subscriber, _token, other_token));
        let closing = std::thread::spawn(move || session.close().wait());
        let deadline = std::time::Instant::now() + Duration::from_millis(500);
        while !closing.is_finished() && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(config: Option<&str>, listen: &[&str], connect: &[&str]) -> LinkSettings {
        LinkSettings {
            zenoh_config: config.map(|name| {
                PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                    .join("zenoh")
                    .join(name)
            }),
            listen: listen.iter().map(|e| e.to_string()).collect(),
            connect: connect.iter().map(|e| e.to_string()).collect(),
            name: "t".into(),
            silence_limit: DEFAULT_SILENCE_LIMIT,
            connect_timeout: Duration::from_secs(1),
        }
    }

    fn get(config: &Config, key: &str) -> String {
        config.get_json(key).unwrap()
    }

    #[test]
    fn shipped_configs_list_endpoints_and_never_scout() {
        for (file, key) in [
            ("host-a.json5", "listen/endpoints"),
            ("host-b.json5", "connect/endpoints"),
        ] {
            let config = settings(Some(file), &[], &[]).zenoh_config().unwrap();
            assert!(get(&config, key).contains("tcp/192.0.2.10:7447"), "{file}");
            assert_eq!(get(&config, "scouting/multicast/enabled"), "false");
            assert_eq!(get(&config, "scouting/gossip/enabled"), "false");
            assert_eq!(get(&config, "mode"), "\"peer\"");
        }
    }

    #[test]
    fn only_afap_or_event_blocks_on_the_link() {
        use Pacing::{Afap, Realtime};
        for strategy in WaitStrategy::ALL {
            let blocks = |pacing| !link_wait(strategy, pacing).is_zero();
            let expected = match strategy {
                WaitStrategy::Spin => (false, false),
                WaitStrategy::Event => (true, true),
                WaitStrategy::SpinYield | WaitStrategy::SleepSpin => (true, false),
            };
            assert_eq!((blocks(Afap), blocks(Realtime)), expected, "{strategy}");
        }
    }

    #[test]
    fn command_line_endpoints_replace_the_defaults() {
        let config = settings(None, &[], &["tcp/127.0.0.1:7000"])
            .zenoh_config()
            .unwrap();
        assert_eq!(get(&config, "listen/endpoints"), "[]");
        assert!(get(&config, "connect/endpoints").contains("tcp/127.0.0.1:7000"));
        assert_eq!(get(&config, "scouting/multicast/enabled"), "false");
        let bad = settings(None, &["no-such-protocol"], &[]).zenoh_config();
        assert!(matches!(bad, Err(LinkError::BadInput(_))));
    }
}
