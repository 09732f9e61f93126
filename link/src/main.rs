//! `imp-link`: one side of a cross-host link (docs/cross-host.md). Exit codes: 0 done, 1 the
//! run or the link failed, 2 bad input, 128 + signal after SIGINT/SIGTERM.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Parser, Subcommand, ValueEnum};
use imp_bus::realtime::RealtimeSettings;
use imp_bus::system::SeatEnvironment;
use imp_bus::wait::SpinMargin;
use imp_bus::{RunId, WaitSettings, WaitStrategy};
use imp_link::far::FarOptions;
use imp_link::near::NearOptions;
use imp_link::system::{SystemFarOptions, SystemNearOptions};
use imp_link::tls::{LabHost, LabMaterial};
use imp_link::{floor, LinkError, LinkSettings};
use imp_loop_wire::JoinOptions;
use imp_loop_wire::Role;

#[derive(Parser)]
#[command(
    name = "imp-link",
    about = "Carries one co-simulation run between two hosts over zenoh"
)]
struct Cli {
    #[command(subcommand)]
    command: Side,
}

#[derive(Subcommand)]
enum Side {
    /// Beside the orchestrator: join run RUN_ID as the stand-in of the remote participant.
    Near {
        #[command(flatten)]
        link: LinkArgs,
        #[command(flatten)]
        run: RunArgs,
    },
    /// On the remote participant's host: host run RUN_ID there and admit the real participant.
    Far {
        #[command(flatten)]
        link: LinkArgs,
        #[command(flatten)]
        run: RunArgs,
        /// Start the participant with this command line (otherwise start it separately); a
        /// system participant gets its seat's environment (IMP_RUN_ID, IMP_PARTICIPANT,
        /// IMP_STEP_S, IMP_PACING, ...).
        #[arg(last = true)]
        participant: Vec<String>,
    },
    /// Raw zenoh floor, asking side: measures request/reply round trips (state out, command
    /// back) and prints them as JSON.
    FloorAsk {
        #[command(flatten)]
        link: LinkArgs,
        #[arg(long, default_value_t = 10_000)]
        round_trips: usize,
        /// How long to wait for the answering side [s].
        #[arg(long, default_value_t = 30.0)]
        connect_timeout_s: f64,
    },
    /// Raw zenoh floor, answering side.
    FloorAnswer {
        #[command(flatten)]
        link: LinkArgs,
        /// Give up after this long without a request [s].
        #[arg(long, default_value_t = 30.0)]
        idle_limit_s: f64,
    },
    /// Checks the link's TLS material and endpoints as `near` and `far` do at start (exit 2
    /// naming what is wrong), and says how the link would be protected.
    Check {
        #[command(flatten)]
        link: LinkArgs,
    },
    /// Makes a lab's TLS material: a CA (OUT/ca.pem, OUT/ca.key) and, per host, OUT/NAME with
    /// ca.pem, cert.pem and key.pem (keys 0600) for that host's `--tls OUT/NAME`.
    MakeCerts {
        /// Directory to write into; existing files are never replaced.
        #[arg(long)]
        out: PathBuf,
        /// NAME=ADDR[,ADDR...]: a host, and the addresses or DNS names the other host reaches
        /// it by (checked by the connecting side; repeatable).
        #[arg(long = "host", required = true)]
        hosts: Vec<LabHost>,
        /// Validity of each host certificate [days].
        #[arg(long, default_value_t = 365)]
        days: u64,
        /// Validity of a new CA [days].
        #[arg(long, default_value_t = 3650)]
        ca_days: u64,
        /// Issue the host certificates with the CA in this directory (its ca.pem and ca.key, as
        /// an earlier make-certs wrote them) instead of a new one: new hosts, or rotation.
        #[arg(long)]
        ca: Option<PathBuf>,
    },
}

