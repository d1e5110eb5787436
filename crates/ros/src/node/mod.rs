//! The live ROS 2 node over ros2-client (RustDDS): glue only, all estimation
//! is in [`dvl_gapfill_core::engine::Engine`].
//!
//! * **Inputs**: one DVL topic of the configured type (`DvlBeams`,
//!   `marine_acoustic_msgs/Dvl`, Water Linked `dvl_msgs/DVL`, converted by
//!   [`crate::pipeline::convert`]) and optionally a depth topic
//!   (`sensor_msgs/FluidPressure` → depth = (p − p_atm)/(ρ g), or a plain
//!   `std_msgs/Float64` depth, m). A depth is used for a DVL sample only when
//!   its header stamp is within `depth.timeout_s` of the DVL stamp; Float64 has
//!   no header, so it is taken as valid at the latest DVL stamp when it arrives.
//!   Optionally an attitude topic (`sensor_msgs/Imu` orientation or
//!   `nav_msgs/Odometry` pose orientation, `attitude.*`): with it, a ping waits
//!   for the attitude (and depth) stamped after it, at most
//!   [`NodeCore::max_aiding_wait`] of wall time ([`crate::pipeline`]'s wait).
//! * **Outputs**, per input sample: a `dvl_gapfill_msgs/GapFillStatus` always,
//!   and a `geometry_msgs/TwistWithCovarianceStamped` when the engine claims a
//!   velocity (≥ 1 valid beam, see the engine's rules). Both are stamped with
//!   the DVL sample's header stamp; `frame_id` is the input's unless
//!   `output.frame_id` overrides it. When the engine withholds, only the status
//!   is published and its `reason` says why.
//! * **Twist covariance** (row-major 6×6): the linear 3×3 block is the
//!   engine's velocity covariance; the DVL measures no rotation, so the
//!   angular twist is 0 with `output.angular_variance` (default 1e6 rad²/s²) on
//!   the angular diagonal and 0 off-diagonal (also 0 in the linear–angular
//!   blocks). robot_localization: use this twist with the angular entries of
//!   `twist0_config` set to false (it then ignores them); the large variance
//!   keeps a filter that does read them from trusting the zeros.
//! * **Time**: only header stamps. The engine resets its history when time
//!   goes backwards (a bag restarted) and the status and diagnostics report it.
//!   Nothing published carries a wall-clock time, so `ros2 bag play` works
//!   without `/clock` (and `use_sim_time` is not supported: ros2-client's
//!   `/clock` reader is not used). The wall clock only schedules `/diagnostics`
//!   (every `diagnostics.period_s`) and tells when input stopped; the
//!   diagnostics header carries the latest DVL stamp.
//! * **Network**: the domain is `ROS_DOMAIN_ID` (ros2-client would ignore it);
//!   `ROS_LOCALHOST_ONLY=1` or `ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST` make
//!   the participant loopback-only (RustDDS `with_only_networks([127.0.0.1])`:
//!   only 127.0.0.1 is advertised and no multicast interface is used; discovery
//!   then runs over RustDDS's localhost SPDP peers).
//! * **Security** (cargo feature `security`): `ROS_SECURITY_ENABLE=true`,
//!   `ROS_SECURITY_KEYSTORE`, `ROS_SECURITY_ENCLAVE_OVERRIDE`, `-e/--enclave`
//!   and `ROS_SECURITY_STRATEGY` select an SROS2 enclave and the participant
//!   uses RustDDS's DDS Security plugins ([`make_secure_context`],
//!   `docs/security.md`).
//! * **Parameters** are declared on the ros2-client node and its six parameter
//!   services are served from the event loop (`params_srv`, not ros2-client's
//!   spinner, whose `describe_parameters` answers a placeholder), so `ros2 param
//!   list/get/describe` work: `describe` gives the description with its unit, the
//!   range, choices and `read_only` from [`crate::params::table()`]. Changing a
//!   parameter at run time is refused (restart the node with new values).
//! * **Logging**: with [`rosout::install`] as the process logger (the binary
//!   does this), the node's own log lines at or above `--log-level` are also
//!   published on `/rosout` (`rcl_interfaces/msg/Log`, logger `ns.name`), from a
//!   bounded queue the event loop drains.

