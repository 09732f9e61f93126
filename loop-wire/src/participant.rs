//! A plant or controller process's view of one run of the loop: join (handshake), wait for
//! Start, exchange one sample per tick, wait for Stop. Control traffic, the orchestrator watch
//! ([`imp_bus::orchestrator_watch`]) and termination signals are handled inside every wait, so
//! a vanished orchestrator or a SIGTERM ends the participant from wherever it waits.

use core::fmt::Debug;
use core::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_bus::clock::monotonic_ns;
use imp_bus::join::{ask_until_verdict, open_when_run_appears, pause, HOUSEKEEPING_PERIOD_NS};
use imp_bus::orchestrator_watch::{OrchestratorWatch, LIVENESS_CHECK_PERIOD};
use imp_bus::services::{publisher_blocking_on_full_buffer, Access, EventService, PubSub};
use imp_bus::wait::{WaitSettings, WaitStrategy, Waiter};
use imp_bus::{signals, BusError, RunId, HEARTBEAT_PERIOD, ORCHESTRATOR_SILENCE_LIMIT};
use imp_schemas::{StopReason, Verdict, SCHEMA_VERSION};

use crate::services::{HandshakeServices, LoopServices, LOOP_BUFFER_SAMPLES};
use crate::{CommandSample, ControlKind, ControlSample, Hello, Role, StartParams, StateSample};

/// Sleep between polls when nothing is time critical (before Start, after the last tick).
const IDLE_POLL: Duration = Duration::from_millis(1);
/// Longest single block on an event listener, so housekeeping still runs on time.
const EVENT_WAIT_SLICE: Duration = Duration::from_millis(1);

/// How to join a run.
#[derive(Debug, Clone)]
pub struct JoinOptions {
    pub run_id: RunId,
    /// Shown in the orchestrator's log and in refusal messages.
    pub name: String,
    /// How long to wait for the run's services to appear and for the verdict.
    pub join_timeout: Duration,
    pub wait: WaitSettings,
}

/// One admitted participant, publishing `Out` and consuming `In` once per tick.
pub struct Participant<
    Out: Debug + ZeroCopySend + Copy + 'static,
    In: Debug + ZeroCopySend + Copy + 'static,
> {
    /// Owns the ports below; never used directly after they exist.
    _node: Node<ipc::Service>,
    /// [`JoinOptions::name`], which prefixes this participant's report lines.
    name: String,
    settings: WaitSettings,
    waiter: Waiter,
    control: Subscriber<ipc::Service, ControlSample, ()>,
    output: Publisher<ipc::Service, Out, ()>,
    output_ready: Notifier<ipc::Service>,
    input: Subscriber<ipc::Service, In, ()>,
    input_ready: Option<Listener<ipc::Service>>,
    orchestrator: OrchestratorWatch,
    next_housekeeping_ns: u64,
    // Ports reference their services, but keeping the factories makes the lifetime explicit.
    _services: LoopServices,
}

/// The plant's side: publishes states, consumes commands.
pub type PlantParticipant = Participant<StateSample, CommandSample>;
/// The controller's side: publishes commands, consumes states.
pub type ControllerParticipant = Participant<CommandSample, StateSample>;

impl PlantParticipant {
    pub fn join_as_plant(options: &JoinOptions) -> Result<Self, BusError> {
        Self::join_on_behalf(options, own_hello(options, Role::Plant), |_| Ok(()))
    }

    /// Joins as the plant on behalf of a plant elsewhere: `hello` is that plant's (its name,
    /// layout and nonce; this process's pid), and `on_verdict` sees the orchestrator's verdict
    /// before any port exists (a link forwards it and waits until the real plant's ports exist,
    /// so Start cannot overtake them).
    pub fn join_on_behalf(
        options: &JoinOptions,
        hello: Hello,
        on_verdict: impl FnOnce(&Verdict) -> Result<(), BusError>,
    ) -> Result<Self, BusError> {
        Participant::join(
            options,
            Role::Plant,
            hello,
            on_verdict,
            |s| (&s.state, &s.state_ready),
            |s| (&s.command, &s.command_ready),
        )
    }
}

