//! Turns the drained state and command samples into trace rows (in tick order, nothing lost,
//! nothing reordered) and into the latency, jitter and deadline statistics. Commands pass the
//! same [`CommandGate`] as in the plant, so each row holds the command the plant applied.

use std::collections::VecDeque;

use hdrhistogram::Histogram;
use imp_loop_wire::CommandGate;
use imp_loop_wire::{CommandSample, Role, StartParams, StateSample};
use imp_schemas::Pacing;

use super::report::{BusReport, CpuSeconds, DeadTime, Percentiles};
use super::BusRunError;
use crate::latency_csv::LatencyLog;
use crate::trace::{TraceRow, TraceWriter};

pub struct Collector {
    start: StartParams,
    /// States (and commands) whose partner has not been drained yet; the orchestrator drains
    /// the two services one after the other, so either may be ahead by a few ticks.
    states: VecDeque<StateSample>,
    /// Applied commands (after the gate).
    commands: VecDeque<f64>,
    gate: CommandGate,
    next_state_tick: u64,
    next_command_tick: u64,
    rows_written: u64,
    first_published_ns: Option<u64>,
    last_published_ns: Option<u64>,
    final_seen: bool,
    latency_ns: Histogram<u64>,
    jitter_ns: Histogram<u64>,
    deadline_misses: u64,
    /// Per-tick figures, streamed to `latency.csv` when the caller asked for it.
    latency_log: Option<LatencyLog>,
    /// Tick-start jitter of the newest state, written with its latency one state later.
    pending_jitter_ns: Option<u64>,
}

/// What the session knows of a run that the collector does not.
pub struct RunFacts {
    pub mode: String,
    /// The external controller's name, as it introduced itself in its hello.
    pub external_controller: Option<String>,
    pub run_id: String,
    pub wait_strategy: String,
    pub link_security: Option<String>,
    pub cpu_s: CpuSeconds,
    pub valve_dead_time_s: f64,
    pub bus_step_s: f64,
}

/// Durations up to a minute at 3 significant digits; longer ones saturate (and are a failure
/// the stall watchdog reports anyway).
fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

impl Collector {
    pub fn new(start: StartParams, latency_log: Option<LatencyLog>) -> Collector {
        Collector {
            start,
            states: VecDeque::new(),
            commands: VecDeque::new(),
            gate: CommandGate::new(start.command_range),
            next_state_tick: 0,
            next_command_tick: 0,
            rows_written: 0,
            first_published_ns: None,
            last_published_ns: None,
            final_seen: false,
            latency_ns: histogram(),
            jitter_ns: histogram(),
            deadline_misses: 0,
            latency_log,
            pending_jitter_ns: None,
        }
    }

    /// Ticks whose trace row is written.
    pub fn rows_written(&self) -> u64 {
        self.rows_written
    }

    /// Every row written and the plant's final sample seen.
    pub fn complete(&self) -> bool {
        self.rows_written == self.start.steps && self.final_seen
    }

    /// Who the loop waits for.
    pub fn awaited_role(&self) -> Role {
        match self.next_state_tick > self.next_command_tick {
            true => Role::Controller,
            false => Role::Plant,
        }
    }

    /// Who the loop waits for, and for what (for the stall watchdog's message).
    pub fn awaited(&self) -> String {
        match self.awaited_role() {
            Role::Controller => format!(
                "the controller has not answered state {}",
                self.next_command_tick
            ),
            Role::Plant => format!("the plant has not published state {}", self.next_state_tick),
        }
    }

