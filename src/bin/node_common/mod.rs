//! Transport shared by the two nodes: command line and parameters, logging, the ros2-client
//! context (honouring `ROS_DOMAIN_ID`), QoS profiles, topic helpers and the node clock
//! (wall time, or `/clock` with `use_sim_time`).

use std::sync::{Arc, Mutex};
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{Result, bail};
use futures::StreamExt;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
    qos::{Durability, History, WhenFull},
};
use serde::Serialize;
use serde::de::DeserializeOwned;

use risk_guidance::ros::args::NodeArgs;
use risk_guidance::ros::convert::time_s;
use risk_guidance::ros::node_params::ParamTable;
use risk_guidance::ros::params::ParamSet;

pub mod rosout;
pub mod services;
use risk_guidance::ros::{Clock, RosMessage};

/// Usage text shared by both nodes.
pub fn usage(name: &str) -> String {
    format!(
        "{name} [--ros-args] [--params-file FILE]... [-p NAME:=VALUE]... [-r __node:=NAME] \
         [-r __ns:=/NS] [-r TOPIC:=NEW] [--log-level LEVEL]\n\
         Environment: ROS_DOMAIN_ID (0..=232, default 0), RUST_LOG.\n\
         Parameters and topics: see README.md (section ROS 2)."
    )
}

/// Parsed arguments and names of a node.
pub struct NodeSetup {
    /// Arguments.
    pub args: NodeArgs,
    /// Node name.
    pub name: String,
    /// Namespace (`/` or `/ns`).
    pub namespace: String,
}

/// Parses the command line, initialises logging and reads the parameter files.
pub fn setup(default_name: &str) -> Result<(NodeSetup, ParamSet)> {
    let raw: Vec<String> = std::env::args().skip(1).collect();
    if raw.iter().any(|a| a == "--help" || a == "-h") {
        println!("{}", usage(default_name));
        std::process::exit(0);
    }
    let args = NodeArgs::parse(raw)?;
    let level = args.log_level.clone().unwrap_or_else(|| "info".into());
    let filter = std::env::var("RUST_LOG")
        .unwrap_or_else(|_| format!("{level},rustdds=error,ros2_client=warn"));
    let name = args
        .node_name
        .clone()
        .unwrap_or_else(|| default_name.to_string());
    let namespace = match args.namespace.as_deref() {
        None | Some("") | Some("/") => "/".to_string(),
        Some(ns) => format!("/{}", ns.trim_matches('/')),
    };
    // The logger name ROS uses: the namespace and node name joined with dots.
    let logger_name = if namespace == "/" {
        name.clone()
    } else {
        format!("{}.{name}", namespace.trim_matches('/').replace('/', "."))
    };
    rosout::init(&filter, logger_name);
    let params = ParamSet::load(&name, &namespace, &args.params_files, &args.overrides)?;
    Ok((
        NodeSetup {
            args,
            name,
            namespace,
        },
        params,
    ))
}

/// The start-up description of a node's model: terrain, grid, altitude model, then `extra`,
/// the frame and the clock.
pub fn model_line(
    model: &risk_guidance::sim::Scenario,
    extra: &str,
    frame: &str,
    use_sim_time: bool,
) -> String {
    format!(
        "model: terrain {} ({} x {} cells at {} m), altitude model {:?}, {extra}, frame {frame}, use_sim_time {use_sim_time}",
        model.terrain_source,
        model.terrain.rows(),
        model.terrain.cols(),
        model.terrain.cell_size_m(),
        model.sim.altitude_model,
    )
}

/// Set until the node's main loop runs: a signal then exits at once.
static STARTING: std::sync::LazyLock<Arc<std::sync::atomic::AtomicBool>> =
    std::sync::LazyLock::new(|| Arc::new(std::sync::atomic::AtomicBool::new(true)));
/// Set by the first SIGINT or SIGTERM once the main loop runs.
static STOP: std::sync::LazyLock<Arc<std::sync::atomic::AtomicBool>> =
    std::sync::LazyLock::new(|| Arc::new(std::sync::atomic::AtomicBool::new(false)));

/// Catches SIGINT and SIGTERM with plain signal handlers (signal-hook), first thing in `main`:
/// during start-up (parameters, terrain, DDS) a signal exits at once (status 128 + signal);
/// once the main loop runs, the first one asks it to stop ([`Shutdown`]) and a second one exits
/// at once. A node started in the background by a non-interactive shell inherits SIGINT as
/// *ignored*; without a handler from the first instruction on, a SIGINT during start-up was
/// lost and the node ran on (found by `tests/ros/signals.sh`).
pub fn catch_signals() -> Result<()> {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        // Handlers run in registration order.
        signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&STARTING))?;
        signal_hook::flag::register_conditional_shutdown(sig, 1, Arc::clone(&STOP))?;
        signal_hook::flag::register(sig, Arc::clone(&STOP))?;
    }
    Ok(())
}

