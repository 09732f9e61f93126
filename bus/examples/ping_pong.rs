//! Raw two-process round trip over the run's state/command services, per wait strategy.
//!
//! `cargo run -p imp-bus --release --example ping_pong -- [spin|spin-yield|sleep-spin|event] [rounds]`
//! The parent publishes a state sample, the child (this executable again) answers with a
//! command sample; the parent prints round-trip percentiles and both processes' CPU time.

use std::process::Command;
use std::time::Duration;

use iceoryx2::prelude::*;
use imp_bus::clock::{monotonic_ns, process_cpu_s};
use imp_bus::services::{Access, LoopServices};
use imp_bus::wait::{WaitSettings, WaitStrategy, Waiter};
use imp_bus::RunId;
use imp_schemas::{CommandSample, Pacing, StateSample, SCHEMA_VERSION, STATE_FLAG_FINAL};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("pong") {
        return pong(&RunId::new(&args[2])?, args[3].parse()?);
    }
    let strategy: WaitStrategy = args
        .get(1)
        .map_or(Ok(WaitStrategy::SpinYield), |s| s.parse())?;
    let rounds: u64 = args.get(2).map_or(Ok(20_000), |s| s.parse())?;
    ping(strategy, rounds)
}

fn waiter(strategy: WaitStrategy) -> Waiter {
    let settings = WaitSettings {
        strategy: Some(strategy),
        ..WaitSettings::default()
    };
    Waiter::new(settings, Pacing::Afap)
}

fn ping(strategy: WaitStrategy, rounds: u64) -> Result<(), Box<dyn std::error::Error>> {
    let run = RunId::generate();
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let services = LoopServices::new(&node, &run, Access::Create)?;
    let states = services.state.publisher_builder().create()?;
    let state_ready = services.state_ready.notifier_builder().create()?;
    let commands = services.command.subscriber_builder().create()?;
    let command_ready = services.command_ready.listener_builder().create()?;
    let mut child = Command::new(std::env::current_exe()?)
        .args(["pong", run.as_str(), strategy.as_str()])
        .spawn()?;
    while services.state.dynamic_config().number_of_subscribers() == 0 {
        std::thread::sleep(Duration::from_millis(1));
    }
    let waiter = waiter(strategy);
    let cpu_start = process_cpu_s();
    let mut round_trips_ns = Vec::with_capacity(rounds as usize);
    for tick in 0..=rounds {
        let mut state = zero_state();
        state.tick = tick;
        state.published_ns = monotonic_ns();
        states.send_copy(state)?;
        state_ready.notify()?;
        let mut polls = 0;
        let answer = loop {
            if let Some(sample) = commands.receive()? {
                break *sample;
            }
            match strategy {
                WaitStrategy::Event => {
                    command_ready.timed_wait(|_| {}, Duration::from_millis(1))?;
                }
                _ => waiter.backoff(polls),
            }
            polls += 1;
        };
        assert_eq!(answer.tick, tick);
        round_trips_ns.push(monotonic_ns() - state.published_ns);
    }
    let cpu_s = process_cpu_s() - cpu_start;
    let mut last = zero_state();
    last.flags = STATE_FLAG_FINAL;
    states.send_copy(last)?;
    state_ready.notify()?;
    child.wait()?;
    round_trips_ns.sort_unstable();
    let at = |q: f64| round_trips_ns[((round_trips_ns.len() - 1) as f64 * q) as usize] as f64 / 1e3;
    println!(
        "{strategy}: {rounds} round trips, p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs; ping CPU {:.2} s",
        at(0.5),
        at(0.99),
        at(0.999),
        at(1.0),
        cpu_s
    );
    Ok(())
}

fn pong(run: &RunId, strategy: WaitStrategy) -> Result<(), Box<dyn std::error::Error>> {
    let node = NodeBuilder::new().create::<ipc::Service>()?;
    let services = LoopServices::new(&node, run, Access::Open)?;
    let state_ready = services.state_ready.listener_builder().create()?;
    let states = services.state.subscriber_builder().create()?;
    let command_ready = services.command_ready.notifier_builder().create()?;
    let commands = services.command.publisher_builder().create()?;
    let waiter = waiter(strategy);
    let cpu_start = process_cpu_s();
    let mut polls = 0;
    loop {
        let Some(state) = states.receive()? else {
            match strategy {
                WaitStrategy::Event => {
                    state_ready.timed_wait(|_| {}, Duration::from_millis(1))?;
                }
                _ => waiter.backoff(polls),
            }
            polls += 1;
            continue;
        };
        polls = 0;
        if state.is_final() {
            println!("pong CPU {:.2} s", process_cpu_s() - cpu_start);
            break;
        }
        commands.send_copy(CommandSample {
            schema_version: SCHEMA_VERSION,
            reserved: 0,
            tick: state.tick,
            command: 0.0,
            published_ns: monotonic_ns(),
        })?;
        command_ready.notify()?;
    }
    Ok(())
}

fn zero_state() -> StateSample {
    StateSample {
        schema_version: SCHEMA_VERSION,
        flags: 0,
        tick: 0,
        t_s: 0.0,
        reference: 0.0,
        velocity: 0.0,
        pressure: 0.0,
        valve_area: 0.0,
        position: 0.0,
        disturbance: 0.0,
        shaft_torque_nm: 0.0,
        hydraulic_power_w: 0.0,
        pump_efficiency: 0.0,
        published_ns: 0,
        prev_command_received_ns: 0,
        prev_loop_latency_ns: 0,
    }
}
