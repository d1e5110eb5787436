//! DDS plumbing: participants restricted to loopback, DDS Security, QoS and type names.

use std::net::{IpAddr, Ipv4Addr};
use std::path::Path;

use ros2_client::qos::{History, WhenFull};
use ros2_client::{Context, MessageTypeName, Name, Node, Publisher, QosProfile, Subscription};
use rustdds::DomainParticipantBuilder;
use rustdds::Topic;
use serde::de::DeserializeOwned;
use serde::Serialize;

use super::NodeError;
use crate::params::{QosConfig, Reliability, SecurityConfig, SecurityStrategy, SECURITY_FILES};
use dvl_gapfill_msgs::RosMessage;

/// A ros2-client context on `domain_id`; with `localhost_only` the RustDDS
/// participant advertises and multicasts on 127.0.0.1 only
/// (`with_only_networks`), so nothing leaves the machine. No DDS Security
/// (see [`make_secure_context`]).
///
/// ros2-client's own `Context::new()` always uses domain 0 and every
/// interface, so the node and the tests always come through here.
pub fn make_context(domain_id: u16, localhost_only: bool) -> Result<Context, NodeError> {
    make_secure_context(domain_id, localhost_only, None)
}

/// Like [`make_context`], with DDS Security from an SROS2 enclave when
/// `security` is `Some`: the enclave's files are checked first (a missing one
/// is [`NodeError::SecurityFile`] under `Enforce`, a warning and a plain
/// participant under `Permissive`), then the participant is built with
/// RustDDS's builtin plugins (`DomainParticipantBuilder::builtin_security`).
/// A crate built without the `security` feature refuses (`Enforce`,
/// [`NodeError::SecurityNotBuilt`]) or warns and runs plain (`Permissive`).
pub fn make_secure_context(domain_id: u16, localhost_only: bool, security: Option<&SecurityConfig>) -> Result<Context, NodeError> {
    register_type_hashes();
    let mut b = DomainParticipantBuilder::new(domain_id);
    if localhost_only {
        b = b.with_only_networks([IpAddr::V4(Ipv4Addr::LOCALHOST)]).same_host_loopback(true);
    }
    let secured = match security {
        Some(sec) => match check_security(sec) {
            Ok(dir) => {
                b = with_security(b, dir, sec);
                true
            }
            Err(e) if sec.strategy == SecurityStrategy::Permissive => {
                log::warn!("{e}; ROS_SECURITY_STRATEGY=Permissive: running WITHOUT DDS Security");
                false
            }
            Err(e) => return Err(e),
        },
        None => false,
    };
    let dp = b.build().map_err(|e| match (secured, security) {
        (true, Some(sec)) => NodeError::Security {
            enclave: sec.enclave.clone(),
            reason: format!("RustDDS could not create the secure participant on domain {domain_id}: {e} (run with RUST_LOG=rustdds=error for the security plugin's reason)"),
        },
        _ => NodeError::dds(format!("participant on domain {domain_id}"), e),
    })?;
    if secured {
        log::info!("DDS Security on: enclave {}", security.map(|s| s.enclave.as_str()).unwrap_or_default());
    }
    Context::from_domain_participant(dp).map_err(|e| NodeError::dds("ros2-client context", e))
}

