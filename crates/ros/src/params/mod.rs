//! The node's declared parameters and the [`NodeConfig`] built from them.
//!
//! [`table`] is the single list of parameters (name, type, default, unit,
//! meaning, range); `config/params.yaml` documents the same list and a test
//! checks that the two agree. [`NodeConfig::from_args`] applies the
//! `--ros-args` (params files, `-p`, remaps, `__node`/`__ns`) and validates.

use std::path::PathBuf;

use dvl_gapfill_core::engine::CalibrationConfig;
use dvl_gapfill_core::engine::{EngineConfig, Method};
use dvl_gapfill_core::faults::{DeviceFlag, FaultConfig};
use dvl_gapfill_core::geometry::{BeamGeometry, GeometryConfig, BEAMS};
use dvl_gapfill_core::model::Backend;
use dvl_gapfill_core::vertical::DepthRowConfig;
use dvl_gapfill_core::window::WindowConfig;
use dvl_gapfill_rosargs::{resolve_params, ParamKind, ParamSpec, ParamValue, ResolvedParams, RosArgs, RosArgsError};

pub use crate::pipeline::attitude::{AttitudeConfig, AttitudeSource, WorldFrame};
pub use crate::pipeline::input::{DepthConfig, DepthSource, InputType};

mod table;
pub use table::table;

/// Default node name (also the top key of `config/params.yaml`).
pub const DEFAULT_NODE_NAME: &str = "dvl_gapfill";

/// Reliability of a topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reliability {
    /// Best effort (sensor data).
    BestEffort,
    /// Reliable.
    Reliable,
}

impl std::str::FromStr for Reliability {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "best_effort" => Ok(Reliability::BestEffort),
            "reliable" => Ok(Reliability::Reliable),
            _ => Err(format!("unknown reliability `{s}`: expected best_effort or reliable")),
        }
    }
}

/// QoS of one side (subscriptions or publications).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QosConfig {
    /// Reliability.
    pub reliability: Reliability,
    /// Keep-last depth.
    pub depth: usize,
}

/// `ROS_SECURITY_STRATEGY`: what to do when DDS Security was asked for but
/// cannot be set up (files missing, feature not built).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SecurityStrategy {
    /// Refuse to start (the default here; rcl's default is `Permissive`).
    Enforce,
    /// Log a warning and run without security.
    Permissive,
}

/// DDS Security (SROS2 enclave) for the node's participant, from
/// `ROS_SECURITY_ENABLE=true`, `ROS_SECURITY_KEYSTORE`, `ROS_SECURITY_ENCLAVE_OVERRIDE`,
/// `ROS_SECURITY_STRATEGY` and `--ros-args -e/--enclave` (see [`RosEnv::security`]).
#[derive(Clone, PartialEq)]
pub struct SecurityConfig {
    /// The enclave name (`/dvl_gapfill`): the override, else `-e/--enclave`, else the
    /// node's fully-qualified name.
    pub enclave: String,
    /// `<keystore>/enclaves/<enclave>`, holding the SROS2 file names
    /// ([`SECURITY_FILES`]); `None` when `ROS_SECURITY_KEYSTORE` is unset, which
    /// only `Permissive` accepts (the node then warns and runs unsecured).
    pub enclave_dir: Option<PathBuf>,
    /// Password of `key.pem`, handed to RustDDS (which, in 0.15.1, does not decrypt
    /// keys: the key must be unencrypted PKCS#8 PEM, as `ros2 security create_enclave`
    /// writes it). Empty by default; never printed.
    pub key_password: String,
    /// What to do when security cannot be set up.
    pub strategy: SecurityStrategy,
}

impl std::fmt::Debug for SecurityConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SecurityConfig")
            .field("enclave", &self.enclave)
            .field("enclave_dir", &self.enclave_dir)
            .field("key_password", &if self.key_password.is_empty() { "" } else { "<redacted>" })
            .field("strategy", &self.strategy)
            .finish()
    }
}

/// The files an SROS2 enclave directory must hold (the names RustDDS's
/// `DomainParticipantSecurityConfigFiles::with_ros_default_names` uses), with
/// what each one is.
pub const SECURITY_FILES: [(&str, &str); 6] = [
    ("identity_ca.cert.pem", "identity CA certificate"),
    ("cert.pem", "participant identity certificate"),
    ("key.pem", "participant private key"),
    ("permissions_ca.cert.pem", "permissions CA certificate"),
    ("governance.p7s", "signed governance document"),
    ("permissions.p7s", "signed permissions document"),
];

