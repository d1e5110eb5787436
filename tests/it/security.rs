//! DDS Security (cargo feature `security`): a node secured by an SROS2 enclave
//! refuses a plain (unauthenticated) publisher and accepts an authenticated one.
//!
//! The keystore is made at test time in a tempdir with the `openssl` CLI: one
//! EC prime256v1 CA (identity CA = permissions CA, as `ros2 security
//! create_keystore` does), a governance document signed by it
//! (`allow_unauthenticated_participants=false`, `enable_join_access_control=true`,
//! discovery/liveliness encrypted, topic data/metadata unprotected: with
//! `ENCRYPT` there RustDDS 0.15.1 matched the peers but delivered no sample,
//! see docs/security.md) and two enclaves (the node and a
//! trusted peer), each with its key, its CA-signed certificate and signed
//! permissions allowing every topic on domains 0..=232.
//! Run inside a private network namespace: `scripts/test.sh --test it security`.
#![cfg(feature = "security")]

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use dvl_gapfill_msgs::dvl_gapfill_msgs::DvlBeams;
use dvl_gapfill_ros::fake;
use dvl_gapfill_ros::node::{self, make_context, make_secure_context, NodeError};
use dvl_gapfill_ros::params::{InputType, NodeConfig, QosConfig, Reliability, SecurityConfig, SecurityStrategy, SECURITY_FILES};
use dvl_gapfill_sim::{SimConfig, Simulator};
use futures::StreamExt;

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl").args(args).current_dir(dir).output().expect("the openssl CLI runs");
    assert!(out.status.success(), "openssl {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
}

const GOVERNANCE: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
    <domain_access_rules>
        <domain_rule>
            <domains>
                <id_range>
                    <min>0</min>
                    <max>232</max>
                </id_range>
            </domains>
            <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
            <enable_join_access_control>true</enable_join_access_control>
            <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
            <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
            <rtps_protection_kind>NONE</rtps_protection_kind>
            <topic_access_rules>
                <topic_rule>
                    <topic_expression>*</topic_expression>
                    <enable_discovery_protection>true</enable_discovery_protection>
                    <enable_liveliness_protection>true</enable_liveliness_protection>
                    <enable_read_access_control>true</enable_read_access_control>
                    <enable_write_access_control>true</enable_write_access_control>
                    <metadata_protection_kind>NONE</metadata_protection_kind>
                    <data_protection_kind>NONE</data_protection_kind>
                </topic_rule>
            </topic_access_rules>
        </domain_rule>
    </domain_access_rules>
</dds>
"#;

fn permissions(cn: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
    xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-Security/20170901/omg_shared_ca_permissions.xsd">
    <permissions>
        <grant name="{cn}_grant">
            <subject_name>CN={cn}</subject_name>
            <validity>
                <not_before>2020-01-01T00:00:00</not_before>
                <not_after>2100-01-01T00:00:00</not_after>
            </validity>
            <allow_rule>
                <domains>
                    <id_range>
                        <min>0</min>
                        <max>232</max>
                    </id_range>
                </domains>
                <publish>
                    <topics>
                        <topic>*</topic>
                    </topics>
                </publish>
                <subscribe>
                    <topics>
                        <topic>*</topic>
                    </topics>
                </subscribe>
            </allow_rule>
            <default>DENY</default>
        </grant>
    </permissions>
</dds>
"#
    )
}