#[derive(clap::Args)]
struct LinkArgs {
    /// zenoh endpoint to listen on, e.g. tcp/192.0.2.10:7447 (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// zenoh endpoint to connect to (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// zenoh config file (JSON5); --listen/--connect are added to it.
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Both sides of one link use the same name.
    #[arg(long, default_value = "imp")]
    link_name: String,
    /// The other side counts as gone after this long without a message [ms].
    #[arg(long, default_value_t = imp_link::DEFAULT_SILENCE_LIMIT.as_millis() as u64)]
    silence_limit_ms: u64,
    /// Pin this process, zenoh's threads included, to CPU number CPU: keep it off the core a
    /// spinning participant waits on (docs/cross-host.md, "Where the link runs"); reported and
    /// ignored when refused.
    #[arg(long)]
    cpu: Option<usize>,
    /// This host's TLS material: a directory with ca.pem, cert.pem and key.pem (`imp-link
    /// make-certs`); endpoints are then tls/HOST:PORT. Without it, the zenoh config's
    /// transport/link/tls names the files.
    #[arg(long, value_name = "DIR")]
    tls: Option<PathBuf>,
    /// Plain TCP (tcp/ endpoints): unencrypted and unauthenticated, anyone who reaches the
    /// endpoint can join the link (docs/cross-host.md, "Security").
    #[arg(long, conflicts_with = "tls")]
    insecure_link: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum RoleArg {
    Controller,
    Plant,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Role of the participant on the far host, in a run of the loop.
    #[arg(
        long,
        value_enum,
        required_unless_present = "participant_name",
        conflicts_with = "participant_name"
    )]
    role: Option<RoleArg>,
    /// Or its name, in a run of a system: the near side takes the bus step and pacing from
    /// IMP_STEP_S and IMP_PACING, as the orchestrator sets them (docs/cross-host.md).
    #[arg(long = "participant", id = "participant_name")]
    participant: Option<String>,
    /// The run on this host.
    #[arg(long)]
    run_id: String,
    /// How long to wait for the participant to say hello (or join) [s].
    #[arg(long, default_value_t = 60.0)]
    attach_timeout_s: f64,
    /// Wait strategy: auto (sleep-spin in realtime, spin-yield in afap), spin, spin-yield,
    /// sleep-spin or event. While the answer is due from the link, event (like any strategy in
    /// afap) blocks on zenoh's receive FIFO; while it is due from the local participant, event
    /// sleeps until just before the tick and polls, as sleep-spin does (docs/cross-host.md).
    #[arg(long, default_value = "auto", value_parser = imp_bus::wait::parse_wait_choice)]
    wait: WaitChoice,
    /// How long before a known deadline a sleeping strategy wakes up to spin: whole µs, or
    /// `auto` (as the participants take it).
    #[arg(long, default_value_t = SpinMargin::default())]
    spin_margin_us: SpinMargin,
}

/// An alias, so clap does not treat the flag as optional.
type WaitChoice = Option<WaitStrategy>;

impl Side {
    fn link(&self) -> Option<&LinkArgs> {
        match self {
            Side::Near { link, .. }
            | Side::Far { link, .. }
            | Side::FloorAsk { link, .. }
            | Side::FloorAnswer { link, .. } => Some(link),
            Side::Check { .. } => None,
            Side::MakeCerts { .. } => None,
        }
    }
}

impl LinkArgs {
    /// Applies `--cpu` to this process, before any zenoh session opens: every thread zenoh
    /// starts inherits it.
    fn pin(&self) {
        let pinning = RealtimeSettings {
            cpu: self.cpu,
            ..RealtimeSettings::default()
        };
        for applied in pinning.apply() {
            eprintln!("imp-link: {applied}");
        }
    }

    /// `connect_timeout`: how long to wait for the other side to listen.
    fn settings(&self, connect_timeout: Duration) -> LinkSettings {
        LinkSettings {
            zenoh_config: self.zenoh_config.clone(),
            listen: self.listen.clone(),
            connect: self.connect.clone(),
            name: self.link_name.clone(),
            silence_limit: Duration::from_millis(self.silence_limit_ms),
            connect_timeout,
            tls_dir: self.tls.clone(),
            insecure: self.insecure_link,
        }
    }
}