/// Everything the node needs.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeConfig {
    /// Node name.
    pub node_name: String,
    /// Node namespace (`/` or `/a/b`).
    pub namespace: String,
    /// DVL input topic (resolved, absolute).
    pub input_topic: String,
    /// DVL input type.
    pub input_type: InputType,
    /// Depth input.
    pub depth: DepthConfig,
    /// Attitude input.
    pub attitude: AttitudeConfig,
    /// Twist output topic (resolved).
    pub twist_topic: String,
    /// Status output topic (resolved).
    pub status_topic: String,
    /// Completed-beams topic (resolved); `None` = off (`output.beams_topic` empty).
    pub beams_topic: Option<String>,
    /// Diagnostics topic (resolved).
    pub diagnostics_topic: String,
    /// Diagnostics period, s.
    pub diagnostics_period_s: f64,
    /// Error velocity above this (m/s, median over the diagnostics period) warns "wrong preset?".
    pub max_error_velocity_mps: f64,
    /// `frame_id` of the output; empty = copy the input's.
    pub frame_id: String,
    /// Variance put on the angular diagonal of the twist covariance, rad²/s².
    pub angular_variance: f64,
    /// Subscription QoS.
    pub qos_in: QosConfig,
    /// Publication QoS.
    pub qos_out: QosConfig,
    /// Model directory; `None` = physics hold only.
    pub model_dir: Option<PathBuf>,
    /// Model forward pass.
    pub backend: Backend,
    /// Engine configuration.
    pub engine: EngineConfig,
    /// Restrict DDS to the loopback interface.
    pub localhost_only: bool,
    /// ROS domain id.
    pub domain_id: u16,
    /// Default log level from `--log-level`, if given.
    pub log_level: Option<String>,
    /// Every declared parameter with its final value (declared on the ROS node).
    pub parameters: Vec<(String, ParamValue)>,
    /// DDS Security; `None` = plain DDS (`ROS_SECURITY_ENABLE` is not `true`).
    pub security: Option<SecurityConfig>,
}

/// Errors building a [`NodeConfig`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// Command line or parameter problem.
    #[error(transparent)]
    Args(#[from] RosArgsError),
    /// The combination of values is unusable.
    #[error("parameter `{key}` ({origin}): {reason}")]
    Invalid {
        /// Parameter.
        key: String,
        /// Origin.
        origin: String,
        /// What is wrong.
        reason: String,
    },
    /// `ROS_DOMAIN_ID` is not a valid domain.
    #[error("ROS_DOMAIN_ID=`{0}` is not a domain id 0..=232")]
    BadDomain(String),
    /// The `ROS_SECURITY_*` variables or the enclave name are unusable.
    #[error("DDS Security: {0}")]
    Security(String),
}

/// Typed reads of resolved parameters: a value whose type does not match what
/// the code reads (a table and code out of step) is an error naming the key,
/// never a silent NaN or 0.
struct Typed<'a>(&'a ResolvedParams);

impl Typed<'_> {
    fn value(&self, k: &str) -> Result<&ParamValue, ConfigError> {
        self.0.get(k).ok_or_else(|| self.wrong(k, "is not in params::table() (internal)".into()))
    }

    fn wrong(&self, k: &str, reason: String) -> ConfigError {
        ConfigError::Invalid { key: k.into(), origin: self.0.origin(k).to_string(), reason }
    }

    fn str(&self, k: &str) -> Result<String, ConfigError> {
        let v = self.value(k)?;
        v.as_str().map(str::to_string).ok_or_else(|| self.wrong(k, format!("expected a string, found {v}")))
    }

    fn f64(&self, k: &str) -> Result<f64, ConfigError> {
        let v = self.value(k)?;
        v.as_f64().ok_or_else(|| self.wrong(k, format!("expected a number, found {v}")))
    }

    fn bool(&self, k: &str) -> Result<bool, ConfigError> {
        let v = self.value(k)?;
        v.as_bool().ok_or_else(|| self.wrong(k, format!("expected true or false, found {v}")))
    }

    fn i64(&self, k: &str) -> Result<i64, ConfigError> {
        let v = self.value(k)?;
        v.as_i64().ok_or_else(|| self.wrong(k, format!("expected an integer, found {v}")))
    }

    fn beams(&self, k: &str) -> Result<[f64; BEAMS], ConfigError> {
        self.numbers::<BEAMS>(k)
    }

    fn numbers<const N: usize>(&self, k: &str) -> Result<[f64; N], ConfigError> {
        let v = self.value(k)?;
        let a = v.as_f64_array().ok_or_else(|| self.wrong(k, format!("expected a list of {N} numbers, found {v}")))?;
        <[f64; N]>::try_from(a.as_slice()).map_err(|_| self.wrong(k, format!("expected {N} numbers, found {}", a.len())))
    }

    /// A string parameter parsed into its enum (`Method`, `DepthSource`, …).
    fn parse<T: std::str::FromStr>(&self, k: &str) -> Result<T, ConfigError>
    where
        T::Err: std::fmt::Display,
    {
        self.str(k)?.parse::<T>().map_err(|e| self.wrong(k, e.to_string()))
    }
}

