//! The far side, on the host of the real participant: creates the run's services there with
//! exactly the QoS the orchestrator would (`imp_bus::services`), admits the real participant
//! with the orchestrator's verdict from across the link, plays the orchestrator (control,
//! heartbeats) and the other participant (the samples from the near side) for it, and watches
//! it locally: its liveness never depends on a process id seen from the other host.
//!
//! Timestamps: both hosts' CLOCK_MONOTONIC differ by an unknown offset. Start is re-based by
//! the smallest `now here − sent_ns there` seen on any timestamped message before it
//! ([`LinkSession::clock_offset_ns`]: true offset plus the fastest one-way delay), and every
//! sample's timestamps are shifted by it, so the orchestrator's jitter and deadline figures keep
//! their meaning; loop latencies are differences on one clock and need no shift. The estimate
//! must not be late: a controller sleeping until a tick's start would sleep past its state.

use std::time::Duration;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_bus::clock::monotonic_ns;
use imp_bus::join::HOUSEKEEPING_PERIOD_NS;
use imp_bus::services::{publisher_blocking_on_full_buffer, Access, EventService, PubSub};
use imp_bus::wait::{WaitSettings, Waiter};
use imp_bus::{BusError, RunId, ORCHESTRATOR_SILENCE_LIMIT};
use imp_loop_wire::services::{
    AdmissionPorts, HandshakeServices, LoopServices, LOOP_BUFFER_SAMPLES,
};
use imp_loop_wire::{CommandSample, ControlKind, ControlSample, Hello, Role, StateSample};
use imp_schemas::{StopReason, Verdict, HELLO_MAGIC};

use crate::local::LocalParticipant;
use crate::near::IDLE_POLL;
use crate::session::{link_wait, LinkSession, Prepared, Side, LINK_WAIT};
use crate::wire::{LinkMessage, LoopSample};
use crate::{LinkError, LinkSettings};

/// How long the real participant may take to exit after Stop (docs/protocol.md, section 7),
/// as the orchestrator allows.
pub(crate) const EXIT_GRACE: Duration = Duration::from_secs(5);
pub(crate) const EXIT_GRACE_AFTER_FAILURE: Duration = Duration::from_secs(1);

#[derive(Debug, Clone)]
pub struct FarOptions {
    /// The role of the real participant hosted here.
    pub role: Role,
    /// The run on this host; the real participant joins it.
    pub run_id: RunId,
    /// How long to wait for the real participant's hello.
    pub attach_timeout: Duration,
    pub wait: WaitSettings,
    /// Start the real participant with this command line (empty: it is started separately).
    pub command: Vec<String>,
    pub link: LinkSettings,
}

/// Runs the far side to the end of the run; returns how the real participant exited.
pub fn run(options: &FarOptions) -> Result<String, LinkError> {
    let (prepared, node) = start(&options.link)?;
    let handshake = HandshakeServices::new(&node, &options.run_id, Access::Create)?;
    let services = LoopServices::new(&node, &options.run_id, Access::Create)?;
    let mut link = LinkSession::open(Side::Far, &options.link, prepared.config, None)?;
    eprintln!(
        "imp-link far: run {} on this host, {}; waiting up to {:?} for the {} (docs/protocol.md)",
        options.run_id,
        link.description(),
        options.attach_timeout,
        options.role.as_str()
    );
    let outcome = match options.role {
        Role::Controller => Host::<StateSample, CommandSample>::new(
            &handshake,
            &services,
            (&services.state, &services.state_ready),
            &services.command,
            options,
        )
        .and_then(|mut host| host.run(&mut link, options)),
        Role::Plant => Host::<CommandSample, StateSample>::new(
            &handshake,
            &services,
            (&services.command, &services.command_ready),
            &services.state,
            options,
        )
        .and_then(|mut host| host.run(&mut link, options)),
    };
    report_failure(&mut link, &outcome);
    drop((services, handshake, node));
    end(link, outcome)
}

/// What a far side does first: checks the link's material (bad TLS material or endpoints end
/// the run here, before any service exists), then readies this host's bus.
pub(crate) fn start(settings: &LinkSettings) -> Result<(Prepared, Node<ipc::Service>), LinkError> {
    let prepared = settings.prepare()?;
    eprintln!("imp-link far: {}", prepared.security);
    imp_bus::init_iceoryx_logging();
    imp_bus::clock::request_precise_sleep();
    imp_bus::cleanup::remove_dead_nodes();
    Ok((prepared, imp_bus::signals::create_node("imp-link-far")?))
}

