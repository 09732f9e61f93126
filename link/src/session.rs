//! The zenoh session between the two link processes: keys that carry the run and both sessions'
//! ids ([`LinkSession`]), mutual TLS unless asked otherwise by name ([`Security`]), express puts
//! (never batched), reliable (zenoh's default) and blocking under congestion (lossless like the bus's state and
//! command services), received by polling a FIFO channel, so the per-tick path has no discovery
//! and no wake-up of our own thread. Both sides say [`LinkMessage::Alive`] every
//! [`ALIVE_PERIOD`]; silence for [`LinkSettings::silence_limit`] while the ticks run (for
//! [`SETUP_SILENCE_LIMIT`] before and after) means the other side, its host or the network
//! between them is gone. A process that ends (killed included) closes its TCP connection, and
//! zenoh withdraws its liveliness token at once: that is noticed within a poll, long before
//! the silence limit, which remains for a cut network or a hung host.

use std::path::{Path, PathBuf};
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

use crate::tls::TlsFiles;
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
    /// zenoh endpoints to listen on, e.g. `tls/192.0.2.10:7447`.
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to.
    pub connect: Vec<String>,
    /// Both sides of one link use the same name; keys live under `imp/link/<name>/`.
    pub name: String,
    pub silence_limit: Duration,
    /// How long opening the session waits for the `connect` endpoints to answer.
    pub connect_timeout: Duration,
    /// This host's TLS material (`ca.pem`, `cert.pem`, `key.pem` as `make-certs` writes them);
    /// otherwise the files named in the zenoh config's `transport/link/tls`.
    pub tls_dir: Option<PathBuf>,
    /// Plain TCP, unencrypted and unauthenticated: only when asked for by name.
    pub insecure: bool,
}

/// How the link is protected.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// zenoh's TLS with client certificates: both hosts prove they hold a certificate of the
    /// lab's CA, and everything on the link is encrypted.
    MutualTls {
        files: TlsFiles,
        /// The end of this host's certificate's validity.
        valid_until: String,
    },
    /// `--insecure-link`: plain TCP.
    Insecure,
}

/// What `summary.json` and the start-up line say of an insecure link.
pub const INSECURE_NOTE: &str = "plain TCP (--insecure-link): unencrypted and unauthenticated, \
    anyone who reaches the endpoint can join, read and inject the run's states and commands";

impl std::fmt::Display for Security {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Security::MutualTls { files, valid_until } => write!(
                f,
                "mutual TLS: CA {}, certificate {} (valid until {valid_until})",
                files.ca.display(),
                files.cert.display()
            ),
            Security::Insecure => write!(f, "INSECURE LINK: {INSECURE_NOTE}"),
        }
    }
}

/// A checked zenoh config and how it protects the link.
pub struct Prepared {
    pub config: Config,
    pub security: Security,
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

    /// Mutual TLS unless the settings say `insecure`: every check of the TLS material and the
    /// endpoints happens here, before anything starts.
    pub fn prepare(&self) -> Result<Prepared, LinkError> {
        let mut config = self.zenoh_config()?;
        let security = match (self.tls_files(&config)?, self.insecure) {
            (Some(files), false) => {
                let checked = files.check()?;
                let path = |p: &Path| format!("{:?}", p.display().to_string());
                insert(
                    &mut config,
                    [
                        (TLS_ROOT_CA, path(&files.ca)),
                        (TLS_LISTEN_CERT, path(&files.cert)),
                        (TLS_LISTEN_KEY, path(&files.key)),
                        (TLS_CONNECT_CERT, path(&files.cert)),
                        (TLS_CONNECT_KEY, path(&files.key)),
                        ("transport/link/tls/enable_mtls", "true".into()),
                        ("transport/link/tls/verify_name_on_connect", "true".into()),
                    ],
                )?;
                Security::MutualTls {
                    files,
                    valid_until: checked.valid_until(),
                }
            }
            (None, true) => Security::Insecure,
            (Some(_), true) => {
                return Err(LinkError::BadInput(format!(
                    "{}: --insecure-link together with TLS material: choose one",
                    self.describe()
                )))
            }
            (None, false) => {
                return Err(LinkError::BadInput(format!(
                    "{}: no TLS material: give --tls DIR (a host's directory of `imp-link \
                     make-certs`) or transport/link/tls in the zenoh config; plain TCP only \
                     with --insecure-link",
                    self.describe()
                )))
            }
        };
        check_endpoints(&config, &security)?;
        Ok(Prepared { config, security })
    }

