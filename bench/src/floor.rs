//! The transport floors every cross-process figure is compared with, shared by `orchestrator
//! bench` and the criterion benches (`orchestrator/benches/bus.rs`), so there is one
//! implementation of each:
//!
//! * **iceoryx2 ping-pong**: the run's own state/command services with the participants' QoS,
//!   publisher (`RetryUntilDelivered`) and notify-after-send, a `StateSample` out and a
//!   `CommandSample` back, no computation: the transport's own round trip.
//! * **UDP loopback**: the same two payloads as raw bytes over `127.0.0.1` datagram sockets,
//!   optionally with the real plant and controller stepping in the two processes (a socket-based
//!   lock-step co-simulation, without an orchestrator).
//!
//! The ping side lives in the calling process; the pong side is a child process running
//! `orchestrator bench --peer <json>` (see [`run_peer`]).

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};
use std::path::Path;
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use imp_bus::clock::{monotonic_ns, process_cpu_s};
use imp_bus::services::{publisher_blocking_on_full_buffer, Access};
use imp_bus::wait::{WaitSettings, WaitStrategy, Waiter};
use imp_bus::RunId;
use imp_controller::{Controller, ControllerConfig, Measurement};
use imp_loop_wire::services::{LoopServices, LOOP_BUFFER_SAMPLES};
use imp_loop_wire::{CommandSample, StateSample, STATE_FLAG_FINAL};
use imp_plant::Plant;
use imp_schemas::Pacing;
use serde::{Deserialize, Serialize};

use imp_orchestrator::cosim::Percentiles;
use imp_orchestrator::inprocess::{build_loop, command_limits};
use imp_orchestrator::scenario::Scenario;

/// Anything that went wrong in a floor measurement.
pub type FloorError = Box<dyn std::error::Error + Send + Sync>;

/// The binary that runs the pong side of a floor ([`run_peer`]).
pub const PEER_BINARY: &str = "floor-peer";

/// A peer that hears nothing for this long assumes the ping side is gone.
const PEER_SILENCE_LIMIT_NS: u64 = 30_000_000_000;
/// How long the ping side waits for the peer to connect.
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// Blocking waits wake up this often to check that the other side still exists.
const WAIT_SLICE: Duration = Duration::from_millis(1);

/// Which transport a floor uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Transport {
    Iceoryx2,
    /// `127.0.0.1` datagram sockets.
    Udp,
}

/// What the peer process is told (JSON on its command line).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeerSpec {
    pub transport: Transport,
    /// iceoryx2: the run id of the services; UDP: the ping side's `127.0.0.1:port`.
    pub address: String,
    /// `sleep-spin` acts as spin-yield here: a floor has no deadline. `event`: blocking
    /// iceoryx2 listener / blocking `recv`.
    pub wait: WaitStrategy,
    /// Lock-step mode: the controller the peer steps per tick (`None` = answer with 0).
    pub controller: Option<PeerController>,
}

/// The controller of a lock-step floor, built exactly as the bus participant builds it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PeerController {
    pub config: ControllerConfig,
    pub dt_nd: f64,
    pub limits: imp_controller::CommandLimits,
}

/// One floor measurement.
#[derive(Debug, Clone, Serialize)]
pub struct FloorStats {
    pub transport: Transport,
    pub wait: WaitStrategy,
    /// `true`: plant and controller stepped in the two processes (lock-step over this transport).
    pub lockstep: bool,
    pub rounds: u64,
    /// Rounds (ticks) per second of wall time.
    pub rounds_per_s: f64,
    /// Round trip: state sent -> command received [ns].
    pub round_trip_ns: Percentiles,
    /// CPU time of the ping side over the measurement [s].
    pub ping_cpu_s: f64,
}

/// The ping side of a floor: owns the peer process and one end of the transport.
pub struct Floor {
    transport: Transport,
    wait: WaitStrategy,
    peer: Child,
    end: PingEnd,
    plant: Option<Plant>,
    tick: u64,
}

enum PingEnd {
    Iceoryx2(Box<IoxPing>),
    Udp(UdpEnd),
}

struct IoxPing {
    states: Publisher<ipc::Service, StateSample, ()>,
    state_ready: Notifier<ipc::Service>,
    commands: Subscriber<ipc::Service, CommandSample, ()>,
    command_ready: Option<Listener<ipc::Service>>,
    // Declared after the ports that use them.
    services: LoopServices,
    _node: Node<ipc::Service>,
}

struct UdpEnd {
    socket: UdpSocket,
    blocking: bool,
}