/// Says a failure of this side across the link, unless the near side or the link is what
/// failed; bad input as such, so the near side exits as the participant would have.
pub(crate) fn report_failure(link: &mut LinkSession, outcome: &Result<String, LinkError>) {
    let message = match outcome {
        Ok(_)
        | Err(LinkError::Silent { .. } | LinkError::Closed { .. } | LinkError::NearLost { .. }) => {
            return
        }
        Err(e @ LinkError::BadInput(_)) => LinkMessage::BadInput(format!("far side: {e}")),
        Err(e) => LinkMessage::Lost(format!("far side: {e}")),
    };
    let _ = link.send(&message);
}

/// After the run's services are gone: removes what a participant killed during the run left
/// behind (its node, and with it its ports), then ends the session.
pub(crate) fn end(
    link: LinkSession,
    outcome: Result<String, LinkError>,
) -> Result<String, LinkError> {
    imp_bus::cleanup::remove_dead_nodes();
    match outcome {
        Ok(_) => link.close(),
        Err(_) => link.abandon(),
    }
    outcome
}

struct Host<'a, ToLocal: LoopSample, FromLocal: LoopSample> {
    role: Role,
    /// The services, for who is connected to them.
    control_service: &'a PubSub<ControlSample>,
    output_service: &'a PubSub<ToLocal>,
    input_service: &'a PubSub<FromLocal>,
    ports: AdmissionPorts,
    output: Publisher<ipc::Service, ToLocal, ()>,
    output_ready: Notifier<ipc::Service>,
    input: Subscriber<ipc::Service, FromLocal, ()>,
    local: LocalParticipant,
    /// Pid and name of the participant in the real participant's hello.
    admitted: Option<(u32, String)>,
    next_housekeeping_ns: u64,
    /// This host's clock minus the near host's.
    clock_offset_ns: i64,
}

/// An iceoryx2 error of `what`, as the link's error.
pub(crate) fn ice<E: core::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> LinkError {
    move |e| BusError::iceoryx(what, e).into()
}

