//! One multi-process run from service creation to Stop: the phases listed in the module docs.

use std::time::Duration;

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_bus::clock::{monotonic_ns, process_cpu_s};
use imp_bus::realtime::{permitted_fifo_priority, RealtimeSettings, DEFAULT_REALTIME_PRIORITY};
use imp_bus::services::Access;
use imp_bus::signals::termination_signal;
use imp_bus::{RunId, WaitSettings, WaitStrategy};
use imp_controller::ControllerConfig;
use imp_loop_wire::services::{
    AdmissionPorts, HandshakeServices, LoopServices, TRACE_BUFFER_SAMPLES,
};
use imp_loop_wire::{CommandSample, ControlSample, Hello, Role, StartParams, StateSample};
use imp_plant::Plant;
use imp_schemas::{Pacing, StopReason};

use super::admission::{Admission, Expect};
use super::collector::{Collector, RunFacts};
use super::liveness::Watchdog;
use super::processes::{
    cpu_s, locate_binary, ParticipantProcess, EXIT_GRACE, EXIT_GRACE_AFTER_FAILURE,
    EXIT_GRACE_AFTER_STALL,
};
use super::report::{BusReport, CpuSeconds};
use super::{default_stall_timeout, BusFailure, BusOptions, BusRunError};
use crate::latency_csv::LatencyLog;
use crate::scenario::{ControllerTable, Scenario};
use crate::trace::TraceWriter;
use imp_recording::Recorder;

/// Sleep between two drains of the trace buffers (and between admission polls); also how often
/// participant deaths and signals are noticed.
const POLL: Duration = Duration::from_millis(1);
/// Spawned participants must be admitted within this time.
const SPAWN_ADMISSION_TIMEOUT: Duration = Duration::from_secs(10);
/// Realtime tick 0 starts this long after Start is sent, so every participant has it in time.
const START_LEAD_NS: u64 = 20_000_000;

pub fn run(
    scenario: &Scenario,
    options: &BusOptions,
    trace: &mut TraceWriter,
    recorder: Option<&mut Recorder>,
) -> Result<BusReport, BusFailure> {
    let before_start = |error: BusRunError| BusFailure {
        error,
        figures: None,
        started: false,
    };
    imp_bus::init_iceoryx_logging();
    report_cleanup(
        imp_bus::cleanup::remove_dead_nodes(),
        "left by earlier runs",
    );
    let dt_s = scenario.dt_s();
    let plant_config = scenario.plant_config();
    let plant = Plant::new(&plant_config, dt_s).map_err(|e| before_start(e.into()))?;
    let tau_s = plant.time_constant_s();
    let valve_dead_time_s = plant_config
        .valve
        .resolve(tau_s)
        .map_err(|e| before_start(e.into()))?
        .dead_time_s;
    // A controller standing in for a recorded one is spawned, whatever the scenario says.
    let external = !stands_in(options, Role::Controller)
        && (options.external_controller
            || matches!(
                scenario.controller.law(),
                Some(ControllerConfig::External(_))
            ));
    let run_id = match &options.run_id {
        Some(id) => RunId::new(id).map_err(|e| before_start(e.into()))?,
        None => RunId::generate(),
    };
    let limits = crate::inprocess::command_limits(scenario, &plant);
    let start = StartParams {
        steps: scenario.steps(),
        dt_s,
        tau_s,
        epoch_ns: 0,
        command_range: limits.range,
        area_limit_command_range: limits.area_limit,
        pacing: scenario.bus.pacing,
        transport_delay_ticks: scenario.transport_delay_ticks() as u32,
    };

    let mut session = Session::open(&run_id, recorder).map_err(before_start)?;
    let outcome = session.drive(scenario, options, external, start, trace);
    let cpu_s = session.cpu_seconds();
    let reason = match &outcome {
        Ok(()) => StopReason::Completed,
        Err(e) => e.stop_reason(),
    };
    let exit_problems = session.stop(reason);
    let wait_strategy = match options.wait.strategy {
        Some(strategy) => strategy.to_string(),
        None => imp_bus::WaitStrategy::default_for(start.pacing).to_string(),
    };
    let external_controller = external
        .then(|| session.admission.admitted(Role::Controller))
        .flatten()
        .map(|admitted| admitted.name.clone());
    let run = RunFacts {
        mode: scenario.bus.pacing.to_string(),
        external_controller,
        run_id: run_id.to_string(),
        wait_strategy: match (&options.remote, external) {
            (Some(link), _) => format!(
                "{wait_strategy}, {} on another host across the zenoh link",
                link.role.as_str()
            ),
            (None, true) => format!("{wait_strategy} (plant), external controller"),
            (None, false) => wait_strategy,
        },
        link_security: options
            .remote
            .as_ref()
            .map(super::RemoteParticipant::security),
        cpu_s,
        valve_dead_time_s,
        bus_step_s: dt_s,
    };
    let started = session.collector.is_some();
    let (figures, latency_log_error) = match session.collector.take().map(|c| c.finish(run)) {
        Some(Ok(figures)) => (Some(figures), None),
        Some(Err(e)) => (None, Some(e)),
        None => (None, None),
    };
    drop(session);
    // A participant killed during the run left its node behind, and with it our services.
    report_cleanup(
        imp_bus::cleanup::remove_dead_nodes(),
        "of participants that died",
    );

    let error = match outcome {
        Err(e) => Some(e),
        Ok(()) if latency_log_error.is_some() => latency_log_error,
        Ok(()) => exit_problems
            .into_iter()
            .next()
            .map(BusRunError::ParticipantLost),
    };
    match error {
        None => Ok(figures.expect("a completed run went through Start")),
        Some(error) => Err(BusFailure {
            error,
            figures: figures.map(Box::new),
            started,
        }),
    }
}