    pub fn on_state(
        &mut self,
        state: StateSample,
        trace: &mut TraceWriter,
    ) -> Result<(), BusRunError> {
        let expected_final = self.next_state_tick == self.start.steps;
        if state.tick != self.next_state_tick || state.is_final() != expected_final {
            return Err(BusRunError::Protocol(format!(
                "expected state {} (final: {expected_final}), got state {} (flags {:#x})",
                self.next_state_tick, state.tick, state.flags
            )));
        }
        self.next_state_tick += 1;
        self.last_published_ns = Some(state.published_ns);
        if state.tick > 0 {
            self.record_previous_tick(&state)?;
        }
        if state.is_final() {
            self.final_seen = true;
            return Ok(());
        }
        self.first_published_ns.get_or_insert(state.published_ns);
        if self.start.pacing == Pacing::Realtime {
            let late_ns = state
                .published_ns
                .saturating_sub(self.start.tick_start_ns(state.tick));
            self.jitter_ns.saturating_record(late_ns);
            self.pending_jitter_ns = Some(late_ns);
        }
        self.states.push_back(state);
        self.write_rows(trace)
    }

    pub fn on_command(
        &mut self,
        command: CommandSample,
        trace: &mut TraceWriter,
    ) -> Result<(), BusRunError> {
        if command.tick >= self.start.steps {
            return Err(BusRunError::Protocol(format!(
                "command for tick {}, but the run has {} ticks (the final state must not be answered)",
                command.tick, self.start.steps
            )));
        }
        let Some(applied) = self.gate.admit(&command)? else {
            return Ok(());
        };
        self.next_command_tick += 1;
        self.commands.push_back(applied);
        self.write_rows(trace)
    }

    /// A state at tick k carries the plant's timing of tick k-1.
    fn record_previous_tick(&mut self, state: &StateSample) -> Result<(), BusRunError> {
        self.latency_ns
            .saturating_record(state.prev_loop_latency_ns);
        if let Some(log) = self.latency_log.as_mut() {
            log.record(
                state.tick - 1,
                state.prev_loop_latency_ns,
                self.pending_jitter_ns.take(),
            )?;
        }
        let deadline_ns = self.start.tick_start_ns(state.tick);
        if self.start.pacing == Pacing::Realtime && state.prev_command_received_ns > deadline_ns {
            self.deadline_misses += 1;
        }
        Ok(())
    }

    fn write_rows(&mut self, trace: &mut TraceWriter) -> Result<(), BusRunError> {
        while !self.states.is_empty() && !self.commands.is_empty() {
            let (state, command) = (
                self.states.pop_front().unwrap(),
                self.commands.pop_front().unwrap(),
            );
            trace.push(TraceRow::new(
                &imp_participants::wire::plant_output(&state),
                command,
            ))?;
            self.rows_written += 1;
        }
        Ok(())
    }

    /// Hands the whole rows of `latency.csv` collected so far to the file.
    pub fn flush_latency_log(&mut self) -> std::io::Result<()> {
        self.latency_log.as_mut().map_or(Ok(()), LatencyLog::flush)
    }

    /// The bus figures of the completed ticks; flushes `latency.csv`.
    pub fn finish(mut self, run: RunFacts) -> Result<BusReport, BusRunError> {
        if let Some(log) = self.latency_log.as_mut() {
            log.finish()?;
        }
        let span_ns = self
            .last_published_ns
            .unwrap_or(0)
            .saturating_sub(self.first_published_ns.unwrap_or(0));
        let latency_ns = Percentiles::of(&self.latency_ns);
        Ok(BusReport {
            mode: run.mode,
            run_id: run.run_id,
            wait_strategy: run.wait_strategy,
            external_controller: run.external_controller,
            link_security: run.link_security,
            ticks: self.rows_written,
            ticks_per_s: self.rows_written as f64 / (span_ns.max(1) as f64 * 1e-9),
            dead_time: DeadTime::new(run.valve_dead_time_s, run.bus_step_s, &latency_ns),
            latency_ns,
            jitter_ns: (self.start.pacing == Pacing::Realtime)
                .then(|| Percentiles::of(&self.jitter_ns)),
            deadline_misses: self.deadline_misses,
            bad_commands: self.gate.counts(),
            cpu_s: run.cpu_s,
        })
    }
}
