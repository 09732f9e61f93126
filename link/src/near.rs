//! The near side, on the orchestrator's host: joins the run as the stand-in of the participant
//! on the other host, with its own pid and ports, and relays between the local bus and the link.
//!
//! Order (docs/cross-host.md): the far side's participant says hello → forwarded to the
//! orchestrator under this process's pid → the verdict goes back → the far side reports its
//! participant's ports ("ready") → only then does this process create its own ports, so the
//! orchestrator's Start cannot overtake the remote ports. Per tick: one sample each way, polled
//! on both the bus and the link, no discovery.

use std::time::Duration;

use imp_bus::clock::monotonic_ns;
use imp_bus::wait::Waiter;
use imp_bus::BusError;
use imp_loop_wire::{ControlSample, Hello, Role, StartParams};
use imp_loop_wire::{ControllerParticipant, JoinOptions, Participant, PlantParticipant};
use imp_schemas::{StopReason, Verdict};

use crate::session::{link_wait, LinkSession, Side};
use crate::wire::{LinkMessage, LoopSample};
use crate::{LinkError, LinkSettings};

/// How long to wait, after Stop, for the far side to report that its participant has exited
/// (it allows its participant 5 s after a completed run).
const FINISH_WAIT: Duration = Duration::from_secs(7);
/// Sleep between polls while nothing is time critical.
pub(crate) const IDLE_POLL: Duration = Duration::from_micros(500);

#[derive(Debug, Clone)]
pub struct NearOptions {
    /// The role of the participant on the other host.
    pub role: Role,
    /// The local run to join (`name` is ignored: the remote participant's name is used).
    pub join: JoinOptions,
    /// How long to wait for the far side's first hello.
    pub attach_timeout: Duration,
    pub link: LinkSettings,
}

/// Runs the near side to the end of the run; returns how the remote participant finished.
pub fn run(options: &NearOptions) -> Result<String, LinkError> {
    let mut link = open(&options.link, options.join.run_id.as_str())?;
    eprintln!(
        "imp-link near: {} waiting up to {:?} for the remote {}",
        link.description(),
        options.attach_timeout,
        options.role.as_str()
    );
    let outcome = match options.role {
        Role::Controller => stand_in(&mut link, options, |o, h, f| {
            ControllerParticipant::join_on_behalf(o, h, f)
        }),
        Role::Plant => stand_in(&mut link, options, |o, h, f| {
            PlantParticipant::join_on_behalf(o, h, f)
        }),
    };
    end(link, outcome, |_| false)
}

/// The near side's session on run `run_id`, after saying how the link is protected.
pub(crate) fn open(settings: &LinkSettings, run_id: &str) -> Result<LinkSession, LinkError> {
    let prepared = settings.prepare()?;
    eprintln!("imp-link near: {}", prepared.security);
    imp_bus::signals::install();
    LinkSession::open(Side::Near, settings, prepared.config, Some(run_id))
}

/// Ends the session after `outcome`: closed in order after a success, or after an error
/// that is `unhurried` (the far side still has to read what was sent); otherwise the far side
/// is told at once instead of waiting for the silence limit.
pub(crate) fn end(
    mut link: LinkSession,
    outcome: Result<String, LinkError>,
    unhurried: impl Fn(&LinkError) -> bool,
) -> Result<String, LinkError> {
    match &outcome {
        Ok(_) => link.close(),
        Err(e) if unhurried(e) => link.close(),
        Err(e) => {
            let _ = link.send(&LinkMessage::Lost(format!("near side: {e}")));
            link.abandon();
        }
    }
    outcome
}

type OnVerdict<'a> = &'a mut dyn FnMut(&Verdict) -> Result<(), BusError>;

