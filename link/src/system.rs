//! One participant of a system run on another host (docs/cross-host.md, "A system
//! participant on another host").
//!
//! * [`run_near`], beside the orchestrator: started by it in the participant's seat, with the
//!   seat's environment. It announces the seat across the link until the far participant's
//!   join arrives, joins the run with that port list under its own pid, sends the verdict
//!   back, then answers every inputs sample by relaying it: inputs across, the far
//!   participant's outputs back, one zenoh round trip per request.
//! * [`run_far`], on the participant's host: a master of one seat. It creates the seat's and
//!   the join services as the orchestrator does (`imp_bus::system`, the same code), starts the
//!   participant with the seat's environment (or admits one started separately), passes its
//!   join to the orchestrator and the verdict back, publishes the inputs that arrive and sends
//!   the participant's outputs across. It watches the participant locally.
//!
//! Timestamps stay on their own host: every sample is stamped when it is published there, and
//! a participant's step time (`step_ns`) is measured on its host and passed on unchanged, so
//! the orchestrator's round trip of the seat includes the link and its step time does not.

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_bus::clock::monotonic_ns;
use imp_bus::join::HOUSEKEEPING_PERIOD_NS;
use imp_bus::services::Access;
use imp_bus::system::{
    seat_publisher, seat_subscriber, send_values, Answer, JoinServices, Request, SeatEnvironment,
    SeatOptions, SeatPublisher, SeatServices, SeatSubscriber, SystemParticipant,
};
use imp_bus::wait::{WaitSettings, Waiter};
use imp_bus::{BusError, RunId, WaitStrategy, ORCHESTRATOR_SILENCE_LIMIT};
use imp_schemas::{SystemHeader, SystemJoin, Verdict, SYSTEM_FLAG_STOP, SYSTEM_JOIN_MAGIC};

use crate::far::{self, from_near, ice, EXIT_GRACE, EXIT_GRACE_AFTER_FAILURE};
use crate::local::LocalParticipant;
use crate::near::{
    self, await_finished, await_message, check_signals, remote_bad_input, remote_lost, unexpected,
    IDLE_POLL,
};
use crate::session::{link_wait, LinkSession, Side, ALIVE_PERIOD};
use crate::wire::LinkMessage;
use crate::{LinkError, LinkSettings};

/// A refused participant has this long to read its verdict before the services go.
const REFUSAL_LINGER: Duration = Duration::from_millis(300);

#[derive(Debug, Clone)]
pub struct SystemNearOptions {
    /// The seat: run, participant name, bus step, pacing, wait settings.
    pub seat: SeatEnvironment,
    /// How long to wait for the far participant's join, and for the verdict.
    pub attach_timeout: Duration,
    pub link: LinkSettings,
}

/// Runs the near side to the end of the run; returns how the far participant finished.
pub fn run_near(options: &SystemNearOptions) -> Result<String, LinkError> {
    let run_id = RunId::new(&options.seat.run_id)?;
    let mut link = near::open(&options.link, run_id.as_str())?;
    eprintln!(
        "imp-link near: {} waiting up to {:?} for participant `{}` on the far side",
        link.description(),
        options.attach_timeout,
        options.seat.name
    );
    let outcome = stand_in(&mut link, options, run_id);
    // A refusal is no hurry: the far side must read the verdict before the session ends.
    near::end(link, outcome, |e| {
        matches!(e, LinkError::Bus(BusError::Refused(_)))
    })
}

