//! `scarleth-tunnel`: iceoryx2's zenoh link tunnel — the `iceoryx2-link` link over the
//! `iceoryx2-link-tunnel` backend and its zenoh carrier, the crates of `iox2-link-tunnel-zenoh`
//! 0.10.0 — with one change of schedule: samples and events are moved on every wake-up, the
//! services are discovered only every `--discover-ms`.
//!
//! Why: `iox2-link-tunnel-zenoh` runs a whole discovery (every local service's static config
//! read and parsed, its ports checked) before each propagation. On the robot PC that costs
//! ≈ 1.5 ms a round (≈ 0.9 ms on a workstation; `perf`: TOML parsing, file lookups), so with
//! `--poll 1` the tunnel spins at 100 % of a core and each hop of a rollout waits for a
//! discovery: ≈ 6 ms of a rollout's round trip (scripts/bench-remote). Propagation alone is a
//! pass over the bridges' ports. A service that appears (a new learner's trace service) is
//! bridged within `--discover-ms`.
//!
//!   scarleth-tunnel -z ZENOH.json5 -a SERVICE... [--poll-us N] [--discover-ms N]
//!                   [--listener EVENT_SERVICE]... [--monitor]
//!
//! The iceoryx2 domain is the one its config file names (iceoryx2's `Config::global_config`,
//! found as by every iceoryx2 process of the project; scripts/scarleth-link runs it in the
//! domain's directory). Stops on SIGINT/SIGTERM.

use clap::Parser;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_backend::AllowList;
use iceoryx2_link_tunnel::Tunnel;
use iceoryx2_log::{LogLevel, set_log_level_from_env_or};
use std::path::PathBuf;
use std::time::{Duration, Instant};

type ZenohTunnel = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// The command line.
#[derive(Parser)]
#[command(name = "scarleth-tunnel", version, about)]
struct Cli {
    /// The zenoh configuration (json5): endpoints, TLS, access control, QoS.
    #[arg(short = 'z', long, value_name = "PATH")]
    zenoh_config: PathBuf,
    /// Bridge the services whose names match this pattern (`*`: any characters, `?`: one).
    /// Repeatable; at least one: a tunnel that bridged everything would carry the operator's
    /// services too.
    #[arg(short = 'a', long = "allow", value_name = "SERVICE", required = true)]
    allow: Vec<String>,
    /// Move samples and events at least this often (µs), besides on the peer's data and on
    /// `--listener` events.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(100..=1_000_000))]
    poll_us: u64,
    /// Discover the services (local and the peer's) this often (ms).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..=10_000))]
    discover_ms: u64,
    /// Also wake when this iceoryx2 event service fires (repeatable).
    #[arg(long, value_name = "EVENT_SERVICE")]
    listener: Vec<String>,
    /// Report what every bridge moved, at trace log level.
    #[arg(long)]
    monitor: bool,
}

fn main() -> anyhow::Result<()> {
    set_log_level_from_env_or(LogLevel::Info);
    let cli = Cli::parse();
    let zenoh_config = zenoh::Config::from_file(&cli.zenoh_config)
        .map_err(|e| anyhow::anyhow!("{}: {e}", cli.zenoh_config.display()))?;
    let config = iceoryx2::config::Config::global_config();
    let node = NodeBuilder::new()
        .config(config)
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create the tunnel's iceoryx2 node: {e:?}"))?;
    let carrier = ZenohCarrier::create(zenoh_config)
        .map_err(|e| anyhow::anyhow!("open the zenoh session: {e:?}"))?;
    let allow = AllowList::new(&cli.allow);
    let mut tunnel: ZenohTunnel = Link::new(node, Tunnel::new(carrier, config))
        .with_filter(move |name: &ServiceName| allow.admits(name.as_str()));
    if cli.monitor {
        tunnel = tunnel.with_monitoring();
    }
    // woken by the peer's data (the carrier signals this listener)
    let peer = tunnel
        .listener()
        .map_err(|e| anyhow::anyhow!("create the tunnel's wake listener: {e:?}"))?;
    let user = cli
        .listener
        .iter()
        .map(|name| open_listener(tunnel.node(), name))
        .collect::<anyhow::Result<Vec<_>>>()?;
    eprintln!(
        "scarleth-tunnel {}: bridging {:?}; moving every {} µs and on wake-ups, discovering every {} ms",
        env!("CARGO_PKG_VERSION"),
        cli.allow,
        cli.poll_us,
        cli.discover_ms
    );

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| anyhow::anyhow!("create the wait set: {e:?}"))?;
    let _tick = waitset
        .attach_interval(Duration::from_micros(cli.poll_us))
        .map_err(|e| anyhow::anyhow!("attach the interval: {e:?}"))?;
    let _peer = waitset
        .attach_notification(&peer)
        .map_err(|e| anyhow::anyhow!("attach the wake listener: {e:?}"))?;
    let _user = user
        .iter()
        .map(|l| waitset.attach_notification(l))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| anyhow::anyhow!("attach a --listener: {e:?}"))?;

    let every = Duration::from_millis(cli.discover_ms);
    let mut discovered: Option<Instant> = None;
    let mut failing = Failing::default();
    let result = waitset.wait_and_process(|_| {
        let _ = peer.try_wait(|_| {});
        for l in &user {
            let _ = l.try_wait(|_| {});
        }
        // what is waiting goes first; then, when due, the services that came or went
        failing.note("propagation", tunnel.propagate().err());
        if discovered.is_none_or(|t| t.elapsed() >= every) {
            discovered = Some(Instant::now());
            failing.note("discovery", tunnel.discover().err());
            failing.note("propagation", tunnel.propagate().err());
        }
        CallbackProgression::Continue
    });
    match result {
        Ok(_) => {
            eprintln!("scarleth-tunnel: stopped");
            Ok(())
        }
        Err(e) => Err(anyhow::anyhow!("the wait set failed: {e:?}")),
    }
}

fn open_listener(node: &Node<ipc::Service>, name: &str) -> anyhow::Result<Listener<ipc::Service>> {
    let service_name =
        ServiceName::new(name).map_err(|e| anyhow::anyhow!("--listener {name:?}: {e:?}"))?;
    let service = node
        .service_builder(&service_name)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("--listener {name:?}: open the event service: {e:?}"))?;
    service
        .listener_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("--listener {name:?}: create the listener: {e:?}"))
}

/// An error of a round is said once when it starts and once when it ends, not every round.
#[derive(Default)]
struct Failing {
    propagation: Option<String>,
    discovery: Option<String>,
}

impl Failing {
    fn note(&mut self, what: &str, error: Option<impl std::fmt::Debug>) {
        let slot = if what == "discovery" {
            &mut self.discovery
        } else {
            &mut self.propagation
        };
        match (error.map(|e| format!("{e:?}")), slot.as_ref()) {
            (Some(e), Some(last)) if *last == e => {}
            (Some(e), _) => {
                eprintln!("scarleth-tunnel: {what} failed: {e}");
                *slot = Some(e);
            }
            (None, Some(_)) => {
                eprintln!("scarleth-tunnel: {what} works again");
                *slot = None;
            }
            (None, None) => {}
        }
    }
}