/// Environment settings the node honours (`ROS_DOMAIN_ID`, `ROS_LOCALHOST_ONLY`,
/// `ROS_AUTOMATIC_DISCOVERY_RANGE`, `ROS_SECURITY_*`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RosEnv {
    /// `ROS_DOMAIN_ID`.
    pub domain_id: Option<String>,
    /// `ROS_LOCALHOST_ONLY`.
    pub localhost_only: Option<String>,
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`.
    pub discovery_range: Option<String>,
    /// `ROS_SECURITY_ENABLE` (`true` enables DDS Security).
    pub security_enable: Option<String>,
    /// `ROS_SECURITY_KEYSTORE` (the keystore root, holding `enclaves/`).
    pub security_keystore: Option<String>,
    /// `ROS_SECURITY_ENCLAVE_OVERRIDE` (an enclave name; wins over `-e/--enclave`).
    pub security_enclave_override: Option<String>,
    /// `ROS_SECURITY_STRATEGY` (`Enforce`, the default here, or `Permissive`).
    pub security_strategy: Option<String>,
}

impl RosEnv {
    /// Reads the process environment.
    pub fn from_process() -> Self {
        RosEnv {
            domain_id: std::env::var("ROS_DOMAIN_ID").ok(),
            localhost_only: std::env::var("ROS_LOCALHOST_ONLY").ok(),
            discovery_range: std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok(),
            security_enable: std::env::var("ROS_SECURITY_ENABLE").ok(),
            security_keystore: std::env::var("ROS_SECURITY_KEYSTORE").ok(),
            security_enclave_override: std::env::var("ROS_SECURITY_ENCLAVE_OVERRIDE").ok(),
            security_strategy: std::env::var("ROS_SECURITY_STRATEGY").ok(),
        }
    }

    /// DDS Security as rcl reads it: off unless `ROS_SECURITY_ENABLE=true`; the
    /// enclave is `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `enclave_arg`
    /// (`--ros-args -e`), else `fqn` (the node's fully-qualified name; rcl's
    /// default is `/`); its directory is `<ROS_SECURITY_KEYSTORE>/enclaves/<enclave>`.
    /// `ROS_SECURITY_STRATEGY` is `Enforce` (default) or `Permissive`
    /// (case-insensitive). Whether the files exist is checked when the
    /// participant is built (`node::make_secure_context`).
    pub fn security(&self, enclave_arg: Option<&str>, fqn: &str) -> Result<Option<SecurityConfig>, ConfigError> {
        let nonempty = |v: Option<&str>| v.map(str::trim).filter(|s| !s.is_empty()).map(str::to_string);
        if nonempty(self.security_enable.as_deref()).as_deref() != Some("true") {
            return Ok(None);
        }
        let strategy = match nonempty(self.security_strategy.as_deref()) {
            None => SecurityStrategy::Enforce,
            Some(s) if s.eq_ignore_ascii_case("enforce") => SecurityStrategy::Enforce,
            Some(s) if s.eq_ignore_ascii_case("permissive") => SecurityStrategy::Permissive,
            Some(s) => return Err(ConfigError::Security(format!("ROS_SECURITY_STRATEGY=`{s}` is neither `Enforce` nor `Permissive`"))),
        };
        let enclave =
            nonempty(self.security_enclave_override.as_deref()).or_else(|| nonempty(enclave_arg)).unwrap_or_else(|| fqn.to_string());
        let rel = enclave_rel_path(&enclave)?;
        let enclave = format!("/{}", rel.to_string_lossy());
        let enclave_dir = match nonempty(self.security_keystore.as_deref()) {
            Some(k) => Some(PathBuf::from(k).join("enclaves").join(rel)),
            None if strategy == SecurityStrategy::Enforce => {
                return Err(ConfigError::Security(
                    "ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set (set it to the keystore made by `ros2 security create_keystore`, or ROS_SECURITY_STRATEGY=Permissive to run unsecured)".into(),
                ))
            }
            None => None,
        };
        Ok(Some(SecurityConfig { enclave, enclave_dir, key_password: String::new(), strategy }))
    }

    /// The domain id (default 0).
    pub fn domain(&self) -> Result<u16, ConfigError> {
        match self.domain_id.as_deref().map(str::trim) {
            None | Some("") => Ok(0),
            Some(s) => s.parse::<u16>().ok().filter(|d| *d <= 232).ok_or_else(|| ConfigError::BadDomain(s.to_string())),
        }
    }

    /// True when DDS must stay on loopback.
    pub fn localhost_only(&self) -> bool {
        self.localhost_only.as_deref().map(str::trim) == Some("1")
            || self.discovery_range.as_deref().map(|s| s.trim().eq_ignore_ascii_case("LOCALHOST")) == Some(true)
    }
}