/// A keystore `<root>/enclaves/<name>` per enclave name (SROS2 layout), all
/// trusting one CA made here.
fn make_keystore(root: &Path, enclaves: &[&str]) {
    let ca = root.join("ca");
    std::fs::create_dir_all(&ca).unwrap();
    openssl(&ca, &["ecparam", "-name", "prime256v1", "-out", "ec.pem"]);
    openssl(
        &ca,
        &[
            "req",
            "-x509",
            "-newkey",
            "ec:ec.pem",
            "-nodes",
            "-keyout",
            "ca.key.pem",
            "-out",
            "ca.cert.pem",
            "-days",
            "3",
            "-subj",
            "/CN=dvl_gapfill_test_ca",
        ],
    );
    std::fs::write(ca.join("governance.xml"), GOVERNANCE).unwrap();
    openssl(
        &ca,
        &["smime", "-sign", "-in", "governance.xml", "-text", "-out", "governance.p7s", "-signer", "ca.cert.pem", "-inkey", "ca.key.pem"],
    );
    for (serial, name) in enclaves.iter().enumerate() {
        let dir = root.join("enclaves").join(name.trim_start_matches('/'));
        std::fs::create_dir_all(&dir).unwrap();
        let cn = name.trim_start_matches('/').replace('/', "_");
        let ca_cert = ca.join("ca.cert.pem");
        let ca_key = ca.join("ca.key.pem");
        let ec = ca.join("ec.pem");
        openssl(
            &dir,
            &[
                "req",
                "-newkey",
                &format!("ec:{}", ec.display()),
                "-nodes",
                "-keyout",
                "key.pem",
                "-out",
                "req.pem",
                "-subj",
                &format!("/CN={cn}"),
            ],
        );
        let serial = (serial + 1).to_string();
        openssl(
            &dir,
            &[
                "x509",
                "-req",
                "-days",
                "3",
                "-in",
                "req.pem",
                "-CA",
                &ca_cert.display().to_string(),
                "-CAkey",
                &ca_key.display().to_string(),
                "-out",
                "cert.pem",
                "-set_serial",
                &serial,
            ],
        );
        std::fs::write(dir.join("permissions.xml"), permissions(&cn)).unwrap();
        openssl(
            &dir,
            &[
                "smime",
                "-sign",
                "-in",
                "permissions.xml",
                "-text",
                "-out",
                "permissions.p7s",
                "-signer",
                &ca_cert.display().to_string(),
                "-inkey",
                &ca_key.display().to_string(),
            ],
        );
        std::fs::copy(&ca_cert, dir.join("identity_ca.cert.pem")).unwrap();
        std::fs::copy(&ca_cert, dir.join("permissions_ca.cert.pem")).unwrap();
        std::fs::copy(ca.join("governance.p7s"), dir.join("governance.p7s")).unwrap();
    }
}

fn security(keystore: &Path, enclave: &str) -> SecurityConfig {
    SecurityConfig {
        enclave: enclave.to_string(),
        enclave_dir: Some(keystore.join("enclaves").join(enclave.trim_start_matches('/'))),
        key_password: String::new(),
        strategy: SecurityStrategy::Enforce,
    }
}

fn beams(n: usize, seed: u64) -> Vec<DvlBeams> {
    let cfg = SimConfig { seed, rate_hz: 5.0, ..SimConfig::default() };
    let mut s = Simulator::new(cfg, dvl_gapfill_core::geometry::BeamGeometry::new(Default::default()).unwrap());
    s.take_pings(n).iter().map(|p| fake::dvl_beams(p, "dvl_link")).collect()
}