fn waiter(wait: WaitStrategy) -> Waiter {
    Waiter::new(
        WaitSettings {
            strategy: Some(wait),
            ..WaitSettings::default()
        },
        Pacing::Afap,
        0,
    )
}

impl Floor {
    /// Starts the peer (`peer_exe`: the [`PEER_BINARY`]) and
    /// connects to it. `lockstep`: step this scenario's plant here and its controller in the peer.
    pub fn start(
        peer_exe: &Path,
        transport: Transport,
        wait: WaitStrategy,
        lockstep: Option<&Scenario>,
    ) -> Result<Floor, FloorError> {
        imp_bus::init_iceoryx_logging();
        let (plant, controller) = match lockstep {
            Some(scenario) => {
                let (plant, _) = build_loop(scenario)?;
                let controller = PeerController {
                    config: scenario
                        .controller
                        .law()
                        .cloned()
                        .ok_or(imp_orchestrator::inprocess::RunError::NotOurController)?,
                    dt_nd: scenario.dt_s() / plant.time_constant_s(),
                    limits: command_limits(scenario, &plant),
                };
                (Some(plant), Some(controller))
            }
            None => (None, None),
        };
        let spawn = |address: String| -> Result<Child, FloorError> {
            let spec = PeerSpec {
                transport,
                address,
                wait,
                controller: controller.clone(),
            };
            Ok(Command::new(peer_exe)
                .arg(serde_json::to_string(&spec)?)
                .spawn()
                .map_err(|e| format!("cannot start {}: {e}", peer_exe.display()))?)
        };
        let (peer, end) = match transport {
            Transport::Iceoryx2 => {
                let run = RunId::generate();
                let node = NodeBuilder::new().create::<ipc::Service>()?;
                let services = LoopServices::new(&node, &run, Access::Create)?;
                let ping = IoxPing {
                    states: publisher_blocking_on_full_buffer(
                        &services.state,
                        imp_bus::ORCHESTRATOR_SILENCE_LIMIT,
                    )?,
                    state_ready: services.state_ready.notifier_builder().create()?,
                    commands: services
                        .command
                        .subscriber_builder()
                        .buffer_size(LOOP_BUFFER_SAMPLES)
                        .create()?,
                    command_ready: match wait {
                        WaitStrategy::Event => {
                            Some(services.command_ready.listener_builder().create()?)
                        }
                        _ => None,
                    },
                    services,
                    _node: node,
                };
                let mut peer = spawn(run.to_string())?;
                let deadline = Instant::now() + CONNECT_TIMEOUT;
                while !ping.connected() {
                    if let Some(status) = peer.try_wait()? {
                        return Err(format!("floor peer exited early ({status})").into());
                    }
                    if Instant::now() > deadline {
                        let _ = peer.kill();
                        let _ = peer.wait();
                        return Err("floor peer did not connect".into());
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
                (peer, PingEnd::Iceoryx2(Box::new(ping)))
            }
            Transport::Udp => {
                let socket = UdpSocket::bind("127.0.0.1:0")?;
                let mut peer = spawn(socket.local_addr()?.to_string())?;
                // The peer announces itself with one datagram from its socket.
                socket.set_read_timeout(Some(CONNECT_TIMEOUT))?;
                let mut hello = [0u8; 8];
                let from = match socket.recv_from(&mut hello) {
                    Ok((_, from)) => from,
                    Err(e) => {
                        let _ = peer.kill();
                        let _ = peer.wait();
                        return Err(format!("floor peer did not connect: {e}").into());
                    }
                };
                socket.connect(from)?;
                (peer, PingEnd::Udp(UdpEnd::new(socket, wait)?))
            }
        };
        Ok(Floor {
            transport,
            wait,
            peer,
            end,
            plant,
            tick: 0,
        })
    }

    /// One round: send the state of the current tick, wait for its command (and, in lock-step
    /// mode, integrate the plant over it). Returns the round trip [ns].
    pub fn round(&mut self) -> Result<u64, FloorError> {
        let mut state = match &self.plant {
            Some(plant) => state_of(plant),
            None => StateSample::default(),
        };
        state.tick = self.tick;
        let waiter = waiter(self.wait);
        let sent_ns = monotonic_ns();
        state.published_ns = sent_ns;
        let command = match &mut self.end {
            PingEnd::Iceoryx2(ping) => {
                ping.states.send_copy(state)?;
                ping.state_ready.notify()?;
                ping.receive(&waiter)?
            }
            PingEnd::Udp(udp) => {
                udp.send(&state)?;
                udp.receive::<CommandSample>(&waiter)?
            }
        };
        let round_trip_ns = monotonic_ns() - sent_ns;
        if command.tick != self.tick {
            return Err(format!("expected command {}, got {}", self.tick, command.tick).into());
        }
        if let Some(plant) = &mut self.plant {
            plant.step(command.command);
        }
        self.tick += 1;
        Ok(round_trip_ns)
    }

    /// `rounds` rounds with their round-trip distribution.
    pub fn measure(&mut self, rounds: u64) -> Result<FloorStats, FloorError> {
        let mut histogram = Histogram::<u64>::new_with_bounds(1, 60_000_000_000, 3)?;
        let cpu_start = process_cpu_s();
        let start = Instant::now();
        for _ in 0..rounds {
            histogram.saturating_record(self.round()?);
        }
        let elapsed = start.elapsed().as_secs_f64();
        Ok(FloorStats {
            transport: self.transport,
            wait: self.wait,
            lockstep: self.plant.is_some(),
            rounds,
            rounds_per_s: rounds as f64 / elapsed,
            round_trip_ns: Percentiles::of(&histogram),
            ping_cpu_s: process_cpu_s() - cpu_start,
        })
    }

    /// Tells the peer to exit and reaps it.
    pub fn finish(mut self) -> Result<(), FloorError> {
        self.stop_peer()
    }

    fn stop_peer(&mut self) -> Result<(), FloorError> {
        let last = StateSample {
            flags: STATE_FLAG_FINAL,
            tick: self.tick,
            ..StateSample::default()
        };
        let sent = match &mut self.end {
            PingEnd::Iceoryx2(ping) => ping
                .states
                .send_copy(last)
                .map(|_| ())
                .map_err(|e| format!("{e:?}"))
                .and_then(|_| {
                    ping.state_ready
                        .notify()
                        .map(|_| ())
                        .map_err(|e| format!("{e:?}"))
                }),
            PingEnd::Udp(udp) => udp.send(&last).map_err(|e| e.to_string()),
        };
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            match self.peer.try_wait()? {
                Some(status) if status.success() => return Ok(()),
                Some(status) => return Err(format!("floor peer exited ({status})").into()),
                None if sent.is_ok() && Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(2))
                }
                None => {
                    let _ = self.peer.kill();
                    let _ = self.peer.wait();
                    return Err("floor peer did not exit and was killed".into());
                }
            }
        }
    }
}