/// `/ns/name` from a node name and namespace.
fn fqn(node: &str, ns: &str) -> String {
    if ns == "/" {
        format!("/{node}")
    } else {
        format!("{ns}/{node}")
    }
}

/// An enclave name (`/a/b`, leading `/` optional) as a relative path `a/b`;
/// `.`/`..`, empty components and characters other than alphanumerics, `_`
/// and `-` are refused (an enclave is a path below the keystore).
fn enclave_rel_path(enclave: &str) -> Result<PathBuf, ConfigError> {
    let parts: Vec<&str> = enclave.trim_start_matches('/').split('/').collect();
    let ok = |c: &str| !c.is_empty() && c.chars().all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-');
    if parts.iter().all(|c| ok(c)) {
        Ok(parts.iter().collect())
    } else {
        Err(ConfigError::Security(format!("enclave `{enclave}` is not a name like `/dvl_gapfill` or `/ns/dvl_gapfill`")))
    }
}

/// The engine configuration of the resolved parameters, validated (signs ±1,
/// a geometry that spans 3-D).
fn engine_config(t: &Typed) -> Result<EngineConfig, ConfigError> {
    let signs = t.beams("geometry.signs")?;
    if let Some(s) = signs.iter().find(|s| **s != 1.0 && **s != -1.0) {
        return Err(t.wrong("geometry.signs", format!("each sign must be 1 or -1, got {s}")));
    }
    let engine = EngineConfig {
        geometry: GeometryConfig { tilt_deg: t.f64("geometry.tilt_deg")?, azimuths_deg: t.beams("geometry.azimuths_deg")?, signs },
        window: WindowConfig { length: t.i64("window.length")? as usize, max_gap_s: t.f64("window.max_gap_s")?, ..WindowConfig::default() },
        sample_period_s: t.f64("engine.sample_period_s")?,
        beam_sigma_mps: t.f64("engine.beam_sigma_mps")?,
        max_beam_mps: t.f64("engine.max_beam_mps")?,
        max_speed_mps: t.f64("engine.max_speed_mps")?,
        max_outage_s: t.f64("engine.max_outage_s")?,
        hold_sigma_mps: t.f64("engine.hold_sigma_mps")?,
        min_sigma_mps: t.f64("engine.min_sigma_mps")?,
        method: t.parse::<Method>("engine.method")?,
        self_score: CalibrationConfig {
            tau_s: t.f64("engine.self_score_tau_s")?,
            passes_per_ping: t.i64("engine.self_score_passes_per_ping")? as u32,
        },
        fault: FaultConfig {
            enabled: t.bool("fault.enabled")?,
            residual_gate_sigma: t.f64("fault.residual_gate_sigma")?,
            flagged_residual_gate_sigma: t.f64("fault.flagged_residual_gate_sigma")?,
            innovation_gate_sigma: t.f64("fault.innovation_gate_sigma")?,
            device_flag: t.parse::<DeviceFlag>("fault.device_flag")?,
            device_velocity: t.bool("fault.device_velocity")?,
            lookahead_max_s: t.f64("fault.lookahead_max_s")?,
            lookahead_gate_sigma: t.f64("fault.lookahead_gate_sigma")?,
        },
        depth_row: DepthRowConfig {
            enabled: t.bool("depth.rate_row")?,
            sigma_floor_mps: t.f64("depth.rate_sigma_floor_mps")?,
            min_variance_reduction: t.f64("depth.rate_min_variance_reduction")?,
            gate_sigma: t.f64("depth.rate_gate_sigma")?,
        },
    };
    BeamGeometry::new(engine.geometry.clone()).map_err(|e| t.wrong("geometry.azimuths_deg", e.to_string()))?;
    Ok(engine)
}