fn stand_in(
    link: &mut LinkSession,
    options: &SystemNearOptions,
    run_id: RunId,
) -> Result<String, LinkError> {
    let remote = await_join(link, options)?;
    if remote.name() != options.seat.name {
        return Err(LinkError::BadInput(format!(
            "{}: the far side hosts participant `{}`, this seat is `{}`",
            link.description(),
            remote.name(),
            options.seat.name
        )));
    }
    let seat = &options.seat;
    let joined = SystemParticipant::join(SeatOptions {
        run_id,
        name: seat.name.clone(),
        ports: remote.ports(),
        fingerprint: remote.fingerprint,
        input_len: remote.input_len as usize,
        outputs_start: vec![0.0; remote.output_len as usize],
        join_timeout: options.attach_timeout,
        wait: seat.wait,
        pacing: seat.pacing,
        dt_ns: seat.step_ns(),
    });
    let verdict = match &joined {
        Ok(_) => Verdict::new(remote.nonce, true, "welcome"),
        Err(BusError::Refused(why)) => Verdict::new(remote.nonce, false, why),
        Err(_) => Verdict::new(remote.nonce, false, "the near side could not join the run"),
    };
    link.send(&LinkMessage::Verdict(verdict))?;
    let mut participant = joined?;
    let mut relay = Relay {
        link,
        output_len: remote.output_len as usize,
        blocking: link_wait(
            seat.wait
                .strategy
                .unwrap_or_else(|| WaitStrategy::default_for(seat.pacing)),
            seat.pacing,
        ),
        error: None,
    };
    let served = participant.serve_with(&mut relay);
    let Relay { link, error, .. } = relay;
    link.set_ticking(false);
    match (served, error) {
        (Ok(()), _) => {}
        (Err(_), Some(e)) => return Err(e),
        (Err(e), None) => return Err(e.into()),
    }
    link.send(&LinkMessage::Inputs(stop_header(), Vec::new()))?;
    await_finished(link, "stopped")
}

/// The header of a Stop: the run is over.
fn stop_header() -> SystemHeader {
    SystemHeader {
        flags: SYSTEM_FLAG_STOP,
        ..SystemHeader::default()
    }
}

/// Announces the seat until the far participant's join arrives.
fn await_join(
    link: &mut LinkSession,
    options: &SystemNearOptions,
) -> Result<SystemJoin, LinkError> {
    let announcement = LinkMessage::Seat(options.seat.assignments().join("\n"));
    let name = &options.seat.name;
    link.send(&announcement)?;
    let mut next_announcement_ns = monotonic_ns() + ALIVE_PERIOD.as_nanos() as u64;
    await_message(
        link,
        options.attach_timeout,
        |link| {
            format!(
                "{}: participant `{name}` did not join on the far side",
                link.description()
            )
        },
        |link, message| {
            let taken = match message {
                Some(LinkMessage::Join(join)) => return Ok(Some(*join)),
                Some(LinkMessage::Alive { .. }) | None => None,
                Some(LinkMessage::Lost(why)) => return Err(remote_lost(link, why)),
                Some(LinkMessage::BadInput(why)) => return Err(remote_bad_input(link, why)),
                Some(other) => return Err(unexpected(&other, "waiting for a join")),
            };
            if monotonic_ns() >= next_announcement_ns {
                link.send(&announcement)?;
                next_announcement_ns = monotonic_ns() + ALIVE_PERIOD.as_nanos() as u64;
            }
            Ok(taken)
        },
    )
}

/// The near side's answer to every request: the far participant's.
struct Relay<'a> {
    link: &'a mut LinkSession,
    output_len: usize,
    /// How long to block on the link per pass while the answer is due ([`link_wait`]).
    blocking: Duration,
    /// What ended the relay (the bus runtime only carries its text).
    error: Option<LinkError>,
}

impl Relay<'_> {
    fn ask(&mut self, request: Request, outputs: &mut [f64]) -> Result<u64, LinkError> {
        // From the first request on, the ticks run.
        self.link.set_ticking(true);
        let header = SystemHeader {
            tick: request.tick(),
            flags: request.flags(),
            ..SystemHeader::default()
        };
        let inputs = match request {
            Request::Step { inputs, .. } => inputs.to_vec(),
            Request::Publish { .. } => Vec::new(),
        };
        self.link.send(&LinkMessage::Inputs(header, inputs))?;
        loop {
            while let Some(message) = self.link.receive_within(self.blocking)? {
                match message {
                    LinkMessage::Outputs(answer, values) => {
                        if answer.tick != header.tick || values.len() != self.output_len {
                            return Err(LinkError::Protocol(format!(
                                "the far side answered tick {} with {} values, for tick {} \
                                 with {} values",
                                answer.tick,
                                values.len(),
                                header.tick,
                                self.output_len
                            )));
                        }
                        outputs.copy_from_slice(&values);
                        return Ok(answer.step_ns);
                    }
                    LinkMessage::Alive { .. } | LinkMessage::Join(_) => {}
                    LinkMessage::Lost(why) => return Err(remote_lost(self.link, why)),
                    other => return Err(unexpected(&other, "waiting for outputs")),
                }
            }
            self.link.keep_alive()?;
            check_signals()?;
            if self.blocking.is_zero() {
                std::thread::yield_now();
            }
        }
    }

    fn drain(&mut self) -> Result<(), LinkError> {
        while let Some(message) = self.link.try_receive()? {
            match message {
                LinkMessage::Lost(why) => return Err(remote_lost(self.link, why)),
                // Re-sent joins of the admitted participant, alive messages.
                LinkMessage::Join(_) | LinkMessage::Alive { .. } => {}
                other => return Err(unexpected(&other, "waiting for inputs")),
            }
        }
        self.link.keep_alive()
    }

    fn keep<T>(&mut self, outcome: Result<T, LinkError>) -> Result<T, String> {
        outcome.map_err(|e| {
            let message = e.to_string();
            self.error = Some(e);
            message
        })
    }
}