mod aiding;
mod dds;
mod params_srv;
pub mod rosout;

use self::aiding::{Aiding, AttitudeInput, DepthInput};
pub use self::dds::{advertise, make_context, make_secure_context, qos_profile, subscribe, subscribe_on, type_name};

use std::future::Future;
use std::pin::Pin;
use std::time::{Duration, Instant};

use futures::{FutureExt, Stream, StreamExt};
use ros2_client::{Context, NodeName, NodeOptions, ParameterValue};

use dvl_gapfill_core::engine::EngineError;
use dvl_gapfill_msgs::diagnostic_msgs::DiagnosticArray;
use dvl_gapfill_msgs::dvl_gapfill_msgs::GapFillStatus;
use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;
use dvl_gapfill_msgs::marine_acoustic_msgs;
use dvl_gapfill_rosargs::ParamValue as PV;

use crate::params::{NodeConfig, QosConfig, Reliability};
use crate::pipeline::input::{Decoded, InputMessage, InputVisitor};
use crate::pipeline::{build_engine, Counters, NodeCore, Outputs};

/// Errors that stop the node.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The engine rejected the configuration.
    #[error("engine configuration: {0}")]
    Engine(#[from] EngineError),
    /// DDS / ros2-client could not create something.
    #[error("DDS: {what}: {reason} (is another process holding the ports, or is the network namespace without a loopback?)")]
    Dds {
        /// What was being created.
        what: String,
        /// The ros2-client error.
        reason: String,
    },
    /// A name ROS does not accept.
    #[error("bad ROS name `{name}`: {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The node task failed to start or panicked.
    #[error("node thread: {0}")]
    Thread(String),
    /// A file of the DDS Security enclave is missing or unusable.
    #[error("DDS Security: {what} `{}`: {reason}", .path.display())]
    SecurityFile {
        /// Which SROS2 file (e.g. "participant private key").
        what: &'static str,
        /// Its path.
        path: std::path::PathBuf,
        /// Why it cannot be used.
        reason: String,
    },
    /// DDS Security could not be set up for the enclave.
    #[error("DDS Security (enclave `{enclave}`): {reason}")]
    Security {
        /// The enclave name.
        enclave: String,
        /// What went wrong.
        reason: String,
    },
    /// Security was requested but this binary has no DDS Security.
    #[error("DDS Security requested (ROS_SECURITY_ENABLE=true, enclave `{enclave}`) but dvl_gapfill was built without it: rebuild with `cargo build --release --features security` (needs libssl-dev and pkg-config), or unset ROS_SECURITY_ENABLE")]
    SecurityNotBuilt {
        /// The enclave name.
        enclave: String,
    },
}

impl NodeError {
    fn dds(what: impl Into<String>, e: impl std::fmt::Display) -> Self {
        NodeError::Dds { what: what.into(), reason: e.to_string() }
    }
}

/// What the node did, returned when it stops.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct NodeReport {
    /// Counters since start.
    pub counters: Counters,
    /// Status messages published.
    pub statuses_published: u64,
    /// Twists published.
    pub twists_published: u64,
    /// Completed-beams messages published.
    pub beams_published: u64,
    /// Diagnostics arrays published.
    pub diagnostics_published: u64,
    /// Publish calls that failed.
    pub publish_errors: u64,
    /// Models loaded.
    pub models_loaded: usize,
}

fn to_ros_value(v: &PV) -> ParameterValue {
    match v {
        PV::Bool(b) => ParameterValue::Boolean(*b),
        PV::Int(i) => ParameterValue::Integer(*i),
        PV::Double(d) => ParameterValue::Double(*d),
        PV::Str(s) => ParameterValue::String(s.clone()),
        PV::BoolArray(a) => ParameterValue::BooleanArray(a.clone()),
        PV::IntArray(a) => ParameterValue::IntegerArray(a.clone()),
        PV::DoubleArray(a) => ParameterValue::DoubleArray(a.clone()),
        PV::StrArray(a) => ParameterValue::StringArray(a.clone()),
    }
}