impl RunArgs {
    /// The loop's role, or `Err(name)` of a system's participant.
    fn seat(&self) -> Result<Role, &str> {
        match (self.role, &self.participant) {
            (Some(RoleArg::Controller), _) => Ok(Role::Controller),
            (Some(RoleArg::Plant), _) => Ok(Role::Plant),
            (None, Some(name)) => Err(name),
            (None, None) => unreachable!("clap requires --role or --participant"),
        }
    }

    /// The seat of a system participant: this run's id, name and waits, and the bus step and
    /// pacing from the environment.
    fn seat_environment(&self, name: &str) -> Result<SeatEnvironment, LinkError> {
        let environment = SeatEnvironment::from_vars(|key| match key {
            SeatEnvironment::RUN_ID => Some(self.run_id.clone()),
            SeatEnvironment::NAME => Some(name.to_string()),
            _ => std::env::var(key).ok(),
        })
        .map_err(LinkError::BadInput)?;
        Ok(SeatEnvironment {
            wait: self.wait(),
            ..environment
        })
    }

    fn wait(&self) -> WaitSettings {
        WaitSettings {
            strategy: self.wait,
            spin_margin: self.spin_margin_us,
        }
    }

    fn attach_timeout(&self) -> Duration {
        Duration::from_secs_f64(self.attach_timeout_s.max(0.0))
    }
}

fn run(cli: Cli) -> Result<String, LinkError> {
    match cli.command {
        Side::Near { link, run } => match run.seat() {
            Err(name) => imp_link::system::run_near(&SystemNearOptions {
                seat: run.seat_environment(name)?,
                attach_timeout: run.attach_timeout(),
                link: link.settings(run.attach_timeout()),
            }),
            Ok(role) => imp_link::near::run(&NearOptions {
                role,
                join: JoinOptions {
                    run_id: RunId::new(&run.run_id)?,
                    name: "imp-link".into(),
                    join_timeout: run.attach_timeout(),
                    wait: run.wait(),
                },
                attach_timeout: run.attach_timeout(),
                link: link.settings(run.attach_timeout()),
            }),
        },
        Side::Far {
            link,
            run,
            participant,
        } => match run.seat() {
            Err(name) => imp_link::system::run_far(&SystemFarOptions {
                run_id: RunId::new(&run.run_id)?,
                name: name.to_string(),
                attach_timeout: run.attach_timeout(),
                wait: run.wait(),
                command: participant,
                link: link.settings(run.attach_timeout()),
            }),
            Ok(role) => imp_link::far::run(&FarOptions {
                role,
                run_id: RunId::new(&run.run_id)?,
                attach_timeout: run.attach_timeout(),
                wait: run.wait(),
                command: participant,
                link: link.settings(run.attach_timeout()),
            }),
        },
        Side::FloorAsk {
            link,
            round_trips,
            connect_timeout_s,
        } => {
            let timeout = Duration::from_secs_f64(connect_timeout_s.max(0.0));
            floor::ask(&link.settings(timeout), round_trips.max(1), timeout)
                .map(|floor| floor.json())
        }
        Side::Check { link } => link
            .settings(Duration::ZERO)
            .prepare()
            .map(|prepared| prepared.security.to_string()),
        Side::MakeCerts {
            out,
            hosts,
            days,
            ca_days,
            ca,
        } => {
            let day = |days: u64| Duration::from_secs(days * 86_400);
            let written = LabMaterial {
                out,
                hosts,
                host_validity: day(days),
                ca_validity: day(ca_days),
                existing_ca: ca,
            }
            .write()?;
            Ok(written
                .iter()
                .map(|path| format!("wrote {}", path.display()))
                .collect::<Vec<_>>()
                .join("\n"))
        }
        Side::FloorAnswer { link, idle_limit_s } => {
            let idle_limit = Duration::from_secs_f64(idle_limit_s.max(0.0));
            floor::answer(&link.settings(idle_limit), idle_limit)
                .map(|answered| format!("answered {answered} requests"))
        }
    }
}

fn main() {
    let cli = Cli::parse();
    if let Some(link) = cli.command.link() {
        link.pin();
    }
    match run(cli) {
        Ok(report) => println!("{report}"),
        Err(e) => {
            eprintln!("imp-link: {e}");
            std::process::exit(e.exit_code());
        }
    }
}