impl Answer for Relay<'_> {
    fn answer(&mut self, request: Request, outputs: &mut [f64]) -> Result<Option<u64>, String> {
        let asked = self.ask(request, outputs);
        self.keep(asked).map(Some)
    }

    fn idle(&mut self) -> Result<(), String> {
        let drained = self.drain();
        self.keep(drained)
    }
}

#[derive(Debug, Clone)]
pub struct SystemFarOptions {
    /// The run on this host; the participant joins it.
    pub run_id: RunId,
    /// The participant hosted here: its name in the system.
    pub name: String,
    /// How long to wait for the near side's seat and the participant's join.
    pub attach_timeout: Duration,
    pub wait: WaitSettings,
    /// Start the participant with this command line and the seat's environment (empty: it is
    /// started separately, with the environment this side prints).
    pub command: Vec<String>,
    pub link: LinkSettings,
}

/// Runs the far side to the end of the run; returns how the participant exited.
pub fn run_far(options: &SystemFarOptions) -> Result<String, LinkError> {
    let (prepared, node) = far::start(&options.link)?;
    // As the orchestrator: the join services last, so once they exist the seat's do too.
    let services = SeatServices::new(&node, &options.run_id, &options.name, Access::Create)?;
    let handshake = JoinServices::new(&node, &options.run_id, Access::Create)?;
    let mut link = LinkSession::open(Side::Far, &options.link, prepared.config, None)?;
    eprintln!(
        "imp-link far: run {} on this host, {}; waiting up to {:?} for the seat of participant \
         `{}` from the near side",
        options.run_id,
        link.description(),
        options.attach_timeout,
        options.name
    );
    let outcome =
        SeatHost::new(&services, &handshake).and_then(|mut host| host.run(&mut link, options));
    far::report_failure(&mut link, &outcome);
    drop((handshake, services, node));
    far::end(link, outcome)
}

/// The one seat this host serves.
struct SeatHost<'a> {
    services: &'a SeatServices,
    joins: Subscriber<ipc::Service, SystemJoin, ()>,
    verdicts: Publisher<ipc::Service, Verdict, ()>,
    /// Created when the participant's join says how many inputs it takes.
    inputs: Option<SeatPublisher>,
    outputs: SeatSubscriber,
    local: Option<LocalParticipant>,
    next_housekeeping_ns: u64,
}

impl<'a> SeatHost<'a> {
    fn new(services: &'a SeatServices, handshake: &JoinServices) -> Result<Self, LinkError> {
        Ok(SeatHost {
            services,
            joins: handshake
                .join
                .subscriber_builder()
                .create()
                .map_err(ice("join subscriber"))?,
            verdicts: handshake
                .verdict
                .publisher_builder()
                .create()
                .map_err(ice("verdict publisher"))?,
            inputs: None,
            outputs: seat_subscriber(&services.outputs)?,
            local: None,
            next_housekeeping_ns: 0,
        })
    }