impl NodeConfig {
    /// Builds the configuration from the command line and environment.
    pub fn from_args(args: &RosArgs, env: &RosEnv) -> Result<NodeConfig, ConfigError> {
        let (node_name, namespace) = args.node_identity(DEFAULT_NODE_NAME, "/");
        let p = resolve_params(args, &fqn(&node_name, &namespace), &table())?;
        Self::from_resolved(&p, args, &node_name, &namespace, env)
    }

    /// The defaults (no arguments), with the given environment.
    pub fn defaults(env: &RosEnv) -> Result<NodeConfig, ConfigError> {
        Self::from_args(&RosArgs::default(), env)
    }

    fn from_resolved(p: &ResolvedParams, args: &RosArgs, node: &str, ns: &str, env: &RosEnv) -> Result<NodeConfig, ConfigError> {
        let t = Typed(p);
        let topic = |key: &str| -> Result<String, ConfigError> {
            let name = t.str(key)?;
            if name.is_empty() || name.ends_with('/') || name.contains("//") || name.contains(' ') {
                return Err(t.wrong(key, format!("`{name}` is not a valid topic name")));
            }
            Ok(args.remap_topic(&name, node, ns))
        };
        let qos = |prefix: &str| -> Result<QosConfig, ConfigError> {
            Ok(QosConfig {
                reliability: t.parse(&format!("{prefix}.qos.reliability"))?,
                depth: t.i64(&format!("{prefix}.qos.depth"))?.max(1) as usize,
            })
        };
        let model_dir = t.str("model_dir")?;
        let beams_topic = match t.str("output.beams_topic")?.as_str() {
            "" => None,
            _ => Some(topic("output.beams_topic")?),
        };
        let config = NodeConfig {
            node_name: node.to_string(),
            namespace: ns.to_string(),
            input_topic: topic("input.topic")?,
            input_type: t.parse("input.type")?,
            depth: DepthConfig {
                source: t.parse("depth.source")?,
                topic: topic("depth.topic")?,
                rho_kg_m3: t.f64("depth.rho_kg_m3")?,
                p_atm_pa: t.f64("depth.p_atm_pa")?,
                gravity_mps2: t.f64("depth.gravity_mps2")?,
                timeout_s: t.f64("depth.timeout_s")?,
                time_offset_s: t.f64("depth.time_offset_s")?,
            },
            attitude: AttitudeConfig {
                source: t.parse("attitude.source")?,
                topic: topic("attitude.topic")?,
                timeout_s: t.f64("attitude.timeout_s")?,
                world_frame: t.parse("attitude.world_frame")?,
                dvl_to_body_rpy_deg: t.numbers::<3>("attitude.dvl_to_body_rpy_deg")?,
                time_offset_s: t.f64("attitude.time_offset_s")?,
                max_rate_dps: t.f64("attitude.max_rate_dps")?,
            },
            twist_topic: topic("output.twist_topic")?,
            status_topic: topic("output.status_topic")?,
            beams_topic,
            diagnostics_topic: topic("output.diagnostics_topic")?,
            diagnostics_period_s: t.f64("diagnostics.period_s")?,
            max_error_velocity_mps: t.f64("diagnostics.max_error_velocity_mps")?,
            frame_id: t.str("output.frame_id")?,
            angular_variance: t.f64("output.angular_variance")?,
            qos_in: qos("input")?,
            qos_out: qos("output")?,
            model_dir: if model_dir.is_empty() { None } else { Some(PathBuf::from(model_dir)) },
            backend: t.parse("model.backend")?,
            engine: engine_config(&t)?,
            localhost_only: env.localhost_only(),
            domain_id: env.domain()?,
            log_level: args.default_log_level().map(str::to_string),
            parameters: p.values.iter().map(|(k, a)| (k.clone(), a.value.clone())).collect(),
            security: env.security(args.enclave.as_deref(), &fqn(node, ns))?,
        };
        config.check_topics(&t)?;
        config.check_beam_vectors(&t)?;
        Ok(config)
    }