fn report_cleanup(removed: usize, whose: &str) {
    if removed > 0 {
        eprintln!("orchestrator: removed the iceoryx2 resources of {removed} dead node(s) {whose}");
    }
}

/// The orchestrator's node, services and ports of one run, plus the participant processes.
struct Session<'r> {
    run_id: RunId,
    /// Owns the services and ports below.
    _node: Node<ipc::Service>,
    services: LoopServices,
    ports: AdmissionPorts,
    states: Subscriber<ipc::Service, StateSample, ()>,
    commands: Subscriber<ipc::Service, CommandSample, ()>,
    processes: Vec<ParticipantProcess>,
    admission: Admission,
    /// Exists from Start on; kept after a failure for the figures of the completed ticks.
    collector: Option<Collector>,
    /// Gets every sample received or sent, as it crosses the bus.
    recorder: Option<&'r mut Recorder>,
    // Declared last: dropped after the ports that use it.
    _handshake: HandshakeServices,
}

/// Wraps an iceoryx2 error with what the orchestrator was doing.
fn ice<E: std::fmt::Debug>(context: &str) -> impl FnOnce(E) -> BusRunError + '_ {
    move |e| BusRunError::Bus(imp_bus::BusError::iceoryx(context, e))
}

impl<'r> Session<'r> {
    fn open(
        run_id: &RunId,
        recorder: Option<&'r mut Recorder>,
    ) -> Result<Session<'r>, BusRunError> {
        let node = imp_bus::signals::create_node("imp-orchestrator")?;
        let handshake = HandshakeServices::new(&node, run_id, Access::Create)?;
        let services = LoopServices::new(&node, run_id, Access::Create)?;
        Ok(Session {
            ports: AdmissionPorts::new(&handshake, &services)?,
            states: services
                .state
                .subscriber_builder()
                .buffer_size(TRACE_BUFFER_SAMPLES)
                .create()
                .map_err(ice("state subscriber"))?,
            commands: services
                .command
                .subscriber_builder()
                .buffer_size(TRACE_BUFFER_SAMPLES)
                .create()
                .map_err(ice("command subscriber"))?,
            run_id: run_id.clone(),
            _node: node,
            services,
            processes: Vec::new(),
            admission: Admission::new(run_id.as_str(), Expect::Anyone, Expect::Anyone),
            collector: None,
            recorder,
            _handshake: handshake,
        })
    }

    /// Spawn, admit, start, collect (into `self.collector`).
    fn drive(
        &mut self,
        scenario: &Scenario,
        options: &BusOptions,
        external: bool,
        mut start: StartParams,
        trace: &mut TraceWriter,
    ) -> Result<(), BusRunError> {
        let remote = options.remote.as_ref();
        let scheduling = Scheduling::resolve(start.pacing, options);
        let plant = match remote.filter(|r| r.role == Role::Plant) {
            Some(link) => self.spawn_link(link, options)?,
            None => self.spawn(
                Role::Plant,
                options,
                scheduling.plant,
                &plant_launch(scenario, options),
            )?,
        };
        let controller = match remote.filter(|r| r.role == Role::Controller) {
            Some(link) => self.spawn_link(link, options)?,
            None if external => Expect::Anyone,
            None => self.spawn(
                Role::Controller,
                options,
                scheduling.controller,
                &controller_launch(scenario, options),
            )?,
        };
        self.admission = Admission::new(self.run_id.as_str(), plant, controller);
        let admission_timeout = if let Some(link) = remote {
            eprintln!(
                "orchestrator: run {}: waiting up to {:?} for the remote {} behind `imp-link far`",
                self.run_id,
                options.attach_timeout,
                link.role.as_str()
            );
            options.attach_timeout
        } else if external {
            eprintln!(
                "orchestrator: run {}: waiting up to {:?} for an external controller on imp/{}/* (docs/protocol.md)",
                self.run_id, options.attach_timeout, self.run_id
            );
            options.attach_timeout
        } else {
            SPAWN_ADMISSION_TIMEOUT
        };
        self.admit(admission_timeout)?;
        if let Some(note) = &scheduling.note {
            eprintln!("orchestrator: scheduling: {}; {note}", self.policies());
        }

        let now = monotonic_ns();
        start.epoch_ns = match start.pacing {
            Pacing::Realtime => now + START_LEAD_NS,
            Pacing::Afap => now,
        };
        self.send_control(ControlSample::start(&start, now), "send Start")?;
        let stall_timeout = options
            .stall_timeout
            .unwrap_or_else(|| default_stall_timeout(start.dt_s));
        let latency_log = options
            .latency_csv
            .as_deref()
            .map(|path| LatencyLog::create(path, trace.trace_every()))
            .transpose()?;
        let mut collector = Collector::new(start, latency_log);
        let outcome = self.collect(&mut collector, trace, stall_timeout);
        self.collector = Some(collector);
        outcome
    }

    fn spawn(
        &mut self,
        role: Role,
        options: &BusOptions,
        realtime: RealtimeSettings,
        launch: &Launch,
    ) -> Result<Expect, BusRunError> {
        let binary = locate_binary(launch.binary, options.bin_dir.as_deref())?;
        let process = ParticipantProcess::spawn(
            role,
            &binary,
            &[
                participant_args(&self.run_id, &options.wait, &launch.config_json),
                launch.role_args.clone(),
                realtime.to_args(),
                match &options.stand_in {
                    Some(stand_in) if stand_in.role == role => {
                        vec!["--replay".into(), stand_in.recording.display().to_string()]
                    }
                    _ => Vec::new(),
                },
            ]
            .concat(),
        )?;
        let pid = process.pid;
        self.processes.push(process);
        Ok(Expect::Pid(pid))
    }

    /// `imp-link near` as the stand-in of a participant on another host.
    fn spawn_link(
        &mut self,
        link: &super::RemoteParticipant,
        options: &BusOptions,
    ) -> Result<Expect, BusRunError> {
        let binary = locate_binary("imp-link", options.bin_dir.as_deref())?;
        let args = super::link_side_args(
            "near",
            ["--role", link.role.as_str()],
            self.run_id.as_str(),
            &options.wait,
            options.attach_timeout,
            &link.link_args,
        );
        let mut process = ParticipantProcess::spawn(link.role, &binary, &args)?;
        process.name = format!("{} link (imp-link near)", link.role.as_str());
        let pid = process.pid;
        self.processes.push(process);
        Ok(Expect::Pid(pid))
    }

    /// Until both roles are admitted and all their ports exist (so nobody misses Start).
    fn admit(&mut self, timeout: Duration) -> Result<(), BusRunError> {
        let deadline_ns = monotonic_ns() + timeout.as_nanos() as u64;
        while !(self.admission.complete() && self.topology_complete()) {
            self.serve()?;
            if monotonic_ns() > deadline_ns {
                let missing: Vec<&str> = [Role::Plant, Role::Controller]
                    .into_iter()
                    .filter(|role| self.admission.admitted(*role).is_none())
                    .map(Role::as_str)
                    .collect();
                return Err(BusRunError::Timeout(format!(
                    "run {}: no {} joined within {timeout:?}",
                    self.run_id,
                    if missing.is_empty() {
                        "complete set of ports".to_string()
                    } else {
                        missing.join(" or ")
                    }
                )));
            }
            pause()?;
        }
        Ok(())
    }

    /// The scheduling policy of every participant process, as the kernel reports it.
    fn policies(&self) -> String {
        let policies: Vec<String> = self
            .processes
            .iter()
            .map(|p| {
                let policy = imp_bus::realtime::policy_of(p.pid);
                format!(
                    "{} {}",
                    p.name,
                    policy.as_deref().unwrap_or("(unknown policy)")
                )
            })
            .collect();
        policies.join(", ")
    }

    fn topology_complete(&self) -> bool {
        let state = self.services.state.dynamic_config();
        let command = self.services.command.dynamic_config();
        state.number_of_publishers() == 1
            && state.number_of_subscribers() == 2
            && command.number_of_publishers() == 1
            && command.number_of_subscribers() == 2
            && self
                .services
                .control
                .dynamic_config()
                .number_of_subscribers()
                == 2
    }

    /// Drains the trace buffers until every tick is in, supervising in between: the per-tick
    /// watchdog (`stall_timeout` without a new row and the awaited participant hung, see
    /// [`super::liveness`]), participant deaths, signals.
    fn collect(
        &mut self,
        collector: &mut Collector,
        trace: &mut TraceWriter,
        stall_timeout: Duration,
    ) -> Result<(), BusRunError> {
        let mut watchdog = Watchdog::new(stall_timeout, collector.rows_written(), monotonic_ns());
        loop {
            self.drain(collector, trace)?;
            // Whole rows reach the files every poll, so a reader (or a SIGKILL) finds them
            // complete up to the last millisecond.
            trace.flush()?;
            collector.flush_latency_log()?;
            if collector.complete() {
                return Ok(());
            }
            let role = collector.awaited_role();
            let awaited = self.processes.iter().find(|p| p.role == Some(role));
            let awaited = awaited.map(|p| (p.name.as_str(), p.pid));
            if let Some(stall) = watchdog.check(collector.rows_written(), monotonic_ns(), awaited) {
                return Err(BusRunError::Stalled {
                    waited: stall.waited,
                    timeout: stall_timeout,
                    awaited: collector.awaited(),
                    verdict: stall.verdict,
                    last_completed_tick: collector.rows_written().checked_sub(1),
                });
            }
            if let Err(e) = self.serve() {
                // A plant that exited on a bad command saw it in the same send that filled our
                // buffer: drain once more so the run reports the cause, not the exit.
                self.drain(collector, trace)?;
                return Err(e);
            }
            pause()?;
        }
    }

    fn drain(
        &mut self,
        collector: &mut Collector,
        trace: &mut TraceWriter,
    ) -> Result<(), BusRunError> {
        while let Some(state) = self.states.receive().map_err(ice("receive state"))? {
            if let Some(recorder) = self.recorder.as_deref_mut() {
                recorder.state(&state, state.published_ns)?;
            }
            collector.on_state(*state, trace)?;
        }
        while let Some(command) = self.commands.receive().map_err(ice("receive command"))? {
            if let Some(recorder) = self.recorder.as_deref_mut() {
                recorder.command(&command, command.published_ns)?;
            }
            collector.on_command(*command, trace)?;
        }
        if let Some(recorder) = self.recorder.as_deref_mut() {
            recorder.hand_over()?;
        }
        Ok(())
    }

    /// Answers hellos, sends heartbeats, notices participants that died.
    fn serve(&mut self) -> Result<(), BusRunError> {
        while let Some(hello) = self.ports.hellos.receive().map_err(ice("receive hello"))? {
            if let Some(recorder) = self.recorder.as_deref_mut() {
                recorder.hello(&hello, monotonic_ns())?;
            }
            let Some(verdict) = self.admission.answer(&hello) else {
                continue;
            };
            let sent_ns = monotonic_ns();
            self.ports
                .verdicts
                .send_copy(verdict)
                .map_err(ice("send verdict"))?;
            if let Some(recorder) = self.recorder.as_deref_mut() {
                recorder.verdict(&verdict, sent_ns)?;
            }
            self.attach_if_external(&hello);
        }
        let now = monotonic_ns();
        if let Some(heartbeat) = self.ports.heartbeat_if_due(now)? {
            if let Some(recorder) = self.recorder.as_deref_mut() {
                recorder.control(&heartbeat, heartbeat.sent_ns)?;
            }
        }
        for process in &mut self.processes {
            if let Some(why) = process.ended() {
                return Err(BusRunError::ParticipantLost(why));
            }
        }
        Ok(())
    }

    /// An admitted participant we did not spawn is watched from now on.
    fn attach_if_external(&mut self, hello: &Hello) {
        let Some(role) = Role::from_wire(hello.role) else {
            return;
        };
        let Some(admitted) = self.admission.admitted(role) else {
            return;
        };
        let known = self.processes.iter().any(|p| p.pid == admitted.pid);
        if admitted.pid == hello.pid && !known {
            eprintln!(
                "orchestrator: external {} {:?} (pid {}) attached",
                role.as_str(),
                admitted.name,
                admitted.pid
            );
            self.processes.push(ParticipantProcess::attached(
                Some(role),
                admitted.name.clone(),
                admitted.pid,
            ));
        }
    }

    fn cpu_seconds(&self) -> CpuSeconds {
        let of = |role: Role| {
            self.processes
                .iter()
                .find(|p| p.role == Some(role))
                .and_then(|p| cpu_s(p.pid))
        };
        CpuSeconds {
            plant: of(Role::Plant),
            controller: of(Role::Controller),
            orchestrator: process_cpu_s(),
        }
    }

    /// Sends `sample` on `control` and records it (`log_time` = its `sent_ns`).
    fn send_control(&mut self, sample: ControlSample, context: &str) -> Result<(), BusRunError> {
        self.ports.control.send_copy(sample).map_err(ice(context))?;
        if let Some(recorder) = self.recorder.as_deref_mut() {
            recorder.control(&sample, sample.sent_ns)?;
        }
        Ok(())
    }

    /// Sends Stop and reaps the spawned participants (killing those that do not exit in time);
    /// returns what went wrong on their side.
    fn stop(&mut self, reason: StopReason) -> Vec<String> {
        match self.send_control(ControlSample::stop(reason, monotonic_ns()), "send Stop") {
            // Stop went out; a recorder that cannot take it has reported its failure already.
            Ok(()) | Err(BusRunError::Recording(_)) => {}
            Err(e) => eprintln!("orchestrator: {e}; participants will time out"),
        }
        let grace = match reason {
            StopReason::Completed => EXIT_GRACE,
            StopReason::Stalled => EXIT_GRACE_AFTER_STALL,
            _ => EXIT_GRACE_AFTER_FAILURE,
        };
        let problems = self
            .processes
            .iter_mut()
            .filter(|p| p.is_spawned())
            .filter_map(|p| p.reap(grace))
            .collect();
        self.processes.clear();
        problems
    }
}