impl ControllerParticipant {
    pub fn join_as_controller(options: &JoinOptions) -> Result<Self, BusError> {
        Self::join_on_behalf(options, own_hello(options, Role::Controller), |_| Ok(()))
    }

    /// Joins as the controller on behalf of a controller elsewhere; see
    /// [`PlantParticipant::join_on_behalf`].
    pub fn join_on_behalf(
        options: &JoinOptions,
        hello: Hello,
        on_verdict: impl FnOnce(&Verdict) -> Result<(), BusError>,
    ) -> Result<Self, BusError> {
        Participant::join(
            options,
            Role::Controller,
            hello,
            on_verdict,
            |s| (&s.command, &s.command_ready),
            |s| (&s.state, &s.state_ready),
        )
    }
}

/// This process's hello for `role`, with a fresh nonce.
fn own_hello(options: &JoinOptions, role: Role) -> Hello {
    let pid = std::process::id();
    let nonce = monotonic_ns() ^ (u64::from(pid) << 40);
    Hello::new(role, pid, nonce, &options.name)
}

type Endpoint<'a, T> = (&'a PubSub<T>, &'a EventService);

impl<Out: Debug + ZeroCopySend + Copy + 'static, In: Debug + ZeroCopySend + Copy + 'static>
    Participant<Out, In>
{
    /// Says `hello` as `role`, hands the verdict to `on_verdict`, then creates every port. A
    /// refusal is returned as [`BusError::Refused`] after `on_verdict` has seen it.
    fn join(
        options: &JoinOptions,
        role: Role,
        hello: Hello,
        on_verdict: impl FnOnce(&Verdict) -> Result<(), BusError>,
        output_of: impl Fn(&LoopServices) -> Endpoint<'_, Out>,
        input_of: impl Fn(&LoopServices) -> Endpoint<'_, In>,
    ) -> Result<Self, BusError> {
        imp_bus::init_iceoryx_logging();
        imp_bus::clock::request_precise_sleep();
        if hello.role != role as u32 {
            return Err(BusError::Protocol(format!(
                "a hello with role {} cannot join as the {}",
                hello.role,
                role.as_str()
            )));
        }
        let node = signals::create_node(&format!("imp-{}", role.as_str()))?;
        let verdict = say_hello(&node, options, hello)?;
        on_verdict(&verdict)?;
        if !verdict.is_accepted() {
            return Err(BusError::Refused(verdict.message()));
        }

        let services = LoopServices::new(&node, &options.run_id, Access::Open)?;
        let control = services
            .control
            .subscriber_builder()
            .create()
            .map_err(|e| BusError::iceoryx("control subscriber", e))?;
        let (input_service, input_events) = input_of(&services);
        let input_ready = match options.wait.strategy {
            Some(WaitStrategy::Event) => Some(
                input_events
                    .listener_builder()
                    .create()
                    .map_err(|e| BusError::iceoryx("input listener", e))?,
            ),
            _ => None,
        };
        let input = input_service
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER_SAMPLES)
            .create()
            .map_err(|e| BusError::iceoryx("input subscriber", e))?;
        let (output_service, output_events) = output_of(&services);
        let output_ready = output_events
            .notifier_builder()
            .create()
            .map_err(|e| BusError::iceoryx("output notifier", e))?;
        let output = publisher_blocking_on_full_buffer(output_service, ORCHESTRATOR_SILENCE_LIMIT)?;
        let now = monotonic_ns();
        Ok(Participant {
            _node: node,
            name: options.name.clone(),
            settings: options.wait,
            // Replaced at Start, when the pacing and the bus step are known.
            waiter: Waiter::new(options.wait, imp_schemas::Pacing::Afap, 0),
            control,
            output,
            output_ready,
            input,
            input_ready,
            orchestrator: OrchestratorWatch::new(&services.control, now),
            next_housekeeping_ns: now,
            _services: services,
        })
    }

    /// Blocks until the orchestrator sends Start; resolves the wait strategy for its pacing.
    pub fn wait_for_start(&mut self) -> Result<StartParams, BusError> {
        loop {
            if let Some(start) = self.try_start()? {
                return Ok(start);
            }
            self.idle()?;
        }
    }

    /// One look for Start, for a process that also waits on something else (a link); resolves
    /// the wait strategy when it has come.
    pub fn try_start(&mut self) -> Result<Option<StartParams>, BusError> {
        let start = self.housekeeping(monotonic_ns())?;
        if let Some(start) = start {
            self.waiter = Waiter::new(self.settings, start.pacing, start.dt_ns());
        }
        Ok(start)
    }

    /// The strategy in force (known after Start).
    pub fn wait_strategy(&self) -> WaitStrategy {
        self.waiter.strategy
    }

    /// Publishes one sample and wakes a reader that blocks on events.
    pub fn send(&mut self, sample: Out) -> Result<(), BusError> {
        self.output.send_copy(sample).map_err(|e| {
            BusError::iceoryx(
                "send (a reader stopped draining its buffer, or the run was torn down)",
                e,
            )
        })?;
        self.output_ready
            .notify()
            .map_err(|e| BusError::iceoryx("notify", e))?;
        Ok(())
    }

    /// The next input sample if one has arrived; runs the housekeeping when it is due. For a
    /// process that waits on more than the bus (a link), so never checks the orchestrator's node.
    pub fn try_receive(&mut self) -> Result<Option<In>, BusError> {
        self.housekeeping_if_due()?;
        let sample = self
            .input
            .receive()
            .map_err(|e| BusError::iceoryx("receive", e))?;
        Ok(sample.map(|sample| *sample))
    }

    /// Waits for the next input sample. Once it is overdue, also asks whether the orchestrator
    /// still lives (see [`imp_bus::orchestrator_watch`]).
    pub fn receive(&mut self) -> Result<In, BusError> {
        let overdue_ns = monotonic_ns() + LIVENESS_CHECK_PERIOD.as_nanos() as u64;
        let mut polls = 0;
        loop {
            let now = self.housekeeping_if_due()?;
            if now >= overdue_ns {
                self.orchestrator.check_alive(now)?;
            }
            if let Some(sample) = self
                .input
                .receive()
                .map_err(|e| BusError::iceoryx("receive", e))?
            {
                return Ok(*sample);
            }
            match &self.input_ready {
                Some(listener) => {
                    listener
                        .timed_wait(|_| {}, EVENT_WAIT_SLICE)
                        .map_err(|e| BusError::iceoryx("event wait", e))?;
                }
                None => self.waiter.backoff(polls),
            }
            polls = polls.saturating_add(1);
        }
    }

    /// Returns at `deadline_ns` (tick start in realtime pacing).
    pub fn wait_until(&mut self, deadline_ns: u64) -> Result<(), BusError> {
        self.housekeeping_if_due()?;
        self.waiter.until(deadline_ns);
        Ok(())
    }

    /// Sleeps (if the strategy sleeps) until just before `expected_ns`, when the next input is
    /// due; the following [`Participant::receive`] then only spins briefly.
    pub fn nap_before(&mut self, expected_ns: u64) {
        self.waiter.nap_before(expected_ns);
    }

    /// After the last tick: waits for the orchestrator's Stop and returns its reason. An auto
    /// spin margin reports on stderr what it settled on.
    pub fn await_stop(&mut self) -> Result<StopReason, BusError> {
        if let Some(report) = self.waiter.auto_margin_report() {
            // One write, so the two participants' lines do not interleave.
            let line = format!("{}: {report}\n", self.name);
            let _ = std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
        }
        loop {
            match self.housekeeping(monotonic_ns()) {
                Err(BusError::Stopped(reason)) => return Ok(reason),
                Err(e) => return Err(e),
                Ok(Some(_)) => return Err(BusError::Protocol("Start after the last tick".into())),
                Ok(None) => self.idle()?,
            }
        }
    }

    /// Housekeeping at most every [`HOUSEKEEPING_PERIOD_NS`], so the per-tick cost is one
    /// clock read; returns that reading.
    fn housekeeping_if_due(&mut self) -> Result<u64, BusError> {
        let now = monotonic_ns();
        if now >= self.next_housekeeping_ns && self.housekeeping(now)?.is_some() {
            return Err(BusError::Protocol("a second Start during the run".into()));
        }
        Ok(now)
    }

    /// Between polls when nothing is time critical: also asks whether the orchestrator lives.
    fn idle(&mut self) -> Result<(), BusError> {
        self.orchestrator.check_alive(monotonic_ns())?;
        pause(IDLE_POLL)
    }

    /// Drains control messages (a Start is returned, a Stop becomes [`BusError::Stopped`]),
    /// watches the orchestrator and notices termination signals.
    fn housekeeping(&mut self, now: u64) -> Result<Option<StartParams>, BusError> {
        self.next_housekeeping_ns = now + HOUSEKEEPING_PERIOD_NS;
        let mut start = None;
        while let Some(sample) = self
            .control
            .receive()
            .map_err(|e| BusError::iceoryx("receive control", e))?
        {
            self.orchestrator.heard(monotonic_ns());
            if sample.schema_version != SCHEMA_VERSION {
                return Err(BusError::Protocol(format!(
                    "control message of schema v{}, expected v{SCHEMA_VERSION}",
                    sample.schema_version
                )));
            }
            match sample.kind() {
                Some(ControlKind::Start) => start = sample.start_params(),
                Some(ControlKind::Stop) => {
                    return Err(BusError::Stopped(StopReason::from_wire(sample.stop_reason)))
                }
                Some(ControlKind::Heartbeat) => {}
                None => {
                    return Err(BusError::Protocol(format!(
                        "unknown control kind {}",
                        sample.kind
                    )))
                }
            }
        }
        self.orchestrator.check_silence(now)?;
        imp_bus::join::terminated()?;
        Ok(start)
    }
}