impl Drop for Floor {
    fn drop(&mut self) {
        if let Ok(None) = self.peer.try_wait() {
            let _ = self.stop_peer();
        }
    }
}

impl IoxPing {
    fn connected(&self) -> bool {
        self.services.state.dynamic_config().number_of_subscribers() == 1
            && self
                .services
                .command
                .dynamic_config()
                .number_of_publishers()
                == 1
    }

    fn receive(&self, waiter: &Waiter) -> Result<CommandSample, FloorError> {
        let mut polls = 0;
        loop {
            if let Some(sample) = self.commands.receive()? {
                return Ok(*sample);
            }
            match &self.command_ready {
                Some(listener) => {
                    listener.timed_wait(|_| {}, WAIT_SLICE)?;
                }
                None => waiter.backoff(polls),
            }
            polls = polls.saturating_add(1);
        }
    }
}

/// Plain-old-data payloads go over UDP as their in-memory bytes (the cheapest possible
/// encoding, so the socket floor is not inflated by serialisation).
trait Wire: Copy {}
impl Wire for StateSample {}
impl Wire for CommandSample {}

impl UdpEnd {
    fn new(socket: UdpSocket, wait: WaitStrategy) -> std::io::Result<UdpEnd> {
        let blocking = wait == WaitStrategy::Event;
        socket.set_nonblocking(!blocking)?;
        if blocking {
            socket.set_read_timeout(Some(Duration::from_secs(1)))?;
        }
        Ok(UdpEnd { socket, blocking })
    }

    fn send<T: Wire>(&self, value: &T) -> std::io::Result<()> {
        // SAFETY: `T` is a #[repr(C)] payload without padding (docs/protocol.md §3).
        let bytes = unsafe {
            std::slice::from_raw_parts(value as *const T as *const u8, core::mem::size_of::<T>())
        };
        self.socket.send(bytes)?;
        Ok(())
    }