    fn run(
        &mut self,
        link: &mut LinkSession,
        options: &SystemFarOptions,
    ) -> Result<String, LinkError> {
        let seat = self.await_seat(link, options)?;
        if options.command.is_empty() {
            eprintln!(
                "imp-link far: waiting up to {:?} for participant `{}`, started with this \
                 environment: {}",
                options.attach_timeout,
                options.name,
                seat.assignments().join(" ")
            );
        }
        self.local = Some(LocalParticipant::start(
            format!("participant `{}`", options.name),
            &options.command,
            &seat.to_vars(),
        )?);
        let outcome = self
            .admit(link, options)
            .and_then(|()| self.relay(link, &seat));
        link.set_ticking(false);
        let grace = match outcome {
            Ok(()) => EXIT_GRACE,
            Err(_) => {
                // The run is over for this host: say so to the participant, as the
                // orchestrator would.
                if let Some(inputs) = &self.inputs {
                    let _ = send_values(inputs, stop_header(), &[]);
                }
                EXIT_GRACE_AFTER_FAILURE
            }
        };
        let services = self.services;
        let left = || {
            services.inputs.dynamic_config().number_of_subscribers() == 0
                && services.outputs.dynamic_config().number_of_publishers() == 0
        };
        let exited = match &mut self.local {
            Some(local) => local.await_exit(link, grace, left),
            None => "never started".into(),
        };
        outcome?;
        let report = format!("participant `{}` on the far host: {exited}", options.name);
        link.send(&LinkMessage::Finished(report.clone()))?;
        Ok(report)
    }

    /// The near side's seat: its environment, with this host's run and wait settings.
    fn await_seat(
        &mut self,
        link: &mut LinkSession,
        options: &SystemFarOptions,
    ) -> Result<SeatEnvironment, LinkError> {
        let name = &options.name;
        await_message(
            link,
            options.attach_timeout,
            |link| {
                format!(
                    "{}: no near side announced the seat of `{name}`",
                    link.description()
                )
            },
            |link, message| match message {
                Some(LinkMessage::Seat(text)) => {
                    let var = |key: &str| {
                        text.lines().find_map(|line| {
                            let (k, value) = line.split_once('=')?;
                            (k == key).then(|| value.to_string())
                        })
                    };
                    let seat = SeatEnvironment::from_vars(var)
                        .map_err(|e| LinkError::Protocol(format!("the near side's seat: {e}")))?;
                    if seat.name != *name {
                        return Err(LinkError::BadInput(format!(
                            "{}: the near side stands in for participant `{}`, this far side \
                             hosts `{name}` (--participant)",
                            link.description(),
                            seat.name,
                        )));
                    }
                    Ok(Some(SeatEnvironment {
                        run_id: options.run_id.to_string(),
                        wait: options.wait,
                        ..seat
                    }))
                }
                Some(LinkMessage::Alive { .. }) | None => Ok(None),
                Some(other) => from_near(link, other).map(|()| None),
            },
        )
    }

    /// Until the orchestrator, across the link, has admitted the participant.
    fn admit(
        &mut self,
        link: &mut LinkSession,
        options: &SystemFarOptions,
    ) -> Result<(), LinkError> {
        let deadline_ns = monotonic_ns() + options.attach_timeout.as_nanos() as u64;
        // The join being admitted; others are refused here (one participant per link).
        let mut pending: Option<SystemJoin> = None;
        loop {
            while let Some(sample) = self.joins.receive().map_err(ice("receive join"))? {
                let join: SystemJoin = *sample;
                if join.magic != SYSTEM_JOIN_MAGIC {
                    continue;
                }
                let refusal = match &pending {
                    _ if join.name() != options.name => Some(format!(
                        "this host serves participant `{}` of the run only",
                        options.name
                    )),
                    Some(first) if first.nonce != join.nonce => Some(format!(
                        "participant `{}` (pid {}) is being admitted already",
                        options.name, first.pid
                    )),
                    Some(_) => None,
                    None => {
                        eprintln!(
                            "imp-link far: participant `{}` (pid {}) joined, asking the \
                             orchestrator across the link",
                            options.name, join.pid
                        );
                        self.inputs = Some(seat_publisher(
                            &self.services.inputs,
                            join.input_len as usize,
                            ORCHESTRATOR_SILENCE_LIMIT,
                        )?);
                        link.send(&LinkMessage::Join(Box::new(join)))?;
                        pending = Some(join);
                        None
                    }
                };
                if let Some(why) = refusal {
                    self.verdicts
                        .send_copy(Verdict::new(join.nonce, false, &why))
                        .map_err(ice("send verdict"))?;
                }
            }
            while let Some(message) = link.try_receive()? {
                match (message, &pending) {
                    (LinkMessage::Verdict(verdict), Some(join)) => {
                        self.verdicts
                            .send_copy(Verdict::new(
                                join.nonce,
                                verdict.is_accepted(),
                                &verdict.message(),
                            ))
                            .map_err(ice("send verdict"))?;
                        if !verdict.is_accepted() {
                            std::thread::sleep(REFUSAL_LINGER);
                            return Err(LinkError::Participant(format!(
                                "the orchestrator refused participant `{}`: {}",
                                options.name,
                                verdict.message()
                            )));
                        }
                        eprintln!(
                            "imp-link far: participant `{}` (pid {}) admitted",
                            options.name, join.pid
                        );
                        if let Some(local) = &mut self.local {
                            local.admitted(join.pid);
                        }
                        return Ok(());
                    }
                    // The near side has not seen the join yet.
                    (LinkMessage::Seat(_), Some(join)) => {
                        link.send(&LinkMessage::Join(Box::new(*join)))?
                    }
                    (LinkMessage::Seat(_), None) => {}
                    (other, _) => from_near(link, other)?,
                }
            }
            self.housekeeping(link, monotonic_ns())?;
            if monotonic_ns() > deadline_ns {
                return Err(LinkError::Timeout(format!(
                    "participant `{}` did not join run {} within {:?}",
                    options.name, options.run_id, options.attach_timeout
                )));
            }
            std::thread::sleep(IDLE_POLL);
        }
    }