fn node_options(config: &NodeConfig) -> NodeOptions {
    // rosout: the node's own writer with rcl's QoS (`rosout::Rosout`); parameter
    // services: served by `params_srv` (describe_parameters from the table).
    let mut opts = NodeOptions::new().enable_rosout(false).start_parameter_services(false);
    for (name, value) in &config.parameters {
        opts = opts.declare_parameter(name, to_ros_value(value));
    }
    // Values are validated at start-up (declaration runs this validator too, with
    // the values just declared); afterwards every change is refused because the
    // engine is not reconfigured at run time.
    let declared: std::collections::BTreeMap<String, ParameterValue> =
        config.parameters.iter().map(|(n, v)| (n.clone(), to_ros_value(v))).collect();
    opts.parameter_validator(Box::new(move |name: &str, value: &ParameterValue| match declared.get(name) {
        Some(v) if v == value => Ok(()),
        Some(_) => {
            Err(format!("parameter `{name}` is read-only at run time: restart dvl_gapfill with the new value (e.g. -p {name}:=...)"))
        }
        None => Err(format!("`{name}` is not a dvl_gapfill parameter")),
    }))
}

/// Runs the node until `shutdown` resolves. Creates its own DDS participant on
/// `config.domain_id` (loopback-only when `config.localhost_only`, secured by
/// `config.security`, see [`make_secure_context`]).
pub async fn run(config: NodeConfig, shutdown: impl Future<Output = ()>) -> Result<NodeReport, NodeError> {
    let context = make_secure_context(config.domain_id, config.localhost_only, config.security.as_ref())?;
    run_with_context(&context, config, shutdown).await
}

/// Like [`run`] on an existing context (tests put peers on their own contexts).
pub async fn run_with_context(context: &Context, config: NodeConfig, shutdown: impl Future<Output = ()>) -> Result<NodeReport, NodeError> {
    let core = NodeCore::new(build_engine(&config)?, config.clone());
    log::info!(
        "dvl_gapfill: {} on {} ({}), twist {}, status {}, completed beams {}, domain {}, localhost_only {}, {} models",
        config.node_name,
        config.input_topic,
        config.input_type.ros_name(),
        config.twist_topic,
        config.status_topic,
        config.beams_topic.as_deref().unwrap_or("off"),
        config.domain_id,
        config.localhost_only,
        core.engine().bank().len()
    );
    let node_name = NodeName::new(&config.namespace, &config.node_name)
        .map_err(|e| NodeError::Name { name: format!("{}/{}", config.namespace, config.node_name), reason: format!("{e:?}") })?;
    let mut node = context.new_node(node_name, node_options(&config)).map_err(|e| NodeError::dds("node", format!("{e:?}")))?;
    let qos_out = qos_profile(&config.qos_out);
    // /diagnostics: reliable, keep-last 10 regardless of output QoS (what the aggregator expects).
    let diag_qos = qos_profile(&QosConfig { reliability: Reliability::Reliable, depth: 10 });
    let pubs = Pubs {
        twist: advertise::<TwistWithCovarianceStamped>(&mut node, &config.twist_topic, &qos_out, "twist")?,
        status: advertise::<GapFillStatus>(&mut node, &config.status_topic, &qos_out, "status")?,
        beams: config
            .beams_topic
            .as_ref()
            .map(|t| advertise::<marine_acoustic_msgs::Dvl>(&mut node, t, &qos_out, "completed beams"))
            .transpose()?,
        diag: advertise::<DiagnosticArray>(&mut node, &config.diagnostics_topic, &diag_qos, "diagnostics")?,
    };
    let rosout = rosout::Rosout::new(&mut node, context)?;
    let param_services = params_srv::ParamServices::new(&mut node, &config)?;
    let depth_sub = config.depth.source.visit(DepthInput { node: &mut node, config: &config }).transpose()?;
    let depth = match &depth_sub {
        Some(sub) => sub.events(&config.depth),
        None => Box::pin(futures::stream::pending()),
    };
    let attitude_sub = config.attitude.source.visit(AttitudeInput { node: &mut node, config: &config }).transpose()?;
    let attitude = match &attitude_sub {
        Some(sub) => sub.events(),
        None => Box::pin(futures::stream::pending()),
    };
    let spinner = node.spinner().map_err(|e| NodeError::dds("spinner", e))?;
    let spin = spinner.spin().map(|r| {
        if let Err(e) = r {
            log::error!("ros2-client spinner stopped: {e}");
        }
    });
    let aiding = Aiding { depth, attitude };
    let looped =
        EventLoop { config: &config, pubs, core, spin, shutdown, aiding, rosout, rosout_queue: rosout::take_queue(), param_services };
    config.input_type.visit(InputRun { context, node: &mut node, looped }).await
}

