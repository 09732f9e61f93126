//! A system (of a scenario or an SSP file) with every participant in its own process
//! (docs/systems.md, "On the bus").
//!
//! The orchestrator is the master and the only hop between participants: it holds every output
//! value, sends each participant its inputs in the step order of the master algorithm and waits
//! for its outputs (docs/protocol.md, "Systems on the bus"):
//!
//! 1. create each participant's `inputs` and `outputs` services, then the join services;
//! 2. spawn `orchestrator participant --name NAME ...` per participant (or wait for one started
//!    by hand, [`SystemBusOptions::attach`]) and admit each one whose port-list fingerprint is
//!    the system's: a mismatch is bad input, naming both lists, and nothing runs;
//! 3. tick 0 starts with a Publish to every participant (its outputs without feedthrough at
//!    t_0); then per tick, Gauss-Seidel: one participant after the other in the step order,
//!    inputs out, outputs back; Jacobi: every participant's inputs out, then every answer. An
//!    answer carries the outputs with feedthrough of tick k and those without of tick k+1, so
//!    a tick costs one round trip per participant;
//! 4. every answered tick is one row of trace.csv; a Stop ends every participant.
//!
//! A participant that exits, hangs or stalls ends the run within the housekeeping period
//! (1 ms) or the stall timeout, naming it; the rows done stay whole.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use hdrhistogram::Histogram;
use imp_bus::clock::{monotonic_ns, process_cpu_s};
use imp_bus::join::HOUSEKEEPING_PERIOD_NS;
use imp_bus::services::Access;
use imp_bus::system::{
    seat_publisher, seat_subscriber, send_values, JoinServices, SeatEnvironment, SeatPublisher,
    SeatServices, SeatSubscriber,
};
use imp_bus::wait::Waiter;
use imp_bus::{signals, RunId, WaitSettings};
use imp_recording::SystemRow;
use imp_schemas::{
    Pacing, SystemHeader, SystemJoin, Verdict, SYSTEM_FLAG_FINAL, SYSTEM_FLAG_PUBLISH,
    SYSTEM_FLAG_STOP, SYSTEM_JOIN_MAGIC,
};
use imp_system::{fingerprint, port_list, Master, Plan, SeatWiring, System, Wiring};
use serde::Serialize;

use super::{ParticipantTable, SystemTrace};
use crate::cosim::liveness::Watchdog;
use crate::cosim::processes::{
    cpu_s, locate_program, pid_alive, ParticipantProcess, EXIT_GRACE, EXIT_GRACE_AFTER_FAILURE,
    EXIT_GRACE_AFTER_STALL,
};
use crate::cosim::{
    default_stall_timeout, link_security, link_side_args, locate_binary, BusRunError, Percentiles,
};
use crate::scenario::Scenario;
use crate::ssp_system::CheckedSsp;

/// A refused participant has this long to read its verdict (and exit) before the run's
/// services go.
const REFUSAL_LINGER: Duration = Duration::from_secs(2);
/// Realtime: tick 0 starts this long after the last participant was admitted.
const REALTIME_LEAD_NS: u64 = 20_000_000;

/// What a system run on the bus takes from where the system came from: its step, length and
/// pacing, and how each participant comes to the bus.
#[derive(Debug, Clone)]
pub struct BusSchedule {
    /// The bus step [s].
    pub dt_s: f64,
    pub steps: u64,
    pub pacing: Pacing,
    /// `launch[i]` for `system.participants[i]`.
    pub launch: Vec<SeatLaunch>,
}

/// Who starts a participant's process.
#[derive(Debug, Clone, PartialEq)]
pub enum SeatLaunch {
    /// `orchestrator participant --name NAME ...` builds it from the same file.
    BuiltIn,
    /// A program of the user's: this command (program, arguments) or, `None`, started by hand.
    External(Option<Vec<String>>),
    /// No process: the master gives this participant's recorded outputs, tick by tick (a
    /// replay of another participant against a recording).
    Recorded(RecordedSeat),
}

/// A recording's rows (every participant's outputs, as trace.csv has them): a recorded seat
/// takes its own outputs from them, where its wiring puts them.
pub type RecordedSeat = Arc<Vec<SystemRow>>;

