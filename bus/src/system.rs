//! A system of participants on the bus (docs/protocol.md, section "Systems on the bus").
//!
//! The orchestrator is the master: per participant it creates two services of f64 slices with a
//! [`SystemHeader`], `system/<name>/inputs` (orchestrator -> participant) and
//! `system/<name>/outputs` (participant -> orchestrator). A participant joins with its port list
//! ([`SystemJoin`], answered by a `Verdict`), then answers every inputs sample with one outputs
//! sample until a Stop: the step order of the master algorithm is the order in which the
//! orchestrator sends inputs. Samples are loaned from shared memory (zero copy); nothing is
//! allocated per tick.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError;
use iceoryx2::service::port_factory::publish_subscribe;
use imp_schemas::{
    Pacing, SystemHeader, SystemJoin, Verdict, SYSTEM_FLAG_FINAL, SYSTEM_FLAG_PUBLISH,
    SYSTEM_FLAG_STOP,
};

use crate::clock::monotonic_ns;
use crate::join::{ask_until_verdict, open_when_run_appears, terminated, HOUSEKEEPING_PERIOD_NS};
use crate::orchestrator_watch::{OrchestratorWatch, LIVENESS_CHECK_PERIOD};
use crate::services::{pubsub, run_id_in_use, Access, PubSub, PubSubQos};
use crate::wait::{WaitSettings, Waiter};
use crate::{signals, BusError, Channel, RunId, SeatDirection, ORCHESTRATOR_SILENCE_LIMIT};

/// One direction of one participant: f64 values behind a [`SystemHeader`].
pub type SeatService = publish_subscribe::PortFactory<ipc::Service, [f64], SystemHeader>;
pub type SeatPublisher = Publisher<ipc::Service, [f64], SystemHeader>;
pub type SeatSubscriber = Subscriber<ipc::Service, [f64], SystemHeader>;

/// At most this many participants may join one system run (refused ones included).
pub const MAX_SYSTEM_PARTICIPANTS: usize = 16;

/// The fewest processes that poll while a participant waits for its inputs, in a system of two
/// participants: both and the orchestrator (a participant does not learn the system's size).
const POLLING_PROCESSES_AT_LEAST: usize = 3;

/// Depth of every seat buffer: lock-step keeps at most one sample in flight each way, plus a
/// Stop behind the last inputs sample.
const SEAT_BUFFER_SAMPLES: usize = 4;

const JOIN_QOS: PubSubQos = PubSubQos {
    publishers: MAX_SYSTEM_PARTICIPANTS,
    subscribers: 1,
    buffer: 2 * MAX_SYSTEM_PARTICIPANTS,
    safe_overflow: true,
};
const VERDICT_QOS: PubSubQos = PubSubQos {
    publishers: 1,
    subscribers: MAX_SYSTEM_PARTICIPANTS,
    buffer: 2 * MAX_SYSTEM_PARTICIPANTS,
    safe_overflow: true,
};

/// The join handshake of a system run: `system_join` and `system_verdict`.
pub struct JoinServices {
    pub join: PubSub<SystemJoin>,
    pub verdict: PubSub<Verdict>,
}

impl JoinServices {
    pub fn new(node: &Node<ipc::Service>, run: &RunId, access: Access) -> Result<Self, BusError> {
        Ok(JoinServices {
            join: pubsub(node, run, Channel::SystemJoin.as_str(), access, &JOIN_QOS)?,
            verdict: pubsub(
                node,
                run,
                Channel::SystemVerdict.as_str(),
                access,
                &VERDICT_QOS,
            )?,
        })
    }
}

/// One participant's two services.
pub struct SeatServices {
    pub inputs: SeatService,
    pub outputs: SeatService,
}

impl SeatServices {
    /// Created by the orchestrator before any participant joins; opened by the participant.
    pub fn new(
        node: &Node<ipc::Service>,
        run: &RunId,
        participant: &str,
        access: Access,
    ) -> Result<Self, BusError> {
        let service = |direction| {
            let name = run.seat_service_name(participant, direction)?;
            let text = run.seat_service_name_text(participant, direction);
            let builder = node
                .service_builder(&name)
                .publish_subscribe::<[f64]>()
                .user_header::<SystemHeader>();
            match access {
                Access::Open => builder
                    .open()
                    .map_err(|e| BusError::iceoryx(format!("open service {text}"), e)),
                Access::Create => builder
                    .max_publishers(1)
                    .max_subscribers(1)
                    .max_nodes(2)
                    .subscriber_max_buffer_size(SEAT_BUFFER_SAMPLES)
                    .history_size(0)
                    .enable_safe_overflow(false)
                    .create()
                    .map_err(|e| match e {
                        PublishSubscribeCreateError::AlreadyExists => run_id_in_use(run, &name),
                        e => BusError::iceoryx(format!("create service {text}"), e),
                    }),
            }
        };
        Ok(SeatServices {
            inputs: service(SeatDirection::Inputs)?,
            outputs: service(SeatDirection::Outputs)?,
        })
    }
}