/// Subscribes to the input topic with message type `T` and runs the event
/// loop ([`InputType::visit`](crate::pipeline::InputType::visit)).
struct InputRun<'a, S, F> {
    context: &'a Context,
    node: &'a mut ros2_client::Node,
    looped: EventLoop<'a, S, F>,
}

type NodeFuture<'a> = Pin<Box<dyn Future<Output = Result<NodeReport, NodeError>> + 'a>>;

impl<'a, S: Future<Output = ()> + 'a, F: Future<Output = ()> + 'a> InputVisitor for InputRun<'a, S, F> {
    type Output = NodeFuture<'a>;
    fn visit<T: InputMessage>(self) -> Self::Output {
        Box::pin(async move {
            let InputRun { context, node, looped } = self;
            let config = looped.config;
            let qos_in = qos_profile(&config.qos_in);
            let topic = dds::topic::<T>(node, &config.input_topic, &qos_in, "input")?;
            let sub = subscribe_on::<T>(node, &topic, "input")?;
            // A second, never-read reader with the same QoS on the same topic: its
            // DataReader status stream reports RequestedIncompatibleQos, which
            // ros2-client's Subscription does not expose (its spinner drops the
            // participant-level event). It shares the topic's sample cache.
            let probe = qos_probe::<T>(context, &topic, &qos_in)?;
            let qos_events = Box::pin(incompatible_qos_events(&probe, config.input_topic.clone()));
            let inputs = Box::pin(sub.async_stream().map(|r| r.map(|(m, _)| m.decoded()).map_err(|e| e.to_string())));
            looped.run(node, inputs, qos_events).await
        })
    }
}

/// A reader that is never read, used only for its status events (see `run_with_context`).
type QosProbe<T> = rustdds::no_key::SimpleDataReader<T, rustdds::CDRDeserializerAdapter<T>>;

fn qos_probe<T: 'static + serde::de::DeserializeOwned>(
    context: &Context,
    topic: &rustdds::Topic,
    qos: &ros2_client::QosProfile,
) -> Result<QosProbe<T>, NodeError> {
    let dds_qos: rustdds::QosPolicies = qos.into();
    let sub = context.domain_participant().create_subscriber(&dds_qos).map_err(|e| NodeError::dds("QoS probe subscriber", e))?;
    sub.create_simple_datareader_no_key::<T, rustdds::CDRDeserializerAdapter<T>>(topic, Some(dds_qos))
        .map_err(|e| NodeError::dds("QoS probe reader", e))
}

/// `RequestedIncompatibleQos` events of `probe` as `(topic, policy)` pairs.
fn incompatible_qos_events<T: 'static>(probe: &QosProbe<T>, topic: String) -> impl Stream<Item = (String, String)> + '_ {
    use rustdds::StatusEvented;
    probe.as_async_status_stream().filter_map(move |st| {
        let t = topic.clone();
        async move {
            match st {
                rustdds::DataReaderStatus::RequestedIncompatibleQos { last_policy_id, .. } => Some((t, format!("{last_policy_id:?}"))),
                _ => None,
            }
        }
    })
}

struct Pubs {
    twist: ros2_client::Publisher<TwistWithCovarianceStamped>,
    status: ros2_client::Publisher<GapFillStatus>,
    /// The completed beams, when `output.beams_topic` is set.
    beams: Option<ros2_client::Publisher<marine_acoustic_msgs::Dvl>>,
    diag: ros2_client::Publisher<DiagnosticArray>,
}