    /// Every topic the node reads or writes, with the parameter that names it
    /// (depth and attitude only when their source is set, the completed beams only when on).
    pub fn topics(&self) -> Vec<(&'static str, &str)> {
        let mut topics = vec![("input.topic", self.input_topic.as_str())];
        if self.depth.source != DepthSource::None {
            topics.push(("depth.topic", self.depth.topic.as_str()));
        }
        if self.attitude.wanted() {
            topics.push(("attitude.topic", self.attitude.topic.as_str()));
        }
        topics.extend([("output.twist_topic", self.twist_topic.as_str()), ("output.status_topic", self.status_topic.as_str())]);
        if let Some(b) = &self.beams_topic {
            topics.push(("output.beams_topic", b.as_str()));
        }
        topics.push(("output.diagnostics_topic", self.diagnostics_topic.as_str()));
        topics
    }

    /// Two parameters naming one topic (after remapping) is an error: the
    /// node would read its own output, or publish two types on one topic,
    /// which DDS does not report.
    fn check_topics(&self, t: &Typed) -> Result<(), ConfigError> {
        let topics = self.topics();
        for (k, (key, name)) in topics.iter().enumerate() {
            if let Some((other, _)) = topics[..k].iter().find(|(_, n)| n == name) {
                return Err(t.wrong(key, format!("topic `{name}` is also `{other}`: give each input and output its own topic")));
            }
        }
        Ok(())
    }

    /// With the completed-beams output on, the geometry's beam vectors must
    /// go into its `beam_unit_vec` ([`crate::pipeline::beams_out::unit_vectors`]).
    fn check_beam_vectors(&self, t: &Typed) -> Result<(), ConfigError> {
        if self.beams_topic.is_none() {
            return Ok(());
        }
        let geometry = BeamGeometry::new(self.engine.geometry.clone()).map_err(|e| t.wrong("geometry.azimuths_deg", e.to_string()))?;
        crate::pipeline::beams_out::geometry_unit_vectors(&geometry).map_err(|e| t.wrong("output.beams_topic", e.to_string()))?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn root() -> &'static Path {
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
    }

    fn from_file(path: &Path) -> Result<NodeConfig, ConfigError> {
        let args = RosArgs::parse(["--ros-args", "--params-file", path.to_str().unwrap()]).unwrap();
        NodeConfig::from_args(&args, &RosEnv::default())
    }

    #[test]
    fn defaults_build_and_match_engine_defaults() {
        let c = NodeConfig::defaults(&RosEnv::default()).unwrap();
        assert_eq!(c.engine, EngineConfig::default());
        assert_eq!(c.input_topic, "/dvl/beams");
        assert_eq!(c.diagnostics_topic, "/diagnostics");
        assert_eq!(c.qos_in, QosConfig { reliability: Reliability::BestEffort, depth: 10 });
        assert_eq!(c.qos_out, QosConfig { reliability: Reliability::Reliable, depth: 10 });
        assert!(!c.localhost_only);
        assert_eq!(c.domain_id, 0);
    }

    #[test]
    fn params_yaml_parses_and_lists_every_parameter_with_its_default() {
        let path = root().join("config/params.yaml");
        let c = from_file(&path).unwrap();
        assert_eq!(c, NodeConfig::defaults(&RosEnv::default()).unwrap(), "params.yaml must hold the defaults");
        let text = std::fs::read_to_string(&path).unwrap();
        let given = dvl_gapfill_rosargs::params_from_yaml(&text, &path, "/dvl_gapfill").unwrap();
        for spec in table() {
            let (_, a) = given.iter().find(|(n, _)| n == spec.name).unwrap_or_else(|| panic!("{} missing from params.yaml", spec.name));
            assert_eq!(spec.check(&a.value).unwrap(), spec.default, "{}", spec.name);
        }
        assert_eq!(given.len(), table().len());
    }