/// A lossless publisher of `len` values per sample (at least one slot, so that a participant
/// without inputs or outputs still has a sample to send): when the reader's buffer is full it
/// waits, but gives up after `give_up_after` or at SIGINT/SIGTERM.
pub fn seat_publisher(
    service: &SeatService,
    len: usize,
    give_up_after: Duration,
) -> Result<SeatPublisher, BusError> {
    service
        .publisher_builder()
        .initial_max_slice_len(len.max(1))
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(move |info| {
            if info.elapsed_time < give_up_after && signals::termination_signal().is_none() {
                BackpressureAction::Retry
            } else {
                BackpressureAction::DiscardDataAndFail
            }
        })
        .create()
        .map_err(|e| BusError::iceoryx(format!("publisher on {}", service.name()), e))
}

pub fn seat_subscriber(service: &SeatService) -> Result<SeatSubscriber, BusError> {
    service
        .subscriber_builder()
        .buffer_size(SEAT_BUFFER_SAMPLES)
        .create()
        .map_err(|e| BusError::iceoryx(format!("subscriber on {}", service.name()), e))
}

/// Sends one sample of `values` with `header` (its `sent_ns` stamped now), loaned from shared
/// memory.
pub fn send_values(
    publisher: &SeatPublisher,
    mut header: SystemHeader,
    values: &[f64],
) -> Result<(), BusError> {
    let mut sample = publisher
        .loan_slice_uninit(values.len())
        .map_err(|e| BusError::iceoryx("loan", e))?;
    header.sent_ns = monotonic_ns();
    *sample.user_header_mut() = header;
    sample
        .write_from_slice(values)
        .send()
        .map_err(|e| BusError::iceoryx("send (the reader is gone or stopped draining)", e))?;
    Ok(())
}

/// What one inputs sample asks of a participant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request<'a> {
    /// Write the outputs without feedthrough of `tick` (the first sample of a run).
    Publish { tick: u64 },
    /// Read `inputs`, write the outputs with feedthrough of `tick` and advance one bus step;
    /// then, unless this was the last tick, write the outputs without feedthrough of
    /// `tick + 1`.
    Step {
        tick: u64,
        inputs: &'a [f64],
        last: bool,
    },
}

impl Request<'_> {
    /// The flags of the inputs sample that asked it.
    pub fn flags(&self) -> u32 {
        match self {
            Request::Publish { .. } => SYSTEM_FLAG_PUBLISH,
            Request::Step { last: true, .. } => SYSTEM_FLAG_FINAL,
            Request::Step { last: false, .. } => 0,
        }
    }

    pub fn tick(&self) -> u64 {
        match self {
            Request::Publish { tick } | Request::Step { tick, .. } => *tick,
        }
    }
}

/// What a participant does with its requests ([`SystemParticipant::serve_with`]).
pub trait Answer {
    /// Writes the outputs for `request`. `Some(step_ns)`: the step took this long where it
    /// ran (a relay reports its remote participant's); `None`: measured here.
    fn answer(&mut self, request: Request, outputs: &mut [f64]) -> Result<Option<u64>, String>;

    /// Called about once a millisecond while the next inputs are due: a relay keeps its link
    /// alive and notices its loss here.
    fn idle(&mut self) -> Result<(), String> {
        Ok(())
    }
}

/// How a participant joins a system run.
#[derive(Debug, Clone)]
pub struct SeatOptions {
    pub run_id: RunId,
    /// Its name in the system (and its services').
    pub name: String,
    /// Its port list (`kind name` per port) and fingerprint, declared when it joins.
    pub ports: String,
    pub fingerprint: u64,
    pub input_len: usize,
    /// Its output values before the first tick (the outputs' start values).
    pub outputs_start: Vec<f64>,
    /// How long to wait for the run's services and the verdict.
    pub join_timeout: Duration,
    pub wait: WaitSettings,
    pub pacing: Pacing,
    pub dt_ns: u64,
}

/// What a program started for a system run learns from its environment: which run and seat it
/// is, and how the run is paced (docs/sdk.md, "The environment of a participant"). The
/// orchestrator sets these for the programs it starts and prints them for one it waits for.
#[derive(Debug, Clone, PartialEq)]
pub struct SeatEnvironment {
    pub run_id: String,
    pub name: String,
    /// The bus step [s]: tick k is at t = k · step_s.
    pub step_s: f64,
    pub pacing: Pacing,
    pub wait: WaitSettings,
}