impl<'a, ToLocal: LoopSample, FromLocal: LoopSample> Host<'a, ToLocal, FromLocal> {
    fn new(
        handshake: &HandshakeServices,
        services: &'a LoopServices,
        (output, output_events): (&'a PubSub<ToLocal>, &EventService),
        input: &'a PubSub<FromLocal>,
        options: &FarOptions,
    ) -> Result<Self, LinkError> {
        let ports = AdmissionPorts::new(handshake, services)?;
        let output_publisher =
            publisher_blocking_on_full_buffer(output, ORCHESTRATOR_SILENCE_LIMIT)?;
        let output_ready = output_events
            .notifier_builder()
            .create()
            .map_err(ice("notifier"))?;
        let input_subscriber = input
            .subscriber_builder()
            .buffer_size(LOOP_BUFFER_SAMPLES)
            .create()
            .map_err(ice("subscriber"))?;
        // Started only once every port exists: its handshake then finds the verdict's publisher,
        // the node it watches for a dead orchestrator, and a failed port leaves no orphan.
        let local = LocalParticipant::start(options.role.as_str().into(), &options.command, &[])?;
        Ok(Host {
            role: options.role,
            control_service: &services.control,
            output_service: output,
            input_service: input,
            ports,
            output: output_publisher,
            output_ready,
            input: input_subscriber,
            local,
            admitted: None,
            next_housekeeping_ns: 0,
            clock_offset_ns: 0,
        })
    }

    fn run(&mut self, link: &mut LinkSession, options: &FarOptions) -> Result<String, LinkError> {
        let outcome = self
            .admit(link, options)
            .and_then(|()| self.relay(link, options));
        link.set_ticking(false);
        let (reason, grace) = match &outcome {
            Ok(reason) => (*reason, EXIT_GRACE),
            Err(LinkError::Bus(BusError::Terminated(_))) => {
                (StopReason::Interrupted, EXIT_GRACE_AFTER_FAILURE)
            }
            Err(_) => (StopReason::ParticipantLost, EXIT_GRACE_AFTER_FAILURE),
        };
        let _ = self
            .ports
            .control
            .send_copy(ControlSample::stop(reason, monotonic_ns()));
        let (control, input) = (self.control_service, self.input_service);
        let left = || {
            control.dynamic_config().number_of_subscribers() == 0
                && input.dynamic_config().number_of_publishers() == 0
        };
        let exited = self.local.await_exit(link, grace, left);
        let how = outcome?;
        let report = format!("{} on the far host: {exited}", self.role.as_str());
        link.send(&LinkMessage::Finished(report.clone()))?;
        Ok(format!("stopped ({how:?}); {report}"))
    }

    /// Until the real participant is admitted by the orchestrator across the link and all its
    /// ports exist; then tells the near side.
    fn admit(&mut self, link: &mut LinkSession, options: &FarOptions) -> Result<(), LinkError> {
        let deadline_ns = monotonic_ns() + options.attach_timeout.as_nanos() as u64;
        // The hello being admitted; others are refused here (one participant per link).
        let mut pending: Option<Hello> = None;
        loop {
            while let Some(hello) = self.ports.hellos.receive().map_err(ice("receive hello"))? {
                if hello.magic != HELLO_MAGIC {
                    continue;
                }
                match &pending {
                    Some(first) if first.nonce != hello.nonce => {
                        let why = format!(
                            "this link carries one {} ({:?} is being admitted)",
                            self.role.as_str(),
                            first.name()
                        );
                        self.ports
                            .verdicts
                            .send_copy(Verdict::new(hello.nonce, false, &why))
                            .map_err(ice("send verdict"))?;
                    }
                    Some(_) => link.send(&LinkMessage::Hello(*hello))?,
                    None => {
                        eprintln!(
                            "imp-link far: hello from {} {:?} (pid {}), asking the orchestrator across the link",
                            self.role.as_str(),
                            hello.name(),
                            hello.pid
                        );
                        link.send(&LinkMessage::Hello(*hello))?;
                        pending = Some(*hello);
                    }
                }
            }
            while let Some(message) = link.try_receive()? {
                match message {
                    LinkMessage::Verdict(verdict) => {
                        let Some(hello) = pending.filter(|h| h.nonce == verdict.nonce) else {
                            continue;
                        };
                        self.ports
                            .verdicts
                            .send_copy(verdict)
                            .map_err(ice("send verdict"))?;
                        if !verdict.is_accepted() {
                            // Let the participant read its refusal before the services go.
                            std::thread::sleep(Duration::from_millis(300));
                            return Err(LinkError::Participant(format!(
                                "the orchestrator refused the {}: {}",
                                self.role.as_str(),
                                verdict.message()
                            )));
                        }
                        if self.admitted.is_none() {
                            eprintln!(
                                "imp-link far: {} {:?} (pid {}) admitted",
                                self.role.as_str(),
                                hello.name(),
                                hello.pid
                            );
                            self.admitted = Some((hello.pid, hello.name()));
                            self.local.admitted(hello.pid);
                        }
                    }
                    other => self.control_message(link, other)?,
                }
            }
            if self.admitted.is_some() && self.topology_complete() {
                return link.send(&LinkMessage::Ready);
            }
            self.housekeeping(link, monotonic_ns())?;
            if monotonic_ns() > deadline_ns {
                return Err(LinkError::Timeout(format!(
                    "no {} joined run {} within {:?}",
                    self.role.as_str(),
                    options.run_id,
                    options.attach_timeout
                )));
            }
            std::thread::sleep(IDLE_POLL);
        }
    }

    /// The participant's control subscriber, input subscriber and output publisher exist.
    fn topology_complete(&self) -> bool {
        self.output_service.dynamic_config().number_of_subscribers() >= 1
            && self.input_publishers() >= 1
            && self.control_subscribers() >= 1
    }

    fn input_publishers(&self) -> usize {
        self.input_service.dynamic_config().number_of_publishers()
    }

    fn control_subscribers(&self) -> usize {
        self.control_service
            .dynamic_config()
            .number_of_subscribers()
    }

    /// Start, then relay until Stop arrives from the near side; returns its reason.
    fn relay(
        &mut self,
        link: &mut LinkSession,
        options: &FarOptions,
    ) -> Result<StopReason, LinkError> {
        let start = loop {
            if let Some(message) = link.try_receive()? {
                match message {
                    LinkMessage::Control(control) if control.kind() == Some(ControlKind::Start) => {
                        break control
                    }
                    other => self.control_message(link, other)?,
                }
            }
            self.housekeeping(link, monotonic_ns())?;
            std::thread::sleep(Duration::from_micros(50));
        };
        link.set_ticking(true);
        let now = monotonic_ns();
        self.clock_offset_ns = link.clock_offset_ns(now.wrapping_sub(start.sent_ns) as i64);
        let local_start = ControlSample {
            epoch_ns: start.epoch_ns.wrapping_add_signed(self.clock_offset_ns),
            sent_ns: now,
            ..start
        };
        self.ports
            .control
            .send_copy(local_start)
            .map_err(ice("send Start"))?;
        let params = local_start.start_params().expect("a Start message");
        let mut waiter = Waiter::new(options.wait, params.pacing, params.dt_ns());
        let mut polls = 0u32;
        // As on the near side: the next sample is due from the link after one went across.
        let blocking = link_wait(waiter.strategy, params.pacing);
        let mut awaiting_link = ToLocal::OPENS_A_TICK;
        // After the final state only Stop is due, from the link: block whatever the pacing.
        let mut final_passed = false;
        loop {
            let mut passed = None;
            let block_for = match (final_passed, awaiting_link) {
                (true, _) => LINK_WAIT,
                (false, true) => blocking,
                (false, false) => Duration::ZERO,
            }
            .min(Duration::from_nanos(
                self.next_housekeeping_ns.saturating_sub(monotonic_ns()),
            ));
            let mut wait = block_for;
            while let Some(message) = link.receive_within(wait)? {
                wait = Duration::ZERO;
                match ToLocal::from_message(&message) {
                    Some(sample) => {
                        self.output
                            .send_copy(sample.shifted(self.clock_offset_ns))
                            .map_err(ice("send"))?;
                        self.output_ready.notify().map_err(ice("notify"))?;
                        awaiting_link = false;
                        final_passed |= sample.is_final();
                        passed = Some(sample.next_state_tick());
                    }
                    None => match message {
                        LinkMessage::Control(control)
                            if control.kind() == Some(ControlKind::Stop) =>
                        {
                            return Ok(StopReason::from_wire(control.stop_reason));
                        }
                        other => self.control_message(link, other)?,
                    },
                }
            }
            if let Some(sample) = self.input.receive().map_err(ice("receive"))? {
                let sample = sample.shifted(-self.clock_offset_ns);
                link.send(&sample.into_message())?;
                awaiting_link = true;
                final_passed |= sample.is_final();
                passed = Some(sample.next_state_tick());
            }
            let now = monotonic_ns();
            if now >= self.next_housekeeping_ns {
                self.housekeeping(link, now)?;
            }
            match passed {
                Some(next_state) => {
                    polls = 0;
                    if let Some(tick) = next_state {
                        waiter.nap_before(params.tick_start_ns(tick));
                    }
                }
                // This pass has waited on the link already.
                None if !block_for.is_zero() => {}
                None => {
                    waiter.backoff(polls);
                    polls = polls.saturating_add(1);
                }
            }
        }
    }

    /// Messages that may come from the near side in any phase.
    fn control_message(
        &mut self,
        link: &mut LinkSession,
        message: LinkMessage,
    ) -> Result<(), LinkError> {
        match message {
            LinkMessage::Control(control) if control.kind() == Some(ControlKind::Stop) => {
                Err(LinkError::NearLost {
                    link: link.description().to_string(),
                    why: format!(
                        "the orchestrator stopped the run ({:?})",
                        StopReason::from_wire(control.stop_reason)
                    ),
                })
            }
            other => from_near(link, other),
        }
    }

    /// Heartbeats for the local participant, the link's liveness, the participant's, signals.
    fn housekeeping(&mut self, link: &mut LinkSession, now: u64) -> Result<(), LinkError> {
        self.next_housekeeping_ns = now + HOUSEKEEPING_PERIOD_NS;
        self.ports.heartbeat_if_due(now)?;
        link.keep_alive()?;
        if let Some(gone) = self.local.gone() {
            return Err(gone);
        }
        match imp_bus::signals::termination_signal() {
            Some(signal) => Err(BusError::Terminated(signal).into()),
            None => Ok(()),
        }
    }
}

/// A message from the near side outside of what the far side waits for: alive messages and
/// re-sent verdicts pass, a loss ends the run, anything else is a protocol error.
pub(crate) fn from_near(link: &LinkSession, message: LinkMessage) -> Result<(), LinkError> {
    match message {
        LinkMessage::Alive { .. } | LinkMessage::Verdict(_) => Ok(()),
        LinkMessage::Lost(why) => Err(LinkError::NearLost {
            link: link.description().to_string(),
            why,
        }),
        other => Err(LinkError::Protocol(format!(
            "unexpected {other:?} from the near side"
        ))),
    }
}