/// Sends `hello` until the verdict for its nonce arrives: `Ok` when admitted,
/// [`BusError::Refused`] with the orchestrator's reason otherwise. Joining does this itself; a
/// test participant can say hello as a build of another schema.
pub fn handshake(
    node: &Node<ipc::Service>,
    options: &JoinOptions,
    hello: Hello,
) -> Result<(), BusError> {
    let verdict = say_hello(node, options, hello)?;
    match verdict.is_accepted() {
        true => Ok(()),
        false => Err(BusError::Refused(verdict.message())),
    }
}

/// Handshake: send `hello` until the orchestrator's [`Verdict`] for its nonce arrives. Uses only
/// the frozen layouts, so a schema mismatch gets a readable refusal. An orchestrator that dies
/// meanwhile (its node, the verdict's publisher, is dead) ends the wait at once.
fn say_hello(
    node: &Node<ipc::Service>,
    options: &JoinOptions,
    hello: Hello,
) -> Result<Verdict, BusError> {
    let run = &options.run_id;
    let deadline_ns = monotonic_ns() + options.join_timeout.as_nanos() as u64;
    let services = open_when_run_appears(run, deadline_ns, options.join_timeout, || {
        HandshakeServices::new(node, run, Access::Open)
    })?;
    ask_until_verdict(
        &services.hello,
        &services.verdict,
        hello,
        hello.nonce,
        deadline_ns,
        || {
            format!(
                "no verdict from the orchestrator of run {run} within {:?}",
                options.join_timeout
            )
        },
    )
}

const _: () = assert!(HEARTBEAT_PERIOD.as_nanos() * 4 < ORCHESTRATOR_SILENCE_LIMIT.as_nanos());