impl SeatEnvironment {
    pub const RUN_ID: &'static str = "IMP_RUN_ID";
    pub const NAME: &'static str = "IMP_PARTICIPANT";
    pub const STEP_S: &'static str = "IMP_STEP_S";
    pub const PACING: &'static str = "IMP_PACING";
    /// Optional: the wait strategy (default: the pacing's).
    pub const WAIT: &'static str = "IMP_WAIT";
    /// Optional: the spin margin [µs] (`auto` or a number).
    pub const SPIN_MARGIN_US: &'static str = "IMP_SPIN_MARGIN_US";

    /// The bus step [ns].
    pub fn step_ns(&self) -> u64 {
        (self.step_s * 1e9).round() as u64
    }

    /// The variables as `NAME=value`, e.g. to print for a program started by hand.
    pub fn assignments(&self) -> Vec<String> {
        self.to_vars()
            .iter()
            .map(|(key, value)| format!("{key}={value}"))
            .collect()
    }

    /// The variables, as `(name, value)`; `f64` printed shortest round-trip.
    pub fn to_vars(&self) -> Vec<(&'static str, String)> {
        let mut vars = vec![
            (Self::RUN_ID, self.run_id.clone()),
            (Self::NAME, self.name.clone()),
            (Self::STEP_S, format!("{:?}", self.step_s)),
            (Self::PACING, self.pacing.to_string()),
            (Self::SPIN_MARGIN_US, self.wait.spin_margin.to_string()),
        ];
        if let Some(strategy) = self.wait.strategy {
            vars.push((Self::WAIT, strategy.to_string()));
        }
        vars
    }

    /// Reads the variables with `var` (e.g. `|key| std::env::var(key).ok()`); the error names
    /// the first one missing or malformed.
    pub fn from_vars(var: impl Fn(&str) -> Option<String>) -> Result<Self, String> {
        let required = |key: &str| {
            var(key).ok_or_else(|| {
                format!(
                    "{key} is not set: the orchestrator sets it for the programs it starts, \
                     and prints it for one started by hand"
                )
            })
        };
        let parsed = |key: &str, text: String, why: String| format!("{key}={text}: {why}");
        let step_text = required(Self::STEP_S)?;
        let step_s = match step_text.parse::<f64>() {
            Ok(step) if step.is_finite() && step > 0.0 => step,
            _ => {
                return Err(parsed(
                    Self::STEP_S,
                    step_text,
                    "not a positive number of seconds".into(),
                ))
            }
        };
        let pacing_text = required(Self::PACING)?;
        let pacing = pacing_text
            .parse()
            .map_err(|e: String| parsed(Self::PACING, pacing_text, e))?;
        let strategy = match var(Self::WAIT) {
            Some(text) => Some(
                text.parse()
                    .map_err(|e: String| parsed(Self::WAIT, text, e))?,
            ),
            None => None,
        };
        let spin_margin = match var(Self::SPIN_MARGIN_US) {
            Some(text) => text
                .parse()
                .map_err(|e: String| parsed(Self::SPIN_MARGIN_US, text, e))?,
            None => Default::default(),
        };
        Ok(SeatEnvironment {
            run_id: required(Self::RUN_ID)?,
            name: required(Self::NAME)?,
            step_s,
            pacing,
            wait: WaitSettings {
                strategy,
                spin_margin,
            },
        })
    }
}

/// One admitted participant of a system run.
pub struct SystemParticipant {
    _node: Node<ipc::Service>,
    waiter: Waiter,
    dt_ns: u64,
    pacing: Pacing,
    inputs: SeatSubscriber,
    outputs: SeatPublisher,
    /// The participant's output values: what its model last wrote.
    values: Vec<f64>,
    orchestrator: OrchestratorWatch,
    // Ports reference their services; keeping the factories makes the lifetime explicit.
    _services: SeatServices,
}

impl SystemParticipant {
    /// Opens the participant's services, creates its ports (so no sample sent after the
    /// verdict can miss them), then declares its port list until the verdict arrives. A
    /// refusal is [`BusError::Refused`] with the orchestrator's reason.
    pub fn join(options: SeatOptions) -> Result<SystemParticipant, BusError> {
        crate::init_iceoryx_logging();
        crate::clock::request_precise_sleep();
        let node = signals::create_node(&format!("imp-system-{}", options.name))?;
        let deadline_ns = monotonic_ns() + options.join_timeout.as_nanos() as u64;
        let run = &options.run_id;
        // The join services are created last, so once they exist the seat services do too.
        let handshake = open_when_run_appears(run, deadline_ns, options.join_timeout, || {
            JoinServices::new(&node, run, Access::Open)
        })?;
        let services = SeatServices::new(&node, run, &options.name, Access::Open)?;
        let inputs = seat_subscriber(&services.inputs)?;
        let outputs = seat_publisher(
            &services.outputs,
            options.outputs_start.len(),
            ORCHESTRATOR_SILENCE_LIMIT,
        )?;
        let pid = std::process::id();
        let join = SystemJoin::new(
            &options.name,
            pid,
            monotonic_ns() ^ (u64::from(pid) << 40),
            options.fingerprint,
            (options.input_len as u32, options.outputs_start.len() as u32),
            &options.ports,
        );
        let verdict = await_verdict(&handshake, join, deadline_ns, options.join_timeout)?;
        if !verdict.is_accepted() {
            return Err(BusError::Refused(verdict.message()));
        }
        Ok(SystemParticipant {
            _node: node,
            waiter: Waiter::new(options.wait, options.pacing, options.dt_ns)
                .sharing_cores_with(POLLING_PROCESSES_AT_LEAST),
            dt_ns: options.dt_ns,
            pacing: options.pacing,
            inputs,
            outputs,
            values: options.outputs_start,
            orchestrator: OrchestratorWatch::new(&services.inputs, monotonic_ns()),
            _services: services,
        })
    }