/// The main loop's view of SIGINT / SIGTERM (see [`catch_signals`]).
pub struct Shutdown(());

impl Shutdown {
    /// The main loop starts: from now on a signal asks it to stop instead of exiting at once.
    pub fn new() -> Result<Self> {
        STARTING.store(false, std::sync::atomic::Ordering::SeqCst);
        Ok(Shutdown(()))
    }

    /// Whether SIGINT or SIGTERM has arrived.
    pub fn requested(&self) -> bool {
        STOP.load(std::sync::atomic::Ordering::SeqCst)
    }

    /// Completes within 10 ms of SIGINT or SIGTERM (at once if one has already arrived).
    pub async fn recv(&mut self) {
        while !self.requested() {
            tokio::time::sleep(std::time::Duration::from_millis(10)).await;
        }
        log::info!("SIGINT or SIGTERM: shutting down");
    }
}

/// Runs `fut` to completion on a two-worker tokio runtime.
pub fn block_on<F: std::future::Future>(fut: F) -> F::Output {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("tokio runtime")
        .block_on(fut)
}

/// `ROS_DOMAIN_ID` (default 0), validated.
pub fn domain_id() -> Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(s) if s.trim().is_empty() => Ok(0),
        Ok(s) => match s.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => bail!("ROS_DOMAIN_ID = {s:?}: must be an integer in 0..=232"),
        },
    }
}

/// The DDS context and the node.
pub fn make_node(setup: &NodeSetup) -> Result<(Context, Node)> {
    let domain = domain_id()?;
    let ctx = Context::with_options(ContextOptions::new().domain_id(domain))
        .map_err(|e| anyhow::anyhow!("DDS context on domain {domain}: {e:?}"))?;
    let name = NodeName::new(&setup.namespace, &setup.name)
        .map_err(|e| anyhow::anyhow!("node name {}/{}: {e:?}", setup.namespace, setup.name))?;
    let node = ctx
        .new_node(name, NodeOptions::new().enable_rosout(true))
        .map_err(|e| anyhow::anyhow!("creating the node: {e:?}"))?;
    log::info!(
        "node {}{}{} on ROS_DOMAIN_ID {domain}",
        setup.namespace,
        if setup.namespace.ends_with('/') {
            ""
        } else {
            "/"
        },
        setup.name
    );
    Ok((ctx, node))
}

/// Reliable, transient-local, keep-last 1: the latest value is delivered to late joiners.
pub fn latched() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::TransientLocal)
        .history(History::KeepLast { depth: 1 })
}

/// Reliable, volatile, keep-last `depth` (the ROS default profile).
pub fn reliable(depth: usize) -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

/// Best effort, volatile, keep-last `depth` (sensor data; matches reliable writers too).
pub fn best_effort(depth: usize) -> QosProfile {
    QosProfile::subscription_default()
        .reliability_best_effort()
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth })
}

fn type_name<M: RosMessage>() -> MessageTypeName {
    let (pkg, ty) = M::TYPE.split_once('/').expect("package/Type");
    MessageTypeName::new(pkg, ty)
}

/// The absolute topic name of `name` (after remapping): relative names are resolved in the
/// node's namespace here (ros2-client would turn `odom` in `/` into `//odom`).
pub fn topic_name(setup: &NodeSetup, name: &str) -> Result<Name> {
    let n = setup.args.remap(name);
    let full = if n.starts_with('/') {
        n.to_string()
    } else if setup.namespace == "/" {
        format!("/{n}")
    } else {
        format!("{}/{n}", setup.namespace)
    };
    Name::parse(&full).map_err(|e| anyhow::anyhow!("topic name {full:?}: {e:?}"))
}

/// The topic `name` (remapped, relative to the namespace) carrying `M`.
fn topic<M: RosMessage>(
    node: &mut Node,
    setup: &NodeSetup,
    name: &str,
    qos: &QosProfile,
) -> Result<ros2_client::dds::rustdds::Topic> {
    node.create_topic(&topic_name(setup, name)?, type_name::<M>(), qos)
        .map_err(|e| anyhow::anyhow!("topic {name}: {e:?}"))
}

/// A publisher of `M` on `name` (remapped, relative to the namespace).
pub fn publisher<M: RosMessage + Serialize>(
    node: &mut Node,
    setup: &NodeSetup,
    name: &str,
    qos: QosProfile,
) -> Result<Publisher<M>> {
    let t = topic::<M>(node, setup, name, &qos)?;
    node.create_publisher(&t, Some(qos))
        .map_err(|e| anyhow::anyhow!("publisher {name}: {e:?}"))
}