/// A plain (non-secure) participant publishes `msgs` on the node's input topic and
/// listens on its status topic. Returns (its writer matched a reader, statuses received).
fn plain_peer(config: &NodeConfig, msgs: Vec<DvlBeams>, match_wait: Duration) -> (bool, usize) {
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime");
    rt.block_on(async {
        let ctx = make_context(config.domain_id, true).expect("plain peer context");
        let common::Peer { mut node, publisher, statuses: st_sub, .. } =
            common::Peer::<DvlBeams>::new(&ctx, config, &format!("intruder_{}", config.domain_id));
        let spinner = node.spinner().expect("spinner").spin();
        let body = async {
            let matched = tokio::time::timeout(match_wait, publisher.wait_for_subscription(&node)).await.is_ok();
            let mut statuses = 0usize;
            let mut st_stream = Box::pin(st_sub.async_stream());
            let send = async {
                for m in msgs {
                    let _ = publisher.async_publish(m).await;
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                tokio::time::sleep(Duration::from_secs(2)).await;
            };
            let recv = async {
                while let Some(r) = st_stream.next().await {
                    if r.is_ok() {
                        statuses += 1;
                    }
                }
            };
            tokio::select! {
                _ = send => {}
                _ = recv => {}
            }
            (matched, statuses)
        };
        tokio::select! {
            r = body => r,
            _ = spinner => panic!("plain peer spinner ended"),
        }
    })
}

fn assert_keystore_files(dir: &Path) {
    for (name, _) in SECURITY_FILES {
        assert!(dir.join(name).is_file(), "keystore generation left out {name}");
    }
}

#[test]
fn secure_node_refuses_unauthenticated_publisher_and_accepts_authenticated_one() {
    let t0 = Instant::now();
    let tmp = tempfile::tempdir().unwrap();
    let keystore = tmp.path().join("keystore");
    let domain = common::unique_domain();
    let mut config = common::node_config(InputType::DvlBeams, domain);
    config.qos_in = QosConfig { reliability: Reliability::Reliable, depth: 1000 };
    let node_enclave = format!("/{}", config.node_name);
    make_keystore(&keystore, &[&node_enclave, "/trusted_peer"]);
    let node_sec = security(&keystore, &node_enclave);
    assert_keystore_files(node_sec.enclave_dir.as_deref().unwrap());
    config.security = Some(node_sec);
    let handle = node::spawn(config.clone()).expect("secure node starts");

    // (a) a plain participant: never matched, nothing it sends is an input
    let (matched, statuses) = plain_peer(&config, beams(40, 21), Duration::from_secs(8));
    assert!(!matched, "the plain publisher matched the secure node's reader");
    assert_eq!(statuses, 0, "the plain subscriber received the secure node's status");

    // (b) an authenticated peer with its own enclave: inputs and twists flow
    let peer_sec = security(&keystore, "/trusted_peer");
    let n = 40;
    let got = common::exchange_with(&config, Some(&peer_sec), beams(n, 22), Duration::from_millis(20), Duration::from_secs(40));
    let report = handle.stop().expect("node stops cleanly");
    assert_eq!(got.statuses.len(), n, "one status per authenticated input (report {report:?})");
    assert!(!got.twists.is_empty(), "the authenticated peer received twists");
    assert_eq!(report.counters.inputs as usize, n, "inputs = the authenticated peer's messages only (the plain peer's 40 gave 0)");
    assert_eq!(report.twists_published as usize, got.twists.len());
    assert!(t0.elapsed() < Duration::from_secs(120), "took {:?}", t0.elapsed());
}

#[test]
fn missing_enclave_file_is_an_error_naming_it() {
    let tmp = tempfile::tempdir().unwrap();
    let keystore = tmp.path().join("keystore");
    make_keystore(&keystore, &["/lonely"]);
    let sec = security(&keystore, "/lonely");
    let dir: PathBuf = sec.enclave_dir.clone().unwrap();
    std::fs::remove_file(dir.join("permissions.p7s")).unwrap();
    match make_secure_context(common::unique_domain(), true, Some(&sec)) {
        Err(e @ NodeError::SecurityFile { .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("permissions.p7s") && msg.contains("signed permissions document"), "{msg}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(_) => panic!("a participant was built without permissions.p7s"),
    }
    // Permissive: warns and builds a plain participant instead
    let permissive = SecurityConfig { strategy: SecurityStrategy::Permissive, ..sec.clone() };
    assert!(make_secure_context(common::unique_domain(), true, Some(&permissive)).is_ok());
    // a missing enclave directory names the directory
    let gone = security(&keystore, "/not_there");
    let e = make_secure_context(common::unique_domain(), true, Some(&gone)).err().expect("missing enclave refused");
    assert!(e.to_string().contains("not_there") && e.to_string().contains("does not exist"), "{e}");
}

#[test]
fn encrypted_private_key_is_refused_with_a_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let keystore = tmp.path().join("keystore");
    make_keystore(&keystore, &["/locked"]);
    let sec = security(&keystore, "/locked");
    let dir = sec.enclave_dir.clone().unwrap();
    openssl(&dir, &["pkcs8", "-topk8", "-in", "key.pem", "-out", "key.enc.pem", "-passout", "pass:secret"]);
    std::fs::rename(dir.join("key.enc.pem"), dir.join("key.pem")).unwrap();
    let e = make_secure_context(common::unique_domain(), true, Some(&sec)).err().expect("encrypted key refused");
    assert!(e.to_string().contains("key.pem") && e.to_string().contains("encrypted"), "{e}");
}