    /// Peer mode with the endpoints listed explicitly: no multicast or gossip scouting, so the
    /// two sides find each other only where they are told to.
    fn zenoh_config(&self) -> Result<Config, LinkError> {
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
        insert(&mut config, entries)?;
        Ok(config)
    }

    /// The TLS material: `--tls DIR`, or the files the zenoh config names.
    fn tls_files(&self, config: &Config) -> Result<Option<TlsFiles>, LinkError> {
        if let Some(dir) = &self.tls_dir {
            return Ok(Some(TlsFiles::in_dir(dir)));
        }
        let file = |key: &str| -> Option<PathBuf> {
            let value = config.get_json(key).ok()?;
            serde_json::from_str::<Option<String>>(&value)
                .ok()
                .flatten()
                .map(PathBuf::from)
        };
        let Some(ca) = file(TLS_ROOT_CA) else {
            return Ok(None);
        };
        let named = |cert: &str, key: &str| Some((file(cert)?, file(key)?));
        let (cert, key) = named(TLS_LISTEN_CERT, TLS_LISTEN_KEY)
            .or_else(|| named(TLS_CONNECT_CERT, TLS_CONNECT_KEY))
            .ok_or_else(|| {
                LinkError::BadInput(format!(
                    "zenoh config: {TLS_ROOT_CA} without a certificate and key \
                     ({TLS_LISTEN_CERT} and {TLS_LISTEN_KEY})"
                ))
            })?;
        Ok(Some(TlsFiles { ca, cert, key }))
    }
}

fn insert(
    config: &mut Config,
    entries: impl IntoIterator<Item = (&'static str, String)>,
) -> Result<(), LinkError> {
    for (key, value) in entries {
        config
            .insert_json5(key, &value)
            .map_err(|e| LinkError::BadInput(format!("zenoh config {key} = {value}: {e}")))?;
    }
    Ok(())
}

const TLS_ROOT_CA: &str = "transport/link/tls/root_ca_certificate";
const TLS_LISTEN_CERT: &str = "transport/link/tls/listen_certificate";
const TLS_LISTEN_KEY: &str = "transport/link/tls/listen_private_key";
const TLS_CONNECT_CERT: &str = "transport/link/tls/connect_certificate";
const TLS_CONNECT_KEY: &str = "transport/link/tls/connect_private_key";

/// Every endpoint speaks what the link is: `tls/…` with TLS, `tcp/…` with `--insecure-link`.
/// A `tcp/` endpoint beside the TLS ones would admit anyone.
fn check_endpoints(config: &Config, security: &Security) -> Result<(), LinkError> {
    let (wanted, hint) = match security {
        Security::MutualTls { .. } => (
            "tls/",
            "the link speaks TLS: use tls/HOST:PORT (plain TCP only with --insecure-link)",
        ),
        Security::Insecure => (
            "tcp/",
            "--insecure-link speaks plain TCP: use tcp/HOST:PORT, or TLS material and tls/",
        ),
    };
    for key in ["listen/endpoints", "connect/endpoints"] {
        let value: serde_json::Value = config
            .get_json(key)
            .ok()
            .and_then(|text| serde_json::from_str(&text).ok())
            .unwrap_or_default();
        // A list, or a list per zenoh mode.
        let lists: Vec<&serde_json::Value> = match &value {
            serde_json::Value::Object(modes) => modes.values().collect(),
            other => vec![other],
        };
        for endpoint in lists
            .into_iter()
            .filter_map(serde_json::Value::as_array)
            .flatten()
            .filter_map(serde_json::Value::as_str)
        {
            if !endpoint.starts_with(wanted) {
                return Err(LinkError::BadInput(format!(
                    "endpoint {endpoint} ({key}): {hint}"
                )));
            }
        }
    }
    Ok(())
}

/// The other side this end is bound to: the first one that announced itself on the link's
/// keys. Every sample from another session is dropped, every other session of that side is
/// refused.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Peer {
    run: String,
    zid: String,
}