/// A subscription to `M` on `name` (remapped, relative to the namespace).
pub fn subscription<M: RosMessage + DeserializeOwned + 'static>(
    node: &mut Node,
    setup: &NodeSetup,
    name: &str,
    qos: QosProfile,
) -> Result<Subscription<M>> {
    let t = topic::<M>(node, setup, name, &qos)?;
    node.create_subscription(&t, Some(qos))
        .map_err(|e| anyhow::anyhow!("subscription {name}: {e:?}"))
}

/// Starts the node's background services: logs to `/rosout` from now on, and the parameter
/// services over `table` (see [`services`]); returns the set requests for the main loop.
/// (ros2-client's `Spinner` is not run: see [`services`].)
pub fn start_services(
    node: &mut Node,
    ctx: &Context,
    setup: &NodeSetup,
    table: Arc<Mutex<ParamTable>>,
) -> Result<services::Services> {
    rosout::attach(node.logging_handle());
    services::spawn_parameter_services(node, ctx, setup, table)
}

/// Publishes, logging (not propagating) a failure: a node keeps running.
pub async fn send<M: Serialize + std::fmt::Debug>(p: &Publisher<M>, what: &str, m: M) {
    if let Err(e) = p.async_publish(m).await {
        log::warn!("publishing {what}: {e:?}");
    }
}

/// The node clock: wall time, or the latest `/clock` with `use_sim_time`.
#[derive(Clone)]
pub struct NodeClock {
    sim: Option<Arc<Mutex<Option<f64>>>>,
}

impl NodeClock {
    /// A clock; with `use_sim_time` it subscribes to `/clock` and returns the subscription
    /// (to be driven with [`NodeClock::drive`]).
    pub fn new(
        node: &mut Node,
        setup: &NodeSetup,
        use_sim_time: bool,
    ) -> Result<(NodeClock, Option<Subscription<Clock>>)> {
        if !use_sim_time {
            return Ok((NodeClock { sim: None }, None));
        }
        let t = node
            .create_topic(
                &Name::new("/", "clock").unwrap(),
                type_name::<Clock>(),
                &best_effort(1),
            )
            .map_err(|e| anyhow::anyhow!("topic /clock: {e:?}"))?;
        let _ = setup;
        let sub = node
            .create_subscription(&t, Some(best_effort(1)))
            .map_err(|e| anyhow::anyhow!("subscription /clock: {e:?}"))?;
        Ok((
            NodeClock {
                sim: Some(Arc::new(Mutex::new(None))),
            },
            Some(sub),
        ))
    }

    /// Records a `/clock` message.
    pub fn on_clock(&self, c: &Clock) {
        if let Some(s) = &self.sim {
            *s.lock().unwrap() = Some(time_s(&c.clock));
        }
    }

    /// Now [s] on the node clock; `None` while simulated time has not started.
    pub fn now(&self) -> Option<f64> {
        match &self.sim {
            None => Some(
                SystemTime::now()
                    .duration_since(UNIX_EPOCH)
                    .map(|d| d.as_secs_f64())
                    .unwrap_or(0.0),
            ),
            Some(s) => *s.lock().unwrap(),
        }
    }
}

/// Next item of an optional subscription stream (pending forever when absent).
pub async fn next_clock(
    s: &mut Option<
        impl futures::Stream<Item = ros2_client::ReadResult<(Clock, ros2_client::MessageInfo)>> + Unpin,
    >,
) -> Option<Clock> {
    match s {
        None => futures::future::pending().await,
        Some(st) => match st.next().await {
            Some(Ok((c, _))) => Some(c),
            Some(Err(e)) => {
                log::warn!("/clock: {e:?}");
                None
            }
            None => futures::future::pending().await,
        },
    }
}

/// Logs a fatal setup error and exits with status 2 (bad configuration).
pub fn fail(e: anyhow::Error) -> ! {
    eprintln!("error: {e:#}");
    std::process::exit(2);
}

/// Resolves `Ok` or exits with the error.
pub trait OrExit<T> {
    /// The value, or exit 2 with the message.
    fn or_exit(self) -> T;
}

impl<T> OrExit<T> for Result<T> {
    fn or_exit(self) -> T {
        self.unwrap_or_else(|e| fail(e))
    }
}

/// Adds context naming the parameters to a parameter error.
pub fn params_error<E: std::error::Error + Send + Sync + 'static>(e: E) -> anyhow::Error {
    anyhow::Error::new(e).context("invalid parameters")
}