impl Pubs {
    /// Publishes one input's outputs (twist when there is one, status, completed
    /// beams when on), counting successes and failures in `report`.
    async fn publish(&self, out: Outputs, report: &mut NodeReport) {
        if let Some(t) = out.twist {
            match self.twist.async_publish(t).await {
                Ok(()) => report.twists_published += 1,
                Err(e) => {
                    report.publish_errors += 1;
                    log::warn!("twist publish failed: {e:?}");
                }
            }
        }
        match self.status.async_publish(out.status).await {
            Ok(()) => report.statuses_published += 1,
            Err(e) => {
                report.publish_errors += 1;
                log::warn!("status publish failed: {e:?}");
            }
        }
        if let (Some(p), Some(m)) = (self.beams.as_ref(), out.beams) {
            match p.async_publish(m).await {
                Ok(()) => report.beams_published += 1,
                Err(e) => {
                    report.publish_errors += 1;
                    log::warn!("completed beams publish failed: {e:?}");
                }
            }
        }
    }
}

impl Pubs {
    /// Publishes released outputs in order ([`Pubs::publish`]).
    async fn publish_all(&self, outs: Vec<Outputs>, report: &mut NodeReport) {
        for out in outs {
            self.publish(out, report).await;
        }
    }
}

/// A timer's deadline: off when nothing waits, `max` from now when something
/// began to wait or the wait moved on (`renew`, or no deadline yet), else
/// unchanged: a held ping waits at most `max` after it or the last release.
fn deadline(waiting: bool, renew: bool, current: Option<tokio::time::Instant>, max: Duration) -> Option<tokio::time::Instant> {
    match (waiting, current) {
        (false, _) => None,
        (true, Some(t)) if !renew => Some(t),
        (true, _) => Some(tokio::time::Instant::now() + max),
    }
}

type InputItem = Result<Decoded, String>;

/// The node's event loop: inputs, depth, QoS events, the diagnostics timer
/// and the shutdown signal, multiplexed onto one [`NodeCore`].
struct EventLoop<'a, S, F> {
    config: &'a NodeConfig,
    pubs: Pubs,
    core: NodeCore,
    spin: S,
    shutdown: F,
    aiding: Aiding<'a>,
    rosout: rosout::Rosout,
    rosout_queue: Option<rosout::RosoutQueue>,
    param_services: params_srv::ParamServices,
}

/// The next queued `/rosout` line (never, without a queue).
async fn next_line(q: &mut Option<rosout::RosoutQueue>) -> Option<rosout::RosoutLine> {
    match q {
        Some(q) => q.recv().await,
        None => futures::future::pending().await,
    }
}