fn stand_in<Out: LoopSample, In: LoopSample>(
    link: &mut LinkSession,
    options: &NearOptions,
    join: impl FnOnce(&JoinOptions, Hello, OnVerdict) -> Result<Participant<Out, In>, BusError>,
) -> Result<String, LinkError> {
    let remote = first_hello(link, options)?;
    let mut hello = remote;
    hello.pid = std::process::id();
    hello.name = imp_schemas::encode_text(&format!("{} via link", remote.name()));

    let mut link_error = None;
    let mut on_verdict = |verdict: &Verdict| {
        forward_verdict(link, options, &remote, verdict).map_err(|e| {
            let message = e.to_string();
            link_error = Some(e);
            BusError::Protocol(message)
        })
    };
    let joined = join(&options.join, hello, &mut on_verdict);
    if let Some(e) = link_error {
        return Err(e);
    }
    let mut participant = joined?;
    let start = wait_for_start(link, &mut participant)?;
    link.send(&LinkMessage::Control(ControlSample::start(
        &start,
        monotonic_ns(),
    )))?;
    link.set_ticking(true);
    let relayed = relay(link, &mut participant, &options.join, &start);
    link.set_ticking(false);
    match relayed {
        Ok(()) => {}
        Err(LinkError::Bus(BusError::Stopped(reason))) => return finish(link, reason),
        Err(e) => return Err(e),
    }
    let reason = loop {
        match participant.try_start() {
            Ok(None) => {}
            Ok(Some(_)) => {
                return Err(BusError::Protocol("Start after the last tick".into()).into())
            }
            Err(BusError::Stopped(reason)) => break reason,
            Err(e) => return Err(e.into()),
        }
        drain_idle(link)?;
        std::thread::sleep(IDLE_POLL);
    };
    finish(link, reason)
}

/// The far side's participant's hello (it re-sends until it has a verdict).
fn first_hello(link: &mut LinkSession, options: &NearOptions) -> Result<Hello, LinkError> {
    let role = options.role.as_str();
    await_message(
        link,
        options.attach_timeout,
        |link| {
            format!(
                "{}: no {role} said hello on the far side",
                link.description()
            )
        },
        |link, message| match message {
            Some(LinkMessage::Hello(hello)) => Ok(Some(hello)),
            Some(LinkMessage::Alive { .. }) | None => Ok(None),
            Some(LinkMessage::Lost(why)) => Err(remote_lost(link, why)),
            Some(LinkMessage::BadInput(why)) => Err(remote_bad_input(link, why)),
            Some(other) => Err(unexpected(&other, "waiting for a hello")),
        },
    )
}

/// Polls the link every [`IDLE_POLL`] until `take` makes something of what arrived (`None`:
/// nothing did), keeping the link alive and watching for signals; after `timeout` the error
/// is `late`'s text (what did not come) and how long it was waited for.
pub(crate) fn await_message<T>(
    link: &mut LinkSession,
    timeout: Duration,
    late: impl FnOnce(&LinkSession) -> String,
    mut take: impl FnMut(&mut LinkSession, Option<LinkMessage>) -> Result<Option<T>, LinkError>,
) -> Result<T, LinkError> {
    let deadline_ns = monotonic_ns() + timeout.as_nanos() as u64;
    loop {
        let message = link.try_receive()?;
        if let Some(taken) = take(link, message)? {
            return Ok(taken);
        }
        link.keep_alive()?;
        check_signals()?;
        if monotonic_ns() > deadline_ns {
            return Err(LinkError::Timeout(format!(
                "{} within {timeout:?}",
                late(link)
            )));
        }
        std::thread::sleep(IDLE_POLL);
    }
}

/// Sends the verdict across; after an admission, waits until the far side is ready.
fn forward_verdict(
    link: &mut LinkSession,
    options: &NearOptions,
    remote: &Hello,
    verdict: &Verdict,
) -> Result<(), LinkError> {
    link.send(&LinkMessage::Verdict(*verdict))?;
    if !verdict.is_accepted() {
        return Ok(());
    }
    let role = options.role.as_str();
    await_message(
        link,
        options.join.join_timeout,
        |link| {
            format!(
                "{}: the remote {role} was admitted but its ports did not appear",
                link.description()
            )
        },
        |link, message| match message {
            Some(LinkMessage::Ready) => Ok(Some(())),
            // The verdict crossed a re-sent hello: answer it again.
            Some(LinkMessage::Hello(hello)) if hello.nonce == remote.nonce => {
                link.send(&LinkMessage::Verdict(*verdict)).map(|()| None)
            }
            Some(LinkMessage::Alive { .. }) | None => Ok(None),
            Some(LinkMessage::Lost(why)) => Err(remote_lost(link, why)),
            Some(other) => Err(unexpected(&other, "waiting for ready")),
        },
    )
}

fn wait_for_start<Out: LoopSample, In: LoopSample>(
    link: &mut LinkSession,
    participant: &mut Participant<Out, In>,
) -> Result<StartParams, LinkError> {
    loop {
        if let Some(start) = participant.try_start()? {
            return Ok(start);
        }
        drain_idle(link)?;
        std::thread::sleep(IDLE_POLL);
    }
}