/// Registers the ROS 2 type hash (RIHS01, `typehash=RIHS01_<hex>;` as rmw
/// sends it) of every message type the node can publish or take, plus
/// `rcl_interfaces` `Log` and `ParameterEvent`, as the USER_DATA of every
/// local DataWriter/DataReader of that DDS type (the patched RustDDS in
/// `vendor/rustdds`). Once per process; a type whose hash cannot be computed
/// is logged and sent without one.
pub fn register_type_hashes() {
    static DONE: std::sync::Once = std::sync::Once::new();
    DONE.call_once(|| {
        use ::dvl_gapfill_msgs::{
            diagnostic_msgs, dvl_gapfill_msgs as gapfill, dvl_msgs, geometry_msgs, marine_acoustic_msgs, nav_msgs, sensor_msgs, std_msgs,
            typehash,
        };
        fn msg<T: RosMessage>() -> (&'static str, Result<String, typehash::Error>) {
            (T::DDS_TYPE, typehash::of::<T>())
        }
        fn rcl(dds: &'static str, (name, text, deps): (&str, &str, &[(&str, &str)])) -> (&'static str, Result<String, typehash::Error>) {
            (dds, typehash::type_hash(name, text, deps.iter().copied()))
        }
        let all = [
            msg::<geometry_msgs::TwistWithCovarianceStamped>(),
            msg::<gapfill::GapFillStatus>(),
            msg::<gapfill::DvlBeams>(),
            msg::<diagnostic_msgs::DiagnosticArray>(),
            msg::<sensor_msgs::FluidPressure>(),
            msg::<sensor_msgs::Imu>(),
            msg::<nav_msgs::Odometry>(),
            msg::<std_msgs::Float64>(),
            msg::<marine_acoustic_msgs::Dvl>(),
            msg::<dvl_msgs::Dvl>(),
            rcl("rcl_interfaces::msg::dds_::Log_", typehash::RCL_LOG),
            rcl("rcl_interfaces::msg::dds_::ParameterEvent_", typehash::RCL_PARAMETER_EVENT),
        ];
        for (dds_type, hash) in all {
            match hash {
                Ok(h) => rustdds::discovery::type_user_data::set_type_user_data(dds_type, typehash::user_data(&h)),
                Err(e) => log::warn!("no ROS 2 type hash for {dds_type}: {e}"),
            }
        }
    });
}

/// The enclave directory, when the crate has the `security` feature and the
/// directory holds every SROS2 file and an unencrypted key.
fn check_security(sec: &SecurityConfig) -> Result<&Path, NodeError> {
    if !cfg!(feature = "security") {
        return Err(NodeError::SecurityNotBuilt { enclave: sec.enclave.clone() });
    }
    let dir = sec
        .enclave_dir
        .as_deref()
        .ok_or_else(|| NodeError::Security { enclave: sec.enclave.clone(), reason: "ROS_SECURITY_KEYSTORE is not set".into() })?;
    if !dir.is_dir() {
        return Err(NodeError::Security {
            enclave: sec.enclave.clone(),
            reason: format!(
                "enclave directory `{}` does not exist (create it with `ros2 security create_enclave <keystore> {}`)",
                dir.display(),
                sec.enclave
            ),
        });
    }
    for (name, what) in SECURITY_FILES {
        let path = dir.join(name);
        let bad = |reason: String| NodeError::SecurityFile { what, path: path.clone(), reason };
        let meta = std::fs::metadata(&path).map_err(|e| bad(e.to_string()))?;
        if !meta.is_file() {
            return Err(bad("not a regular file".into()));
        }
        if name == "key.pem" {
            let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
            if text.contains("ENCRYPTED") {
                return Err(bad(
                    "the key is password-encrypted; RustDDS 0.15.1 reads only unencrypted PKCS#8 keys (`openssl pkcs8 -topk8 -nocrypt`)"
                        .into(),
                ));
            }
        }
    }
    Ok(dir)
}

/// `b` with RustDDS's builtin authentication, access control and crypto
/// plugins configured from the enclave's SROS2 files.
#[cfg(feature = "security")]
fn with_security(b: DomainParticipantBuilder, dir: &Path, sec: &SecurityConfig) -> DomainParticipantBuilder {
    let files = rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(dir, sec.key_password.clone());
    b.builtin_security(files)
}

/// Never reached: [`check_security`] refuses first without the feature.
#[cfg(not(feature = "security"))]
fn with_security(b: DomainParticipantBuilder, _dir: &Path, _sec: &SecurityConfig) -> DomainParticipantBuilder {
    b
}