    #[test]
    fn every_preset_parses() {
        let dir = root().join("config/presets");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().and_then(|x| x.to_str()) == Some("yaml") {
                let c = from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
                assert!(dvl_gapfill_core::geometry::BeamGeometry::new(c.engine.geometry.clone()).is_ok());
                n += 1;
            }
        }
        assert!(n >= 3, "{n} presets");
        let wl = from_file(&dir.join("water_linked_a50.yaml")).unwrap();
        assert_eq!(wl.input_type, InputType::WaterLinkedDvl);
        assert_eq!(wl.engine.geometry.tilt_deg, 22.5);
        assert_eq!(from_file(&dir.join("teledyne_workhorse.yaml")).unwrap().engine.geometry, GeometryConfig::missbeamnet());
        assert_eq!(from_file(&dir.join("nortek_dvl1000.yaml")).unwrap().engine.geometry.tilt_deg, 25.0);
    }

    #[test]
    fn remaps_and_namespace_apply_to_topics() {
        let args =
            RosArgs::parse(["--ros-args", "-r", "__ns:=/auv", "-r", "dvl/beams:=/sensors/dvl", "-p", "depth.source:=fluid_pressure"])
                .unwrap();
        let c = NodeConfig::from_args(&args, &RosEnv::default()).unwrap();
        assert_eq!(c.input_topic, "/sensors/dvl");
        assert_eq!(c.twist_topic, "/auv/dvl/twist");
        assert_eq!(c.depth.topic, "/auv/pressure");
        assert_eq!(c.depth.source, DepthSource::FluidPressure);
    }

    #[test]
    fn attitude_parameters_resolve_with_the_namespace_and_default_to_none() {
        let d = NodeConfig::defaults(&RosEnv::default()).unwrap();
        assert_eq!((d.attitude.source, d.attitude.world_frame, d.attitude.timeout_s), (AttitudeSource::None, WorldFrame::Enu, 1.0));
        assert_eq!((d.attitude.time_offset_s, d.depth.time_offset_s, d.attitude.max_rate_dps), (0.0, 0.0, 180.0));
        assert!(!d.topics().iter().any(|(k, _)| *k == "attitude.topic"), "no attitude topic without a source");
        let args = RosArgs::parse([
            "--ros-args",
            "-r",
            "__ns:=/auv",
            "-p",
            "attitude.source:=odometry",
            "-p",
            "attitude.world_frame:=ned",
            "-p",
            "attitude.dvl_to_body_rpy_deg:=[0.0, 180.0, 45.0]",
            "-p",
            "attitude.time_offset_s:=-0.25",
            "-p",
            "depth.time_offset_s:=0.5",
        ])
        .unwrap();
        let c = NodeConfig::from_args(&args, &RosEnv::default()).unwrap();
        assert_eq!((c.attitude.source, c.attitude.world_frame), (AttitudeSource::Odometry, WorldFrame::Ned));
        assert_eq!(c.attitude.topic, "/auv/imu/data");
        assert_eq!(c.attitude.dvl_to_body_rpy_deg, [0.0, 180.0, 45.0]);
        assert_eq!((c.attitude.time_offset_s, c.depth.time_offset_s), (-0.25, 0.5));
        assert!(c.topics().contains(&("attitude.topic", "/auv/imu/data")));
        let bad = RosArgs::parse(["--ros-args", "-p", "attitude.time_offset_s:=9.0"]).unwrap();
        assert!(NodeConfig::from_args(&bad, &RosEnv::default()).unwrap_err().to_string().contains("attitude.time_offset_s"));
    }

    #[test]
    fn bad_values_name_the_parameter() {
        for rule in ["geometry.signs:=[1, 1, 0.5, 1]", "geometry.azimuths_deg:=[0, 0, 0, 0]", "input.topic:=bad//name"] {
            let args = RosArgs::parse(["--ros-args", "-p", rule]).unwrap();
            let e = NodeConfig::from_args(&args, &RosEnv::default()).unwrap_err();
            let key = rule.split(":=").next().unwrap();
            assert!(e.to_string().contains(key), "{e}");
        }
    }

    #[test]
    fn the_completed_beams_topic_is_on_by_default_off_when_empty_and_may_not_clash() {
        let with = |rules: &[&str]| {
            let mut argv = vec!["--ros-args"];
            for r in rules {
                argv.extend(["-p", r]);
            }
            NodeConfig::from_args(&RosArgs::parse(argv).unwrap(), &RosEnv::default())
        };
        assert_eq!(with(&[]).unwrap().beams_topic.as_deref(), Some("/dvl/beams_completed"));
        assert_eq!(with(&["output.beams_topic:=\"\""]).unwrap().beams_topic, None);
        let clash = with(&["output.beams_topic:=dvl/beams"]).unwrap_err().to_string();
        assert!(clash.contains("output.beams_topic") && clash.contains("input.topic") && clash.contains("/dvl/beams"), "{clash}");
        let e = with(&["output.beams_topic:=/diagnostics"]).unwrap_err().to_string();
        assert!(e.contains("output.diagnostics_topic") && e.contains("output.beams_topic"), "{e}");
        // depth only counts when a depth source is set
        assert!(with(&["depth.topic:=dvl/twist"]).is_ok());
        let e = with(&["depth.topic:=dvl/twist", "depth.source:=depth"]).unwrap_err().to_string();
        assert!(e.contains("depth.topic") && e.contains("output.twist_topic"), "{e}");
    }

    #[test]
    fn environment_domain_and_localhost() {
        let env =
            RosEnv { domain_id: Some("42".into()), localhost_only: None, discovery_range: Some("localhost".into()), ..RosEnv::default() };
        let c = NodeConfig::defaults(&env).unwrap();
        assert_eq!(c.domain_id, 42);
        assert!(c.localhost_only);
        assert!(RosEnv { localhost_only: Some("1".into()), ..RosEnv::default() }.localhost_only());
        assert!(!RosEnv { localhost_only: Some("0".into()), ..RosEnv::default() }.localhost_only());
        assert!(RosEnv { domain_id: Some("300".into()), ..RosEnv::default() }.domain().is_err());
    }

    #[test]
    fn security_env_follows_rcl() {
        let on = |keystore: Option<&str>| RosEnv {
            security_enable: Some("true".into()),
            security_keystore: keystore.map(str::to_string),
            ..RosEnv::default()
        };
        // off unless exactly `true`
        assert_eq!(RosEnv::default().security(Some("/x"), "/dvl_gapfill").unwrap(), None);
        let one = RosEnv { security_enable: Some("1".into()), ..RosEnv::default() };
        assert_eq!(one.security(None, "/dvl_gapfill").unwrap(), None);
        // default enclave = the node's fully-qualified name; Enforce by default
        let s = on(Some("/ks")).security(None, "/ns/dvl_gapfill").unwrap().unwrap();
        assert_eq!(s.enclave, "/ns/dvl_gapfill");
        assert_eq!(s.enclave_dir.as_deref(), Some(Path::new("/ks/enclaves/ns/dvl_gapfill")));
        assert_eq!(s.strategy, SecurityStrategy::Enforce);
        // -e wins over the name, the override wins over -e
        let s = on(Some("/ks")).security(Some("/fleet/auv1"), "/dvl_gapfill").unwrap().unwrap();
        assert_eq!(s.enclave_dir.as_deref(), Some(Path::new("/ks/enclaves/fleet/auv1")));
        let env = RosEnv { security_enclave_override: Some("/over".into()), ..on(Some("/ks")) };
        assert_eq!(env.security(Some("/fleet/auv1"), "/dvl_gapfill").unwrap().unwrap().enclave, "/over");
        // no keystore: error under Enforce, None-dir under Permissive
        let e = on(None).security(None, "/dvl_gapfill").unwrap_err();
        assert!(e.to_string().contains("ROS_SECURITY_KEYSTORE"), "{e}");
        let perm = RosEnv { security_strategy: Some("Permissive".into()), ..on(None) };
        let s = perm.security(None, "/dvl_gapfill").unwrap().unwrap();
        assert_eq!((s.strategy, s.enclave_dir), (SecurityStrategy::Permissive, None));
        // bad strategy and path-escaping enclaves are refused
        let bad = RosEnv { security_strategy: Some("Sometimes".into()), ..on(Some("/ks")) };
        assert!(bad.security(None, "/dvl_gapfill").is_err());
        assert!(on(Some("/ks")).security(Some("/../etc"), "/dvl_gapfill").is_err());
        assert!(on(Some("/ks")).security(Some("/a//b"), "/dvl_gapfill").is_err());
    }

    #[test]
    fn security_config_debug_hides_the_password() {
        let s =
            SecurityConfig { enclave: "/e".into(), enclave_dir: None, key_password: "hunter2".into(), strategy: SecurityStrategy::Enforce };
        assert!(!format!("{s:?}").contains("hunter2"));
    }

    #[test]
    fn enclave_from_ros_args() {
        let args = RosArgs::parse(["--ros-args", "-e", "/fleet/auv1", "-r", "__ns:=/auv1"]).unwrap();
        let env = RosEnv { security_enable: Some("true".into()), security_keystore: Some("/ks".into()), ..RosEnv::default() };
        let c = NodeConfig::from_args(&args, &env).unwrap();
        assert_eq!(c.security.unwrap().enclave, "/fleet/auv1");
        let c = NodeConfig::from_args(&RosArgs::parse(["--ros-args", "-r", "__ns:=/auv1"]).unwrap(), &env).unwrap();
        assert_eq!(c.security.unwrap().enclave, "/auv1/dvl_gapfill");
    }
}