impl BusSchedule {
    /// The bus step [ns].
    fn dt_ns(&self) -> u64 {
        (self.dt_s * 1e9).round() as u64
    }

    /// The schedule of a system scenario: its step, length, pacing and external participants.
    pub fn of_scenario(scenario: &Scenario) -> BusSchedule {
        let launch = scenario
            .participant_tables()
            .iter()
            .map(|table| match table {
                ParticipantTable::External { command, .. } => SeatLaunch::External(command.clone()),
                _ => SeatLaunch::BuiltIn,
            })
            .collect();
        BusSchedule {
            dt_s: scenario.dt_s(),
            steps: scenario.steps(),
            pacing: scenario.bus.pacing,
            launch,
        }
    }

    /// The schedule of an SSP system: its step and stop time, every FMU built in.
    pub fn of_ssp(ssp: &CheckedSsp, pacing: Pacing) -> BusSchedule {
        BusSchedule {
            dt_s: ssp.step_size_s,
            steps: ssp.ticks(),
            pacing,
            launch: vec![SeatLaunch::BuiltIn; ssp.system.participants.len()],
        }
    }
}

/// Settings of a system run on the bus that are not part of the system's file.
#[derive(Debug, Clone)]
pub struct SystemBusOptions {
    /// Services live under `imp/<run_id>/`; `None` = a fresh id.
    pub run_id: Option<String>,
    /// How the orchestrator and the participants wait (`strategy: None` = the pacing's default).
    pub wait: WaitSettings,
    /// Directory holding the `orchestrator` binary the participants run; `None` = next to this
    /// executable.
    pub bin_dir: Option<PathBuf>,
    /// Abort when no tick completes for this long; `None` = [`default_stall_timeout`].
    pub stall_timeout: Option<Duration>,
    /// Spawn no process for this participant: admit the first one of that name that joins
    /// within `attach_timeout` (started by hand with `orchestrator participant`).
    pub attach: Option<String>,
    /// How long to wait for every participant to join.
    pub attach_timeout: Duration,
    /// What follows `orchestrator participant --name NAME --run-id ID`: the system's file and
    /// the command-line overrides of this run.
    pub participant_args: Vec<String>,
    /// A participant on another host (docs/cross-host.md): `imp-link near` takes its seat.
    pub remote: Option<RemoteSeat>,
}

/// A participant on another host behind `imp-link far --participant NAME`: the run starts
/// `imp-link near --participant NAME` in its seat, with the seat's environment, and watches
/// it as it watches any participant process.
#[derive(Debug, Clone)]
pub struct RemoteSeat {
    pub name: String,
    /// `imp-link near` flags that say where the link is and how it is protected: `--listen`,
    /// `--connect`, `--zenoh-config`, `--tls`, `--insecure-link`, `--cpu`.
    pub link_args: Vec<String>,
}

impl RemoteSeat {
    /// What `summary.json` says of it.
    fn describe(&self) -> String {
        format!(
            "participant `{}` on another host across the zenoh link, {}",
            self.name,
            link_security(&self.link_args)
        )
    }
}

impl Default for SystemBusOptions {
    fn default() -> Self {
        SystemBusOptions {
            run_id: None,
            wait: WaitSettings::default(),
            bin_dir: None,
            stall_timeout: None,
            attach: None,
            attach_timeout: Duration::from_secs(60),
            participant_args: Vec::new(),
            remote: None,
        }
    }
}

/// One participant's figures over the ticks it answered.
#[derive(Debug, Clone, Serialize)]
pub struct SeatFigures {
    pub name: String,
    pub pid: u32,
    /// Inputs sent by the orchestrator -> outputs received by it [ns].
    pub round_trip_ns: Percentiles,
    /// Inputs received by the participant -> outputs sent, as it reports it [ns].
    pub step_ns: Percentiles,
    /// CPU time of the participant process [s], read before Stop.
    pub cpu_s: Option<f64>,
}