    /// Answers every inputs sample with `answer`, which writes into the output values, until
    /// the orchestrator's Stop. An error of `answer` ends the participant with
    /// [`BusError::Step`].
    pub fn serve(
        &mut self,
        answer: impl FnMut(Request, &mut [f64]) -> Result<(), String>,
    ) -> Result<(), BusError> {
        struct Closure<F>(F);
        impl<F: FnMut(Request, &mut [f64]) -> Result<(), String>> Answer for Closure<F> {
            fn answer(
                &mut self,
                request: Request,
                outputs: &mut [f64],
            ) -> Result<Option<u64>, String> {
                (self.0)(request, outputs).map(|()| None)
            }
        }
        self.serve_with(&mut Closure(answer))
    }

    /// As [`SystemParticipant::serve`], for an [`Answer`] that may report its own step time
    /// and has more to watch while it waits.
    pub fn serve_with(&mut self, answer: &mut impl Answer) -> Result<(), BusError> {
        loop {
            let sample = self.next_inputs(answer)?;
            let received_ns = monotonic_ns();
            let header = *sample.user_header();
            if header.has(SYSTEM_FLAG_STOP) {
                return Ok(());
            }
            let request = match header.has(SYSTEM_FLAG_PUBLISH) {
                true => Request::Publish { tick: header.tick },
                false => Request::Step {
                    tick: header.tick,
                    inputs: sample.payload(),
                    last: header.has(SYSTEM_FLAG_FINAL),
                },
            };
            let step_ns = answer
                .answer(request, &mut self.values)
                .map_err(BusError::Step)?;
            drop(sample);
            let reply = SystemHeader {
                tick: header.tick,
                step_ns: step_ns.unwrap_or_else(|| monotonic_ns() - received_ns),
                ..SystemHeader::default()
            };
            send_values(&self.outputs, reply, &self.values)?;
            if self.pacing == Pacing::Realtime {
                // The next inputs come one bus step after these were sent.
                self.waiter.nap_before(header.sent_ns + self.dt_ns);
            }
        }
    }

    /// Waits for the next inputs sample; watches for termination signals and, once it is
    /// overdue, for the orchestrator's death (see [`crate::orchestrator_watch`]).
    fn next_inputs(
        &mut self,
        answer: &mut impl Answer,
    ) -> Result<iceoryx2::sample::Sample<ipc::Service, [f64], SystemHeader>, BusError> {
        let overdue_ns = monotonic_ns() + LIVENESS_CHECK_PERIOD.as_nanos() as u64;
        let mut next_housekeeping_ns = 0;
        let mut polls = 0;
        loop {
            if let Some(sample) = self
                .inputs
                .receive()
                .map_err(|e| BusError::iceoryx("receive inputs", e))?
            {
                return Ok(sample);
            }
            let now = monotonic_ns();
            if now >= next_housekeeping_ns {
                next_housekeeping_ns = now + HOUSEKEEPING_PERIOD_NS;
                terminated()?;
                answer.idle().map_err(BusError::Step)?;
                if now >= overdue_ns {
                    self.orchestrator.find_publisher(&self._services.inputs);
                    self.orchestrator.check_alive(now)?;
                }
            }
            self.waiter.backoff(polls);
            polls = polls.saturating_add(1);
        }
    }
}

/// Sends `join` until the verdict for its nonce arrives; an orchestrator that dies meanwhile
/// ends the wait at once.
fn await_verdict(
    services: &JoinServices,
    join: SystemJoin,
    deadline_ns: u64,
    timeout: Duration,
) -> Result<Verdict, BusError> {
    ask_until_verdict(
        &services.join,
        &services.verdict,
        join,
        join.nonce,
        deadline_ns,
        || format!("no verdict from the orchestrator within {timeout:?}"),
    )
}