    /// Publishes every inputs sample from the link and sends each answer back, until Stop.
    fn relay(&mut self, link: &mut LinkSession, seat: &SeatEnvironment) -> Result<(), LinkError> {
        let inputs = self
            .inputs
            .take()
            .expect("created when the participant joined");
        let relayed = self.relay_on(&inputs, link, seat);
        self.inputs = Some(inputs);
        relayed
    }

    fn relay_on(
        &mut self,
        inputs: &SeatPublisher,
        link: &mut LinkSession,
        seat: &SeatEnvironment,
    ) -> Result<(), LinkError> {
        let waiter = Waiter::new(seat.wait, seat.pacing, seat.step_ns());
        let blocking = link_wait(waiter.strategy, seat.pacing);
        let mut awaiting_link = true;
        let mut polls = 0u32;
        loop {
            let block_for = match awaiting_link {
                true => blocking.min(Duration::from_nanos(
                    self.next_housekeeping_ns.saturating_sub(monotonic_ns()),
                )),
                false => Duration::ZERO,
            };
            let mut passed = false;
            let mut wait = block_for;
            while let Some(message) = link.receive_within(wait)? {
                wait = Duration::ZERO;
                match message {
                    LinkMessage::Inputs(header, values) => {
                        send_values(inputs, header, &values)?;
                        if header.has(SYSTEM_FLAG_STOP) {
                            return Ok(());
                        }
                        link.set_ticking(true);
                        awaiting_link = false;
                        passed = true;
                    }
                    LinkMessage::Seat(_) => {}
                    other => from_near(link, other)?,
                }
            }
            if let Some(sample) = self.outputs.receive().map_err(ice("receive outputs"))? {
                let header = *sample.user_header();
                link.send(&LinkMessage::Outputs(header, sample.payload().to_vec()))?;
                awaiting_link = true;
                passed = true;
            }
            let now = monotonic_ns();
            if now >= self.next_housekeeping_ns {
                self.housekeeping(link, now)?;
            }
            match passed {
                true => polls = 0,
                // This pass has waited on the link already.
                false if !block_for.is_zero() => {}
                false => {
                    waiter.backoff(polls);
                    polls = polls.saturating_add(1);
                }
            }
        }
    }

    /// The link's liveness, the participant's, signals.
    fn housekeeping(&mut self, link: &mut LinkSession, now: u64) -> Result<(), LinkError> {
        self.next_housekeeping_ns = now + HOUSEKEEPING_PERIOD_NS;
        link.keep_alive()?;
        if let Some(gone) = self.local.as_mut().and_then(LocalParticipant::gone) {
            return Err(gone);
        }
        check_signals()
    }
}