impl<S: Future<Output = ()>, F: Future<Output = ()>> EventLoop<'_, S, F> {
    async fn run(
        self,
        node: &ros2_client::Node,
        mut inputs: impl Stream<Item = InputItem> + Unpin,
        mut qos_events: impl Stream<Item = (String, String)> + Unpin,
    ) -> Result<NodeReport, NodeError> {
        let EventLoop { config, pubs, mut core, spin, shutdown, aiding, rosout, mut rosout_queue, param_services } = self;
        let Aiding { mut depth, mut attitude } = aiding;
        let mut param_requests = param_services.requests();
        let models_loaded = core.engine().bank().len();
        let mut report = NodeReport { models_loaded, ..NodeReport::default() };
        let mut diag_timer = tokio::time::interval(Duration::from_secs_f64(config.diagnostics_period_s));
        diag_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut last_input: Option<Instant> = None;
        let max_deferral = core.max_deferral();
        let mut deferred_until: Option<tokio::time::Instant> = None;
        let max_aiding_wait = core.max_aiding_wait();
        let mut aiding_until: Option<tokio::time::Instant> = None;
        let spin = spin.fuse();
        let shutdown = shutdown.fuse();
        futures::pin_mut!(spin, shutdown);
        loop {
            tokio::select! {
                biased;
                _ = &mut shutdown => break,
                _ = &mut spin => { log::warn!("spinner ended"); }
                item = inputs.next() => {
                    let Some(item) = item else { break };
                    match item {
                        Err(e) => {
                            log::warn!("input read error on {}: {e}", config.input_topic);
                            core.on_read_error(&e);
                        }
                        Ok(decoded) => {
                            last_input = Some(Instant::now());
                            let deferred = core.counters().deferred;
                            let outs = core.on_message(decoded);
                            let progressed = !outs.is_empty();
                            pubs.publish_all(outs, &mut report).await;
                            // a deferred ping waits for the next one at most fault.lookahead_max_s
                            deferred_until = deadline(core.is_deferring(), deferred != core.counters().deferred, deferred_until, max_deferral);
                            aiding_until = deadline(core.is_waiting_for_aiding(), progressed, aiding_until, max_aiding_wait);
                        }
                    }
                }
                _ = tokio::time::sleep_until(deferred_until.unwrap_or_else(tokio::time::Instant::now)), if deferred_until.is_some() => {
                    deferred_until = None;
                    if let Some(out) = core.flush_deferred() {
                        pubs.publish(out, &mut report).await;
                    }
                }
                Some((topic, policy)) = qos_events.next() => {
                    log::warn!("publisher on {topic} offers QoS incompatible with the node's ({policy}): it is not received");
                    core.on_incompatible_qos(&topic, &policy);
                }
                _ = tokio::time::sleep_until(aiding_until.unwrap_or_else(tokio::time::Instant::now)), if aiding_until.is_some() => {
                    // the aiding did not come in time: the pings go without it
                    aiding_until = None;
                    let deferred = core.counters().deferred;
                    let outs = core.release_all_waiting();
                    pubs.publish_all(outs, &mut report).await;
                    deferred_until = deadline(core.is_deferring(), deferred != core.counters().deferred, deferred_until, max_deferral);
                }
                Some(event) = depth.next() => {
                    let deferred = core.counters().deferred;
                    let outs = core.on_depth_event(event);
                    let progressed = !outs.is_empty();
                    pubs.publish_all(outs, &mut report).await;
                    deferred_until = deadline(core.is_deferring(), deferred != core.counters().deferred, deferred_until, max_deferral);
                    aiding_until = deadline(core.is_waiting_for_aiding(), progressed, aiding_until, max_aiding_wait);
                }
                Some(event) = attitude.next() => {
                    let deferred = core.counters().deferred;
                    let outs = core.on_attitude(event);
                    let progressed = !outs.is_empty();
                    pubs.publish_all(outs, &mut report).await;
                    deferred_until = deadline(core.is_deferring(), deferred != core.counters().deferred, deferred_until, max_deferral);
                    aiding_until = deadline(core.is_waiting_for_aiding(), progressed, aiding_until, max_aiding_wait);
                }
                Some((req_id, request)) = param_requests.next() => param_services.answer(node, req_id, request).await,
                _ = diag_timer.tick() => {
                    let arr = core.diagnostics(last_input.map(|t| t.elapsed().as_secs_f64()));
                    match pubs.diag.async_publish(arr).await {
                        Ok(()) => report.diagnostics_published += 1,
                        Err(e) => { report.publish_errors += 1; log::warn!("diagnostics publish failed: {e:?}"); }
                    }
                }
                Some(line) = next_line(&mut rosout_queue) => rosout.publish(line),
            }
        }
        // pings still held when the inputs end or the node stops are published (a deferred one decided from one side)
        let outs = core.flush_all();
        pubs.publish_all(outs, &mut report).await;
        // lines logged while stopping
        while let Some(line) = rosout_queue.as_mut().and_then(|q| q.try_recv().ok()) {
            rosout.publish(line);
        }
        report.counters = core.counters().clone();
        Ok(report)
    }
}

/// A node running on its own thread (with its own tokio runtime), for tests,
/// the demo and embedding.
#[derive(Debug)]
pub struct NodeHandle {
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<NodeReport, NodeError>>>,
}

impl NodeHandle {
    /// Stops the node and waits for its report.
    pub fn stop(mut self) -> Result<NodeReport, NodeError> {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| NodeError::Thread("node thread panicked".into()))?,
            None => Err(NodeError::Thread("already stopped".into())),
        }
    }
}

impl Drop for NodeHandle {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Starts the node on a new thread (its own participant, see [`run`]).
pub fn spawn(config: NodeConfig) -> Result<NodeHandle, NodeError> {
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    let thread = std::thread::Builder::new()
        .name("dvl_gapfill_node".into())
        .spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| NodeError::Thread(e.to_string()))?;
            rt.block_on(run(config, async move {
                let _ = rx.await;
            }))
        })
        .map_err(|e| NodeError::Thread(e.to_string()))?;
    Ok(NodeHandle { stop: Some(tx), thread: Some(thread) })
}