/// The realtime settings of the spawned plant and controller, and the run's line about them
/// (`None`: an afap run that asked for no priority, nothing to say).
struct Scheduling {
    plant: RealtimeSettings,
    controller: RealtimeSettings,
    note: Option<String>,
}

impl Scheduling {
    /// A realtime run with a sleeping wait gets [`DEFAULT_REALTIME_PRIORITY`] unless the options
    /// name a priority or turn the default off; a spinning wait never does (under SCHED_FIFO it
    /// would keep every ordinary process off its core).
    fn resolve(pacing: Pacing, options: &BusOptions) -> Scheduling {
        let (mut plant, mut controller) = (options.plant_realtime, options.controller_realtime);
        let asked = plant.priority.or(controller.priority);
        let spinning = options
            .wait
            .strategy
            .filter(|s| matches!(s, WaitStrategy::Spin | WaitStrategy::SpinYield));
        let note = match (asked, pacing, spinning) {
            (Some(priority), _, _) => Some(format!("--realtime-priority {priority} asked for")),
            (None, Pacing::Afap, _) => None,
            (None, Pacing::Realtime, _) if !options.default_priority => {
                Some("--realtime-priority 0: no realtime priority".into())
            }
            (None, Pacing::Realtime, Some(strategy)) => Some(format!(
                "no realtime priority by default with --wait {strategy}: it spins through \
                 every tick, and under SCHED_FIFO that keeps ordinary processes off the core"
            )),
            (None, Pacing::Realtime, None) => {
                match permitted_fifo_priority(DEFAULT_REALTIME_PRIORITY) {
                    Ok(priority) => {
                        plant.priority = Some(priority);
                        controller.priority = Some(priority);
                        Some(format!(
                            "SCHED_FIFO {priority} is the default of realtime runs where \
                             permitted; --realtime-priority 0 turns it off"
                        ))
                    }
                    Err(why) => Some(format!("no realtime priority: {why}")),
                }
            }
        };
        Scheduling {
            plant,
            controller,
            note,
        }
    }
}