/// Relays until the final state has passed. A Stop from the orchestrator comes back as
/// `Err(Bus(Stopped))`. Lock-step tells which input comes next: after a sample went across,
/// the answer comes from the link ([`link_wait`] says whether to block on it).
fn relay<Out: LoopSample, In: LoopSample>(
    link: &mut LinkSession,
    participant: &mut Participant<Out, In>,
    join: &JoinOptions,
    start: &StartParams,
) -> Result<(), LinkError> {
    let mut waiter = Waiter::new(join.wait, start.pacing, start.dt_ns());
    let mut polls = 0u32;
    let blocking = link_wait(waiter.strategy, start.pacing);
    let mut awaiting_link = Out::OPENS_A_TICK;
    loop {
        let mut passed = None;
        if let Some(sample) = participant.try_receive()? {
            link.send(&sample.into_message())?;
            passed = Some((sample.is_final(), sample.next_state_tick()));
            awaiting_link = true;
        }
        let block_for = match awaiting_link {
            true => blocking,
            false => Duration::ZERO,
        };
        let mut wait = block_for;
        while let Some(message) = link.receive_within(wait)? {
            wait = Duration::ZERO;
            match Out::from_message(&message) {
                Some(sample) => {
                    participant.send(sample)?;
                    passed = Some((sample.is_final(), sample.next_state_tick()));
                    awaiting_link = false;
                }
                None => match message {
                    LinkMessage::Alive { .. } => {}
                    LinkMessage::Lost(why) => return Err(remote_lost(link, why)),
                    other => return Err(unexpected(&other, "relaying")),
                },
            }
        }
        link.keep_alive()?;
        match passed {
            Some((true, _)) => return Ok(()),
            Some((false, next_state)) => {
                polls = 0;
                if let Some(tick) = next_state {
                    waiter.nap_before(start.tick_start_ns(tick));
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

/// Forwards Stop and waits for the far side's report on its participant.
fn finish(link: &mut LinkSession, reason: StopReason) -> Result<String, LinkError> {
    link.send(&LinkMessage::Control(ControlSample::stop(
        reason,
        monotonic_ns(),
    )))?;
    await_finished(link, &format!("stopped ({reason:?})"))
}

/// After Stop went across: the far side's report on its participant's exit.
pub(crate) fn await_finished(link: &mut LinkSession, stopped: &str) -> Result<String, LinkError> {
    let deadline_ns = monotonic_ns() + FINISH_WAIT.as_nanos() as u64;
    loop {
        while let Some(message) = link.try_receive()? {
            match message {
                LinkMessage::Finished(how) => return Ok(format!("{stopped}; {how}")),
                LinkMessage::Lost(why) => return Err(remote_lost(link, why)),
                // A sample still in flight when the orchestrator stopped early.
                _ => {}
            }
        }
        link.keep_alive()?;
        if monotonic_ns() > deadline_ns {
            return Err(LinkError::Timeout(format!(
                "{}: the far side did not report its participant's exit within {FINISH_WAIT:?}",
                link.description()
            )));
        }
        std::thread::sleep(IDLE_POLL);
    }
}

/// Between bus polls while nothing is due from the link: keeps it alive, notices a loss.
fn drain_idle(link: &mut LinkSession) -> Result<(), LinkError> {
    while let Some(message) = link.try_receive()? {
        match message {
            LinkMessage::Lost(why) => return Err(remote_lost(link, why)),
            // Re-sent hellos of the admitted participant, alive messages.
            LinkMessage::Hello(_) | LinkMessage::Alive { .. } => {}
            other => return Err(unexpected(&other, "waiting for Start or Stop")),
        }
    }
    link.keep_alive()?;
    check_signals()
}

pub(crate) fn check_signals() -> Result<(), LinkError> {
    match imp_bus::signals::termination_signal() {
        Some(signal) => Err(BusError::Terminated(signal).into()),
        None => Ok(()),
    }
}

pub(crate) fn remote_lost(link: &LinkSession, why: String) -> LinkError {
    LinkError::RemoteLost {
        link: link.description().to_string(),
        why,
    }
}

pub(crate) fn remote_bad_input(link: &LinkSession, why: String) -> LinkError {
    LinkError::RemoteBadInput {
        link: link.description().to_string(),
        why,
    }
}

pub(crate) fn unexpected(message: &LinkMessage, while_doing: &str) -> LinkError {
    LinkError::Protocol(format!("unexpected {message:?} while {while_doing}"))
}