/// What a system run on the bus reports beyond its trace (summary.json's `bus`).
#[derive(Debug, Clone, Serialize)]
pub struct SystemBusReport {
    pub run_id: String,
    pub wait_strategy: String,
    pub ticks: u64,
    /// Ticks from the start of tick 0 to the end of the last one, per second of wall clock.
    pub ticks_per_s: f64,
    /// Realtime: ticks that started later than one bus step after their schedule.
    pub late_ticks: u64,
    pub orchestrator_cpu_s: f64,
    pub participants: Vec<SeatFigures>,
    /// The participant on another host, and how its link is protected.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<String>,
}

/// A run that ended early.
#[derive(Debug)]
pub struct SystemBusFailure {
    pub error: BusRunError,
    /// The figures of the ticks done (`None` before tick 0).
    pub figures: Option<Box<SystemBusReport>>,
    /// Tick 0 was sent: the run was not refused at admission.
    pub started: bool,
}

/// One participant as the master sees it.
struct Seat {
    name: String,
    /// Its port-list fingerprint and port list.
    fingerprint: u64,
    ports: String,
    wiring: SeatWiring,
    inputs: Vec<f64>,
    /// Its outputs without feedthrough of the next tick, from its last answer.
    next: Vec<f64>,
    publisher: SeatPublisher,
    subscriber: SeatSubscriber,
    sent_ns: u64,
    round_trip: Histogram<u64>,
    step: Histogram<u64>,
    process: Option<ParticipantProcess>,
    /// Given from a recording instead of by a process.
    recorded: Option<RecordedSeat>,
    _services: SeatServices,
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

struct BusMaster {
    master: Master,
    order: Vec<usize>,
    seats: Vec<Seat>,
    /// Every output value, participants and ports in declaration order: one trace row.
    outputs: Vec<f64>,
    waiter: Waiter,
    watchdog: Watchdog,
    stall_timeout: Duration,
    rows: u64,
    next_housekeeping_ns: u64,
    late_ticks: u64,
    /// When tick 0 started and the last row was written [ns].
    first_tick_ns: u64,
    last_row_ns: u64,
}

/// Runs `system` with one process per participant; see the module documentation.
pub fn run_system_on_bus(
    schedule: &BusSchedule,
    system: &System,
    plan: &Plan,
    options: &SystemBusOptions,
    trace: &mut SystemTrace,
) -> Result<SystemBusReport, SystemBusFailure> {
    let refused = |error| SystemBusFailure {
        error,
        figures: None,
        started: false,
    };
    imp_bus::init_iceoryx_logging();
    imp_bus::clock::request_precise_sleep();
    imp_bus::cleanup::remove_dead_nodes();
    let run_id = match &options.run_id {
        Some(id) => RunId::new(id).map_err(|e| refused(e.into()))?,
        None => RunId::generate(),
    };
    let node = signals::create_node("imp-orchestrator").map_err(|e| refused(e.into()))?;
    let mut master =
        BusMaster::new(schedule, system, plan, options, &node, &run_id).map_err(refused)?;
    let join = JoinServices::new(&node, &run_id, Access::Create).map_err(|e| refused(e.into()))?;
    let outcome = master
        .spawn(schedule, options, &run_id)
        .and_then(|()| master.admit(&join, options));
    if let Err(error) = outcome {
        drop(master);
        imp_bus::cleanup::remove_dead_nodes();
        return Err(refused(error));
    }
    let orchestrator_cpu_at_start = process_cpu_s();
    let result = master.run(schedule, trace);
    let cpu = master.cpu();
    let stop_grace = match &result {
        Ok(()) => EXIT_GRACE,
        Err(BusRunError::Stalled { .. }) => EXIT_GRACE_AFTER_STALL,
        Err(_) => EXIT_GRACE_AFTER_FAILURE,
    };
    let reaped = master.stop(stop_grace);
    imp_bus::cleanup::remove_dead_nodes();
    let mut report = master.report(&run_id, process_cpu_s() - orchestrator_cpu_at_start, cpu);
    report.remote = options.remote.as_ref().map(RemoteSeat::describe);
    match result.and(reaped) {
        Ok(()) => Ok(report),
        Err(error) => Err(SystemBusFailure {
            error,
            figures: Some(Box::new(report)),
            started: true,
        }),
    }
}

/// `imp-link near --participant NAME` in the seat of a participant on another host; says on
/// stderr what to start there (`far_command`: the participant, empty when it is started by
/// hand).
fn remote_launch(
    remote: &RemoteSeat,
    environment: &SeatEnvironment,
    far_command: &[String],
    options: &SystemBusOptions,
) -> Result<Launch, BusRunError> {
    let name = &environment.name;
    let program = locate_binary("imp-link", options.bin_dir.as_deref())?;
    let seat_args = |side: &str| {
        link_side_args(
            side,
            ["--participant", name],
            &environment.run_id,
            &options.wait,
            options.attach_timeout,
            &remote.link_args,
        )
    };
    let far = match far_command {
        [] => String::new(),
        command => format!(" -- {}", command.join(" ")),
    };
    eprintln!(
        "orchestrator: run {}: participant `{name}` runs on another host; there, with the \
         other side's link flags: imp-link {}{far}",
        environment.run_id,
        seat_args("far")[..5].join(" ")
    );
    Ok(Launch::Process(
        format!("participant `{name}` (imp-link near, on another host)"),
        program,
        seat_args("near"),
        environment.to_vars(),
    ))
}

/// How one participant of a system run comes to the bus.
enum Launch {
    /// Started by the orchestrator: label, program, arguments, environment.
    Process(String, PathBuf, Vec<String>, Vec<(&'static str, String)>),
    /// Started by hand: what to start, for the message.
    ByHand(String),
    /// Not started: its outputs come from a recording.
    Recorded,
}

impl BusMaster {
    fn new(
        schedule: &BusSchedule,
        system: &System,
        plan: &Plan,
        options: &SystemBusOptions,
        node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
        run_id: &RunId,
    ) -> Result<BusMaster, BusRunError> {
        let stall_timeout = options
            .stall_timeout
            .unwrap_or_else(|| default_stall_timeout(schedule.dt_s));
        let Wiring {
            seats: wirings,
            outputs_start,
        } = Wiring::new(system, plan);
        let mut seats = Vec::with_capacity(wirings.len());
        for (participant, wiring) in system.participants.iter().zip(wirings) {
            let services = SeatServices::new(node, run_id, &participant.name, Access::Create)?;
            let publisher =
                seat_publisher(&services.inputs, wiring.inputs_start.len(), stall_timeout)?;
            let subscriber = seat_subscriber(&services.outputs)?;
            seats.push(Seat {
                name: participant.name.clone(),
                fingerprint: fingerprint(&participant.ports),
                ports: port_list(&participant.ports),
                inputs: wiring.inputs_start.clone(),
                next: outputs_start[wiring.outputs.clone()].to_vec(),
                wiring,
                publisher,
                subscriber,
                sent_ns: 0,
                round_trip: histogram(),
                step: histogram(),
                process: None,
                recorded: None,
                _services: services,
            });
        }
        for (seat, launch) in seats.iter_mut().zip(&schedule.launch) {
            if let SeatLaunch::Recorded(recorded) = launch {
                seat.recorded = Some(recorded.clone());
            }
        }
        let dt_ns = schedule.dt_ns();
        // Every participant process and the orchestrator poll.
        let processes = seats.iter().filter(|seat| seat.recorded.is_none()).count();
        let waiter =
            Waiter::new(options.wait, schedule.pacing, dt_ns).sharing_cores_with(processes + 1);
        Ok(BusMaster {
            master: plan.master,
            order: plan.order.clone(),
            seats,
            outputs: outputs_start,
            waiter,
            watchdog: Watchdog::new(stall_timeout, 0, monotonic_ns()),
            stall_timeout,
            rows: 0,
            next_housekeeping_ns: 0,
            late_ticks: 0,
            first_tick_ns: 0,
            last_row_ns: 0,
        })
    }

    /// Starts `orchestrator participant` for every built-in participant but the attached one,
    /// and its command for every external one that has one; the others are waited for. Every
    /// command's program is found before the first process starts.
    fn spawn(
        &mut self,
        schedule: &BusSchedule,
        options: &SystemBusOptions,
        run_id: &RunId,
    ) -> Result<(), BusRunError> {
        let binary = locate_binary("orchestrator", options.bin_dir.as_deref())?;
        let launches = self
            .seats
            .iter()
            .zip(&schedule.launch)
            .map(|(seat, launch)| {
                let label = format!("participant `{}`", seat.name);
                let attached = options.attach.as_deref() == Some(seat.name.as_str());
                if let SeatLaunch::Recorded(_) = launch {
                    return Ok(Launch::Recorded);
                }
                let built_in_args = || {
                    let mut args = vec![
                        "participant".to_string(),
                        "--name".into(),
                        seat.name.clone(),
                        "--run-id".into(),
                        run_id.to_string(),
                    ];
                    args.extend(options.participant_args.iter().cloned());
                    args
                };
                let environment = SeatEnvironment {
                    run_id: run_id.to_string(),
                    name: seat.name.clone(),
                    step_s: schedule.dt_s,
                    pacing: schedule.pacing,
                    wait: options.wait,
                };
                if let Some(remote) = options.remote.as_ref().filter(|r| r.name == seat.name) {
                    let far_command = match launch {
                        SeatLaunch::External(Some(command)) => command.clone(),
                        SeatLaunch::External(None) => Vec::new(),
                        _ => [vec!["orchestrator".to_string()], built_in_args()].concat(),
                    };
                    return remote_launch(remote, &environment, &far_command, options);
                }
                let SeatLaunch::External(command) = launch else {
                    let args = built_in_args();
                    return Ok(match attached {
                        true => {
                            Launch::ByHand(format!("{label} (orchestrator {})", args.join(" ")))
                        }
                        false => Launch::Process(label, binary.clone(), args, Vec::new()),
                    });
                };
                match command.as_deref() {
                    Some([program, args @ ..]) if !attached => {
                        let program = locate_program(program, options.bin_dir.as_deref())
                            .map_err(|e| BusRunError::Command(format!("{label}: command: {e}")))?;
                        Ok(Launch::Process(
                            label,
                            program,
                            args.to_vec(),
                            environment.to_vars(),
                        ))
                    }
                    _ => Ok(Launch::ByHand(format!(
                        "external {label}, started with this environment: {}",
                        environment.assignments().join(" ")
                    ))),
                }
            })
            .collect::<Result<Vec<_>, BusRunError>>()?;
        for (seat, launch) in self.seats.iter_mut().zip(launches) {
            match launch {
                Launch::Process(label, program, args, environment) => {
                    seat.process = Some(ParticipantProcess::spawn_named(
                        &label,
                        &program,
                        &args,
                        &environment,
                    )?);
                }
                Launch::ByHand(what) => eprintln!(
                    "orchestrator: run {run_id}: waiting up to {:?} for {what}",
                    options.attach_timeout
                ),
                Launch::Recorded => {}
            }
        }
        Ok(())
    }

    /// Answers joins until every participant is admitted. A participant whose port list is
    /// not the system's is refused, and so is the run (bad input).
    fn admit(
        &mut self,
        services: &JoinServices,
        options: &SystemBusOptions,
    ) -> Result<(), BusRunError> {
        let joins = services
            .join
            .subscriber_builder()
            .create()
            .map_err(|e| imp_bus::BusError::iceoryx("join subscriber", e))?;
        let verdicts = services
            .verdict
            .publisher_builder()
            .create()
            .map_err(|e| imp_bus::BusError::iceoryx("verdict publisher", e))?;
        let deadline_ns = monotonic_ns() + options.attach_timeout.as_nanos() as u64;
        let mut admitted: Vec<bool> = self.seats.iter().map(|s| s.recorded.is_some()).collect();
        while admitted.iter().any(|a| !a) {
            while let Some(sample) = joins
                .receive()
                .map_err(|e| imp_bus::BusError::iceoryx("receive join", e))?
            {
                let join: SystemJoin = *sample;
                if join.magic != SYSTEM_JOIN_MAGIC {
                    continue;
                }
                let (verdict, outcome) = self.decide(&join, &mut admitted);
                verdicts
                    .send_copy(verdict)
                    .map_err(|e| imp_bus::BusError::iceoryx("send verdict", e))?;
                if outcome.is_err() {
                    // Its verdict lives in this publisher's memory: tearing the run down at
                    // once can take it away before the participant has read it.
                    let since = std::time::Instant::now();
                    while pid_alive(join.pid) && since.elapsed() < REFUSAL_LINGER {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                outcome?;
            }
            if let Some(signal) = signals::termination_signal() {
                return Err(BusRunError::Interrupted { signal });
            }
            for seat in &mut self.seats {
                let Some(process) = seat.process.as_mut() else {
                    continue;
                };
                if let Some(why) = process.ended() {
                    let why = format!("{why} before it joined");
                    return Err(match process.refused_its_input() {
                        true => BusRunError::ParticipantRefusedInput(why),
                        false => BusRunError::ParticipantLost(why),
                    });
                }
            }
            if monotonic_ns() >= deadline_ns {
                let missing: Vec<&str> = self
                    .seats
                    .iter()
                    .zip(&admitted)
                    .filter(|(_, a)| !**a)
                    .map(|(seat, _)| seat.name.as_str())
                    .collect();
                return Err(BusRunError::Timeout(format!(
                    "{} did not join within {:?} (--attach-timeout-s)",
                    missing.join(", "),
                    options.attach_timeout
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    }

    /// The verdict for one join, and the error that ends the run with it.
    fn decide(
        &mut self,
        join: &SystemJoin,
        admitted: &mut [bool],
    ) -> (Verdict, Result<(), BusRunError>) {
        let name = join.name();
        let refuse = |why: String| {
            eprintln!(
                "orchestrator: refused participant `{name}` (pid {}): {why}",
                join.pid
            );
            Verdict::new(join.nonce, false, &why)
        };
        let Some(index) = self.seats.iter().position(|seat| seat.name == name) else {
            let known: Vec<&str> = self.seats.iter().map(|s| s.name.as_str()).collect();
            let why = format!(
                "no participant `{name}` in this system ({})",
                known.join(", ")
            );
            return (refuse(why), Ok(()));
        };
        let seat = &mut self.seats[index];
        if admitted[index] {
            return (
                refuse(format!("participant `{name}` has joined already")),
                Ok(()),
            );
        }
        if let Some(process) = &seat.process {
            if process.pid != join.pid {
                let why = format!(
                    "this run takes the `{name}` it spawned (pid {})",
                    process.pid
                );
                return (refuse(why), Ok(()));
            }
        }
        let lens = (seat.inputs.len() as u32, seat.next.len() as u32);
        if join.fingerprint != seat.fingerprint || (join.input_len, join.output_len) != lens {
            let why = format!(
                "participant `{name}` (pid {}) declares the ports [{}] (fingerprint {:016x}, \
                 {} input and {} output values), but the system's `{name}` has [{}] \
                 (fingerprint {:016x}, {} input and {} output values)",
                join.pid,
                join.ports(),
                join.fingerprint,
                join.input_len,
                join.output_len,
                seat.ports,
                seat.fingerprint,
                lens.0,
                lens.1
            );
            return (refuse(why.clone()), Err(BusRunError::PortsMismatch(why)));
        }
        admitted[index] = true;
        if seat.process.is_none() {
            seat.process = Some(ParticipantProcess::attached(
                None,
                format!("participant `{name}`"),
                join.pid,
            ));
        }
        (Verdict::new(join.nonce, true, "welcome"), Ok(()))
    }

    /// Every tick of the schedule, one trace row each.
    fn run(&mut self, schedule: &BusSchedule, trace: &mut SystemTrace) -> Result<(), BusRunError> {
        let steps = schedule.steps;
        let (dt_s, dt_ns) = (schedule.dt_s, schedule.dt_ns());
        let realtime = schedule.pacing == Pacing::Realtime;
        let epoch_ns = monotonic_ns() + if realtime { REALTIME_LEAD_NS } else { 0 };
        self.watchdog = Watchdog::new(self.stall_timeout, 0, monotonic_ns());
        if realtime {
            self.waiter.until(epoch_ns);
        }
        self.first_tick_ns = monotonic_ns();
        for p in 0..self.seats.len() {
            self.send(p, 0, SYSTEM_FLAG_PUBLISH)?;
        }
        for p in 0..self.seats.len() {
            self.answer(p, 0, true)?;
        }
        for tick in 0..steps {
            if realtime {
                let start_ns = epoch_ns + tick * dt_ns;
                if monotonic_ns() > start_ns + dt_ns {
                    self.late_ticks += 1;
                }
                self.waiter.until(start_ns);
            }
            let last = tick + 1 == steps;
            let flags = if last { SYSTEM_FLAG_FINAL } else { 0 };
            match self.master {
                Master::GaussSeidel => {
                    for i in 0..self.order.len() {
                        let p = self.order[i];
                        self.send(p, tick, flags)?;
                        self.answer(p, tick, false)?;
                    }
                }
                Master::Jacobi => {
                    for p in 0..self.seats.len() {
                        self.send(p, tick, flags)?;
                    }
                    for p in 0..self.seats.len() {
                        self.answer(p, tick, false)?;
                    }
                }
            }
            trace.push(tick, tick as f64 * dt_s, &self.outputs)?;
            self.rows += 1;
            self.last_row_ns = monotonic_ns();
            for seat in &self.seats {
                let at = seat.wiring.outputs.start;
                for slots in &seat.wiring.state {
                    self.outputs[at + slots.start..at + slots.end]
                        .copy_from_slice(&seat.next[slots.clone()]);
                }
            }
        }
        Ok(())
    }

    /// Sends participant `p` its inputs of `tick`, read from the outputs as they stand.
    fn send(&mut self, p: usize, tick: u64, flags: u32) -> Result<(), BusRunError> {
        let seat = &mut self.seats[p];
        if seat.recorded.is_some() {
            return Ok(());
        }
        seat.wiring
            .read(&self.outputs, &mut seat.inputs)
            .map_err(|e| BusRunError::NonFinite(e.at(tick)))?;
        let header = SystemHeader {
            tick,
            flags,
            ..SystemHeader::default()
        };
        send_values(&seat.publisher, header, &seat.inputs)?;
        seat.sent_ns = monotonic_ns();
        Ok(())
    }

    /// Waits for participant `p`'s answer to `tick`: after a Publish its outputs without
    /// feedthrough go into the outputs; after a step those with feedthrough do, and those
    /// without (of the next tick) wait in `next`.
    fn answer(&mut self, p: usize, tick: u64, publish: bool) -> Result<(), BusRunError> {
        if let Some(recorded) = &self.seats[p].recorded {
            return self.answer_from_recording(p, recorded.clone(), tick, publish);
        }
        let mut polls = 0u32;
        loop {
            let seat = &mut self.seats[p];
            let sample = seat
                .subscriber
                .receive()
                .map_err(|e| imp_bus::BusError::iceoryx("receive outputs", e))?;
            if let Some(sample) = sample {
                let received_ns = monotonic_ns();
                let header = *sample.user_header();
                let values = sample.payload();
                if header.tick != tick || values.len() != seat.next.len() {
                    return Err(BusRunError::Protocol(format!(
                        "participant `{}` answered tick {} with {} values; expected tick {tick} \
                         with {}",
                        seat.name,
                        header.tick,
                        values.len(),
                        seat.next.len()
                    )));
                }
                let at = seat.wiring.outputs.start;
                let (now, later) = match publish {
                    true => (&seat.wiring.state, &[][..]),
                    false => (&seat.wiring.feedthrough, &seat.wiring.state[..]),
                };
                for slots in now {
                    self.outputs[at + slots.start..at + slots.end]
                        .copy_from_slice(&values[slots.clone()]);
                }
                for slots in later {
                    seat.next[slots.clone()].copy_from_slice(&values[slots.clone()]);
                }
                let _ = seat
                    .round_trip
                    .record(received_ns.saturating_sub(seat.sent_ns).max(1));
                let _ = seat.step.record(header.step_ns.max(1));
                return Ok(());
            }
            drop(sample);
            self.housekeeping(p)?;
            self.waiter.backoff(polls);
            polls = polls.saturating_add(1);
        }
    }

    /// [`BusMaster::answer`] of a recorded participant: its recorded outputs of `tick` (and
    /// those without feedthrough of `tick + 1`, where the recording has that tick).
    fn answer_from_recording(
        &mut self,
        p: usize,
        recorded: RecordedSeat,
        tick: u64,
        publish: bool,
    ) -> Result<(), BusRunError> {
        let seat = &mut self.seats[p];
        let row = |tick: u64| {
            recorded.get(tick as usize).ok_or_else(|| {
                BusRunError::Protocol(format!("the recording ends before tick {tick}"))
            })
        };
        let at = seat.wiring.outputs.start;
        let values = &row(tick)?.values[at..];
        let now = match publish {
            true => &seat.wiring.state,
            false => &seat.wiring.feedthrough,
        };
        for slots in now {
            self.outputs[at + slots.start..at + slots.end].copy_from_slice(&values[slots.clone()]);
        }
        if !publish {
            if let Ok(next) = row(tick + 1) {
                let next = &next.values[at..];
                for slots in &seat.wiring.state {
                    seat.next[slots.clone()].copy_from_slice(&next[slots.clone()]);
                }
            }
        }
        Ok(())
    }

    /// At most every [`HOUSEKEEPING_PERIOD_NS`]: signals, participants that ended, the stall
    /// watchdog (awaiting participant `p`).
    fn housekeeping(&mut self, p: usize) -> Result<(), BusRunError> {
        let now = monotonic_ns();
        if now < self.next_housekeeping_ns {
            return Ok(());
        }
        self.next_housekeeping_ns = now + HOUSEKEEPING_PERIOD_NS;
        if let Some(signal) = signals::termination_signal() {
            return Err(BusRunError::Interrupted { signal });
        }
        for seat in &mut self.seats {
            if let Some(why) = seat.process.as_mut().and_then(ParticipantProcess::ended) {
                return Err(BusRunError::ParticipantLost(why));
            }
        }
        let seat = &self.seats[p];
        let awaited = seat
            .process
            .as_ref()
            .map(|process| (process.name.as_str(), process.pid));
        if let Some(stall) = self.watchdog.check(self.rows, now, awaited) {
            return Err(BusRunError::Stalled {
                waited: stall.waited,
                timeout: self.stall_timeout,
                awaited: format!("participant `{}` owes its outputs", seat.name),
                verdict: stall.verdict,
                last_completed_tick: self.rows.checked_sub(1),
            });
        }
        Ok(())
    }

    /// CPU time of every participant process while it still runs.
    fn cpu(&self) -> Vec<Option<f64>> {
        self.seats
            .iter()
            .map(|seat| seat.process.as_ref().and_then(|p| cpu_s(p.pid)))
            .collect()
    }

    /// Sends Stop to every participant and reaps the spawned ones; the first that did not
    /// exit cleanly is the error.
    fn stop(&mut self, grace: Duration) -> Result<(), BusRunError> {
        for seat in &self.seats {
            let header = SystemHeader {
                flags: SYSTEM_FLAG_STOP,
                ..SystemHeader::default()
            };
            // A participant that is gone cannot read it; its exit is reported below.
            let _ = send_values(&seat.publisher, header, &seat.inputs);
        }
        let mut first = Ok(());
        for seat in &mut self.seats {
            if let Some(why) = seat.process.as_mut().and_then(|p| p.reap(grace)) {
                if first.is_ok() {
                    first = Err(BusRunError::ParticipantLost(why));
                }
            }
        }
        first
    }

    fn report(
        &self,
        run_id: &RunId,
        orchestrator_cpu_s: f64,
        cpu: Vec<Option<f64>>,
    ) -> SystemBusReport {
        let seconds = self.last_row_ns.saturating_sub(self.first_tick_ns) as f64 * 1e-9;
        SystemBusReport {
            run_id: run_id.to_string(),
            wait_strategy: self.waiter.strategy.to_string(),
            ticks: self.rows,
            ticks_per_s: if seconds > 0.0 {
                self.rows as f64 / seconds
            } else {
                0.0
            },
            late_ticks: self.late_ticks,
            orchestrator_cpu_s,
            participants: self
                .seats
                .iter()
                .zip(cpu)
                .filter(|(seat, _)| seat.recorded.is_none())
                .map(|(seat, cpu_s)| SeatFigures {
                    name: seat.name.clone(),
                    pid: seat.process.as_ref().map_or(0, |p| p.pid),
                    round_trip_ns: Percentiles::of(&seat.round_trip),
                    step_ns: Percentiles::of(&seat.step),
                    cpu_s,
                })
                .collect(),
            remote: None,
        }
    }
}