/// The ros2-client QoS for a [`QosConfig`] (volatile, keep-last).
pub fn qos_profile(q: &QosConfig) -> QosProfile {
    let base = QosProfile::subscription_default().history(History::KeepLast { depth: q.depth });
    match q.reliability {
        Reliability::BestEffort => base.reliability_best_effort(),
        Reliability::Reliable => base.reliability_reliable(WhenFull::DEFAULT),
    }
}

/// ros2-client's type name for a message (`pkg`, `Name` from `pkg/msg/Name`).
pub fn type_name<T: RosMessage>() -> MessageTypeName {
    let mut parts = T::ROS_TYPE.split('/');
    let pkg = parts.next().unwrap_or_default();
    let name = parts.nth(1).unwrap_or_default();
    MessageTypeName::new(pkg, name)
}

/// The topic `topic_name` carrying `M` with `qos` on `node`. A bad name is
/// [`NodeError::Name`]; a DDS failure is [`NodeError::Dds`] on "`what` topic".
pub fn topic<M: RosMessage>(node: &mut Node, topic_name: &str, qos: &QosProfile, what: &str) -> Result<Topic, NodeError> {
    let name = Name::parse(topic_name).map_err(|e| NodeError::Name { name: topic_name.to_string(), reason: format!("{e:?}") })?;
    node.create_topic(&name, type_name::<M>(), qos).map_err(|e| NodeError::dds(format!("{what} topic"), e))
}

/// A publisher of `M` on `topic_name` with `qos` (see [`topic`]); a DDS failure is
/// [`NodeError::Dds`] on "`what` publisher".
pub fn advertise<M: RosMessage + Serialize>(
    node: &mut Node,
    topic_name: &str,
    qos: &QosProfile,
    what: &str,
) -> Result<Publisher<M>, NodeError> {
    let t = topic::<M>(node, topic_name, qos, what)?;
    node.create_publisher::<M>(&t, None).map_err(|e| NodeError::dds(format!("{what} publisher"), e))
}

/// A subscription to `M` on `topic_name` with `qos` (see [`topic`]); a DDS failure
/// is [`NodeError::Dds`] on "`what` subscription".
pub fn subscribe<M: RosMessage + DeserializeOwned + 'static>(
    node: &mut Node,
    topic_name: &str,
    qos: &QosProfile,
    what: &str,
) -> Result<Subscription<M>, NodeError> {
    let t = topic::<M>(node, topic_name, qos, what)?;
    subscribe_on(node, &t, what)
}

/// A subscription to `M` on an existing topic; a DDS failure is
/// [`NodeError::Dds`] on "`what` subscription".
pub fn subscribe_on<M: RosMessage + DeserializeOwned + 'static>(
    node: &mut Node,
    t: &Topic,
    what: &str,
) -> Result<Subscription<M>, NodeError> {
    node.create_subscription::<M>(t, None).map_err(|e| NodeError::dds(format!("{what} subscription"), e))
}

#[cfg(test)]
mod tests {
    use super::*;
    use dvl_gapfill_msgs::geometry_msgs::TwistWithCovarianceStamped;

    #[cfg(not(feature = "security"))]
    #[test]
    fn security_without_the_feature_says_to_rebuild() {
        let sec = SecurityConfig {
            enclave: "/dvl_gapfill".into(),
            enclave_dir: Some("/nonexistent".into()),
            key_password: String::new(),
            strategy: SecurityStrategy::Enforce,
        };
        let e = make_secure_context(0, true, Some(&sec)).err().expect("refused before any participant is built");
        assert!(matches!(e, NodeError::SecurityNotBuilt { .. }), "{e}");
        assert!(e.to_string().contains("--features security"), "{e}");
    }

    #[test]
    fn type_names_are_the_dds_form() {
        assert_eq!(type_name::<TwistWithCovarianceStamped>().dds_msg_type(), TwistWithCovarianceStamped::DDS_TYPE);
        assert_eq!(TwistWithCovarianceStamped::DDS_TYPE, "geometry_msgs::msg::dds_::TwistWithCovarianceStamped_");
    }
}