/// Sleeps one [`POLL`], then reports a termination signal that arrived meanwhile.
fn pause() -> Result<(), BusRunError> {
    std::thread::sleep(POLL);
    termination_signal().map_or(Ok(()), |signal| Err(BusRunError::Interrupted { signal }))
}

/// `--run-id .. --wait .. --spin-margin-us .. --config ..` for a spawned participant.
fn participant_args(run_id: &RunId, wait: &WaitSettings, config_json: &str) -> Vec<String> {
    vec![
        "--run-id".into(),
        run_id.to_string(),
        "--wait".into(),
        wait.strategy.map_or("auto".into(), |s| s.to_string()),
        "--spin-margin-us".into(),
        wait.spin_margin.to_string(),
        "--config".into(),
        config_json.into(),
    ]
}

/// Which binary runs a participant, and its `--config` and role flags.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Launch {
    pub binary: &'static str,
    pub config_json: String,
    pub role_args: Vec<String>,
}

/// How the orchestrator would start the scenario's `role` (`orchestrator participant-config`
/// prints it for a participant started by hand on another host, docs/cross-host.md).
pub fn participant_launch(scenario: &Scenario, role: Role) -> Launch {
    let live = BusOptions::default();
    match role {
        Role::Plant => plant_launch(scenario, &live),
        Role::Controller => controller_launch(scenario, &live),
    }
}