/// One open link end.
///
/// Keys (all under `imp/link/<name>/<run>/`, `<run>` the near side's run id):
/// * `near/<zid>`, `far/<zid>`: each side's liveliness token, `<zid>` its zenoh session id;
/// * `<from-zid>/<to-zid>`: the messages from one session to the other.
///
/// The near side knows the run; the far side learns it from the first near side's token and
/// binds to that session. Each side then takes messages only from the session it is bound to,
/// and answers every other session of the other side with [`LinkMessage::Refused`].
pub struct LinkSession {
    side: Side,
    description: String,
    /// `imp/link/<name>`.
    prefix: String,
    zid: String,
    /// [`LinkSettings::silence_limit`] while the ticks run.
    loop_silence_limit_ns: u64,
    /// The limit in force: the loop's or [`SETUP_SILENCE_LIMIT`].
    silence_limit_ns: u64,
    peer: Option<Peer>,
    /// The bound session's token was withdrawn: its session ended ([`LinkSession::keep_alive`]
    /// says so, after the messages it sent before have been read).
    peer_closed: bool,
    /// Declared once the run is known (near: at once; far: when bound).
    subscriber: Option<Subscriber<FifoChannelHandler<Sample>>>,
    /// Withdrawn by zenoh when this process's session ends.
    token: Option<LivelinessToken>,
    /// Declared when bound.
    publisher: Option<Publisher<'static>>,
    /// The other side's tokens: appear when a session connects, are withdrawn when it ends.
    peer_tokens: Subscriber<FifoChannelHandler<Sample>>,
    /// Keys of samples already reported as dropped (each is reported once).
    ignored: std::collections::HashSet<String>,
    /// `None` until the other side first speaks: silence counts only from then on.
    last_heard_ns: Option<u64>,
    /// Smallest `receipt here − sent_ns there` of the other side's alive messages.
    min_clock_offset_ns: Option<i64>,
    next_alive_ns: u64,
    // Declared last: dropped after the publisher and subscribers that use it.
    session: Session,
}

impl LinkSession {
    /// Opens this side's session; `run` is the run this link carries (the near side's run id),
    /// `None` on the far side, which learns it from the near side.
    pub fn open(
        side: Side,
        settings: &LinkSettings,
        config: Config,
        run: Option<&str>,
    ) -> Result<LinkSession, LinkError> {
        let session = zenoh::open(config)
            .wait()
            .map_err(|e| failed("open session", e))?;
        let prefix = format!("imp/link/{}", settings.name);
        let token_run = run.unwrap_or("*");
        let peer_tokens = session
            .liveliness()
            .declare_subscriber(format!("{prefix}/{token_run}/{}/*", side.other().as_str()))
            .history(true)
            .wait()
            .map_err(|e| failed("declare liveliness subscriber", e))?;
        let now = monotonic_ns();
        let mut link = LinkSession {
            side,
            description: settings.describe(),
            zid: session.zid().to_string(),
            prefix,
            loop_silence_limit_ns: settings.silence_limit.as_nanos() as u64,
            silence_limit_ns: SETUP_SILENCE_LIMIT.as_nanos() as u64,
            peer: None,
            peer_closed: false,
            subscriber: None,
            token: None,
            publisher: None,
            peer_tokens,
            ignored: Default::default(),
            last_heard_ns: None,
            min_clock_offset_ns: None,
            next_alive_ns: now,
            session,
        };
        if let Some(run) = run {
            link.join_run(run)?;
        }
        Ok(link)
    }

    /// Subscribes to the messages for this session in `run` and announces it there (in this
    /// order, so the other side, which binds on the announcement, finds the subscriber).
    fn join_run(&mut self, run: &str) -> Result<(), LinkError> {
        let subscriber = self
            .session
            .declare_subscriber(format!("{}/{run}/*/{}", self.prefix, self.zid))
            .wait()
            .map_err(|e| failed("declare subscriber", e))?;
        let token = self
            .session
            .liveliness()
            .declare_token(format!(
                "{}/{run}/{}/{}",
                self.prefix,
                self.side.as_str(),
                self.zid
            ))
            .wait()
            .map_err(|e| failed("declare liveliness token", e))?;
        self.subscriber = Some(subscriber);
        self.token = Some(token);
        Ok(())
    }