    /// The next datagram of exactly `size_of::<T>()` bytes. A blocking socket times out every
    /// second (`Ok(None)`), so the caller can check that the other side still exists.
    fn try_receive<T: Wire>(&self, waiter: &Waiter) -> std::io::Result<Option<T>> {
        let mut buffer = [0u8; 256];
        let mut polls = 0;
        loop {
            match self.socket.recv(&mut buffer) {
                Ok(n) if n == core::mem::size_of::<T>() => {
                    // SAFETY: exactly size_of::<T>() bytes of a T sent by `send`.
                    return Ok(Some(unsafe {
                        std::ptr::read_unaligned(buffer.as_ptr() as *const T)
                    }));
                }
                Ok(n) => {
                    return Err(std::io::Error::new(
                        ErrorKind::InvalidData,
                        format!("datagram of {n} bytes"),
                    ))
                }
                Err(e) if e.kind() == ErrorKind::WouldBlock && !self.blocking => {
                    waiter.backoff(polls);
                    polls = polls.saturating_add(1);
                    if polls.is_multiple_of(1_000_000) {
                        return Ok(None);
                    }
                }
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {
                    return Ok(None)
                }
                Err(e) => return Err(e),
            }
        }
    }

    fn receive<T: Wire>(&self, waiter: &Waiter) -> Result<T, FloorError> {
        let deadline_ns = monotonic_ns() + PEER_SILENCE_LIMIT_NS;
        loop {
            if let Some(value) = self.try_receive(waiter)? {
                return Ok(value);
            }
            if monotonic_ns() > deadline_ns {
                return Err("no answer over UDP".into());
            }
        }
    }
}

/// The pong side (the `floor-peer` binary, given the [`PeerSpec`] as JSON): answers every state with a command until
/// a FINAL state arrives, or exits when the ping side has been silent for 30 s.
pub fn run_peer(spec_json: &str) -> Result<(), FloorError> {
    let spec: PeerSpec = serde_json::from_str(spec_json)?;
    let wait = spec.wait;
    let waiter = waiter(wait);
    let mut controller: Option<Box<dyn Controller>> = match &spec.controller {
        Some(c) => Some(imp_controller::build(&c.config, c.dt_nd, c.limits)?),
        None => None,
    };
    let mut answer = |state: &StateSample| -> CommandSample {
        let command = match controller.as_mut() {
            Some(controller) => controller.step(&Measurement {
                tick: state.tick,
                reference: state.reference,
                velocity: state.velocity,
            }),
            None => 0.0,
        };
        CommandSample::new(state.tick, command, monotonic_ns())
    };
    match spec.transport {
        Transport::Iceoryx2 => {
            imp_bus::init_iceoryx_logging();
            let run = RunId::new(&spec.address)?;
            let node = NodeBuilder::new().create::<ipc::Service>()?;
            let services = LoopServices::new(&node, &run, Access::Open)?;
            let state_ready = match wait {
                WaitStrategy::Event => Some(services.state_ready.listener_builder().create()?),
                _ => None,
            };
            let states = services
                .state
                .subscriber_builder()
                .buffer_size(LOOP_BUFFER_SAMPLES)
                .create()?;
            let command_ready = services.command_ready.notifier_builder().create()?;
            let commands = publisher_blocking_on_full_buffer(
                &services.command,
                imp_bus::ORCHESTRATOR_SILENCE_LIMIT,
            )?;
            let mut last_heard_ns = monotonic_ns();
            let mut polls: u32 = 0;
            loop {
                let Some(state) = states.receive()? else {
                    match &state_ready {
                        Some(listener) => {
                            listener.timed_wait(|_| {}, WAIT_SLICE)?;
                        }
                        None => waiter.backoff(polls),
                    }
                    polls = polls.wrapping_add(1);
                    if polls.is_multiple_of(4096)
                        && monotonic_ns() - last_heard_ns > PEER_SILENCE_LIMIT_NS
                    {
                        return Err("ping side silent; giving up".into());
                    }
                    continue;
                };
                polls = 0;
                last_heard_ns = monotonic_ns();
                if state.is_final() {
                    return Ok(());
                }
                commands.send_copy(answer(&state))?;
                command_ready.notify()?;
            }
        }
        Transport::Udp => {
            let ping: SocketAddr = spec.address.parse()?;
            let socket = UdpSocket::bind("127.0.0.1:0")?;
            socket.connect(ping)?;
            socket.send(b"hello")?;
            let end = UdpEnd::new(socket, wait)?;
            loop {
                let state: StateSample = end.receive(&waiter)?;
                if state.is_final() {
                    return Ok(());
                }
                end.send(&answer(&state))?;
            }
        }
    }
}

fn state_of(plant: &Plant) -> StateSample {
    imp_participants::wire::state_sample(&plant.output())
}