/// Whether the spawned `role` replays its side of a recording.
fn stands_in(options: &BusOptions, role: Role) -> bool {
    matches!(&options.stand_in, Some(s) if s.role == role)
}

/// `fmu-participant --role <role>` with the FMU table (and, for the plant, the reference).
fn fmu_launch(role: Role, config_json: serde_json::Value) -> Launch {
    Launch {
        binary: "fmu-participant",
        config_json: config_json.to_string(),
        role_args: vec!["--role".into(), role.as_str().into()],
    }
}

/// The `plant` binary's `--config`: the scenario tables it reads (participants/src/bin/plant.rs).
fn plant_tables(scenario: &Scenario) -> String {
    serde_json::json!({
        "plant": scenario.plant.model,
        "valve": scenario.valve,
        "reference": scenario.reference,
        "disturbance": scenario.disturbance,
    })
    .to_string()
}

/// The `controller` binary's `--config`: the scenario's `[controller]` table.
fn controller_table(scenario: &Scenario) -> String {
    serde_json::to_string(&scenario.controller).expect("controller configs serialise to JSON")
}

/// The `plant` binary with [`plant_tables`], or `fmu-participant` for an FMU plant (a replay
/// publishes recorded states: the `plant` binary).
fn plant_launch(scenario: &Scenario, options: &BusOptions) -> Launch {
    match &scenario.plant.fmu {
        Some(fmu) if !stands_in(options, Role::Plant) => fmu_launch(
            Role::Plant,
            serde_json::json!({ "fmu": fmu, "reference": scenario.reference }),
        ),
        _ => Launch {
            binary: "plant",
            config_json: plant_tables(scenario),
            role_args: Vec::new(),
        },
    }
}

/// The `controller` binary with [`controller_table`], or `fmu-participant` for an FMU
/// controller (a replay answers with recorded commands: the `controller` binary).
fn controller_launch(scenario: &Scenario, options: &BusOptions) -> Launch {
    match &scenario.controller {
        ControllerTable::Fmu(fmu) if !stands_in(options, Role::Controller) => {
            fmu_launch(Role::Controller, serde_json::json!({ "fmu": fmu }))
        }
        _ => Launch {
            binary: "controller",
            config_json: controller_table(scenario),
            role_args: Vec::new(),
        },
    }
}