    /// `zenoh link "name" (endpoints)`.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// This session's zenoh id, as it appears in the link's keys.
    pub fn zid(&self) -> &str {
        &self.zid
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
        match message {
            LinkMessage::Alive { sent_ns } => {
                let offset = monotonic_ns().wrapping_sub(sent_ns) as i64;
                self.min_clock_offset_ns =
                    Some(self.min_clock_offset_ns.map_or(offset, |m| m.min(offset)));
            }
            LinkMessage::Refused(why) => {
                return Err(LinkError::Refused {
                    link: self.description.clone(),
                    side: self.side.other().as_str(),
                    why,
                })
            }
            _ => {}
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

    /// One put of `bytes` to the session this end is bound to (the raw floor uses it directly);
    /// before it is bound there is nobody to send to, and the put goes nowhere, as a put
    /// without a subscriber does.
    pub(crate) fn put_raw(&self, bytes: Vec<u8>) -> Result<(), LinkError> {
        let Some(publisher) = &self.publisher else {
            return Ok(());
        };
        publisher
            .put(bytes)
            .wait()
            .map_err(|e| LinkError::Zenoh(format!("put on {}: {e}", self.description)))
    }

    /// The next payload from the other side, if one has arrived.
    pub(crate) fn try_receive_raw(&mut self) -> Result<Option<Vec<u8>>, LinkError> {
        self.receive_raw_within(Duration::ZERO)
    }

    /// The next payload from the session this end is bound to, waiting up to `timeout` for it;
    /// samples from any other session are dropped (reported once per key).
    fn receive_raw_within(&mut self, timeout: Duration) -> Result<Option<Vec<u8>>, LinkError> {
        self.watch_peers()?;
        let deadline_ns = monotonic_ns() + timeout.as_nanos() as u64;
        loop {
            let Some(subscriber) = &self.subscriber else {
                return Ok(None);
            };
            let wait = Duration::from_nanos(deadline_ns.saturating_sub(monotonic_ns()));
            let sample = match wait.is_zero() {
                true => subscriber.try_recv(),
                false => subscriber.recv_timeout(wait),
            }
            .map_err(|e| LinkError::Zenoh(format!("receive on {}: {e}", self.description)))?;
            let Some(sample) = sample else {
                return Ok(None);
            };
            // A session that announced itself while this one waited: bind before judging.
            self.watch_peers()?;
            let bytes = sample.payload().to_bytes().into_owned();
            let sender = sample
                .key_expr()
                .as_str()
                .rsplit('/')
                .nth(1)
                .unwrap_or_default();
            let from_peer = self.peer.as_ref().is_some_and(|peer| peer.zid == sender);
            // A refusal counts from anyone while this end is not bound yet.
            let refusal = self.peer.is_none()
                && matches!(LinkMessage::decode(&bytes), Some(LinkMessage::Refused(_)));
            if from_peer || refusal {
                self.last_heard_ns = Some(monotonic_ns());
                return Ok(Some(bytes));
            }
            self.report_ignored(sample.key_expr().as_str());
        }
    }

    fn report_ignored(&mut self, key: &str) {
        if self.ignored.insert(key.to_string()) {
            let bound = match &self.peer {
                Some(peer) => format!(
                    "the {} side {} it is bound to",
                    self.side.other().as_str(),
                    peer.zid
                ),
                None => format!(
                    "a {} side it is bound to (none yet)",
                    self.side.other().as_str()
                ),
            };
            self.say(format_args!("ignoring samples on {key}: not from {bound}"));
        }
    }

    /// Binds to the first session of the other side that announces itself, refuses every later
    /// one, and notices when the bound one ends.
    fn watch_peers(&mut self) -> Result<(), LinkError> {
        while let Some(change) = self
            .peer_tokens
            .try_recv()
            .map_err(|e| LinkError::Zenoh(format!("liveliness on {}: {e}", self.description)))?
        {
            // `<prefix>/<run>/<side>/<zid>`
            let key = change.key_expr().as_str();
            let mut chunks = key.rsplit('/');
            let (Some(zid), Some(_), Some(run)) = (chunks.next(), chunks.next(), chunks.next())
            else {
                continue;
            };
            let announced = Peer {
                run: run.to_string(),
                zid: zid.to_string(),
            };
            match (&self.peer, change.kind()) {
                (Some(peer), SampleKind::Delete) if *peer == announced => self.peer_closed = true,
                (_, SampleKind::Delete) => {}
                (None, SampleKind::Put) => self.bind(announced)?,
                (Some(peer), SampleKind::Put) if *peer == announced => {}
                (Some(peer), SampleKind::Put) => {
                    let why = format!(
                        "run {} of link {:?} is bound to the {} side {} already (one {} side per run)",
                        peer.run,
                        self.prefix,
                        self.side.other().as_str(),
                        peer.zid,
                        self.side.other().as_str()
                    );
                    self.say(format_args!(
                        "refused the {} side {} of run {}: {why}",
                        self.side.other().as_str(),
                        announced.zid,
                        announced.run
                    ));
                    self.session
                        .put(
                            self.message_key(&announced),
                            LinkMessage::Refused(why).encode(),
                        )
                        .wait()
                        .map_err(|e| failed("put refusal", e))?;
                }
            }
        }
        Ok(())
    }

    /// One line on stderr about the link's sessions.
    fn say(&self, what: std::fmt::Arguments) {
        eprintln!(
            "imp-link {}: {}: {what}",
            self.side.as_str(),
            self.description
        );
    }

    /// The key of this session's messages to `to`.
    fn message_key(&self, to: &Peer) -> String {
        format!("{}/{}/{}/{}", self.prefix, to.run, self.zid, to.zid)
    }

    fn bind(&mut self, peer: Peer) -> Result<(), LinkError> {
        if self.subscriber.is_none() {
            self.join_run(&peer.run)?;
        }
        let publisher = self
            .session
            .declare_publisher(self.message_key(&peer))
            .express(true)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::RealTime)
            .wait()
            .map_err(|e| failed("declare publisher", e))?;
        self.say(format_args!(
            "bound to the {} side {} of run {}",
            self.side.other().as_str(),
            peer.zid,
            peer.run
        ));
        self.publisher = Some(publisher);
        self.peer = Some(peer);
        Ok(())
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
        self.watch_peers()?;
        if self.peer_closed {
            return Err(LinkError::Closed {
                link: self.description.clone(),
                side: self.side.other().as_str(),
            });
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
            token,
            peer_tokens,
            session,
            ..
        } = self;
        drop((publisher, subscriber, token, peer_tokens));
        let closing = std::thread::spawn(move || session.close().wait());
        let deadline = std::time::Instant::now() + Duration::from_millis(500);
        while !closing.is_finished() && std::time::Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

fn failed(what: &str, e: zenoh::Error) -> LinkError {
    LinkError::Zenoh(format!("{what}: {e}"))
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
            tls_dir: None,
            insecure: false,
        }
    }

    fn get(config: &Config, key: &str) -> String {
        config.get_json(key).unwrap()
    }

    #[test]
    fn shipped_configs_list_tls_endpoints_and_their_material_and_never_scout() {
        for (file, key, host) in [
            ("host-a.json5", "listen/endpoints", "host-a"),
            ("host-b.json5", "connect/endpoints", "host-b"),
        ] {
            let link = settings(Some(file), &[], &[]);
            let config = link.zenoh_config().unwrap();
            assert!(get(&config, key).contains("tls/192.0.2.10:7447"), "{file}");
            assert_eq!(get(&config, "scouting/multicast/enabled"), "false");
            assert_eq!(get(&config, "scouting/gossip/enabled"), "false");
            assert_eq!(get(&config, "mode"), "\"peer\"");
            assert_eq!(get(&config, "transport/link/tls/enable_mtls"), "true");
            let dir = Path::new("lab-certs").join(host);
            assert_eq!(
                link.tls_files(&config).unwrap(),
                Some(TlsFiles::in_dir(&dir)),
                "{file}"
            );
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

    fn bad_input(link: &LinkSettings) -> String {
        match link.prepare() {
            Err(LinkError::BadInput(message)) => message,
            Err(other) => panic!("not bad input: {other}"),
            Ok(_) => panic!("accepted"),
        }
    }

    #[test]
    fn plain_tcp_only_by_name_and_never_beside_tls() {
        let plain = settings(None, &["tcp/127.0.0.1:7000"], &[]);
        assert!(bad_input(&plain).contains("no TLS material"));
        let insecure = LinkSettings {
            insecure: true,
            ..plain.clone()
        };
        assert_eq!(insecure.prepare().unwrap().security, Security::Insecure);
        let insecure_tls = LinkSettings {
            listen: vec!["tls/127.0.0.1:7000".into()],
            ..insecure
        };
        assert!(bad_input(&insecure_tls).contains("endpoint tls/127.0.0.1:7000"));
    }
}
