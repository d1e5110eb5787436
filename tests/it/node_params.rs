//! The node declares every parameter on the ROS graph: a ros2-client peer calls
//! `<node>/list_parameters` and finds the whole table. Loopback-only, unique domain.

use crate::common;

use std::time::Duration;

use dvl_gapfill_ros::node::{make_context, spawn};
use dvl_gapfill_ros::params::{table, NodeConfig, RosEnv};
use dvl_gapfill_rosargs::RosArgs;
use ros2_client::qos::History;
use ros2_client::rcl_interfaces::{ListParametersRequest, ListParametersResponse};
use ros2_client::{Name, NodeName, NodeOptions, QosProfile, ServiceMapping, ServiceTypeName};

#[test]
fn parameter_services_list_every_declared_parameter() {
    let domain = common::unique_domain();
    let args =
        RosArgs::parse(["--ros-args", "-r", &format!("__node:=gapfill_params_{domain}"), "-p", "engine.max_outage_s:=12.5"]).unwrap();
    let mut config = NodeConfig::from_args(&args, &RosEnv::default()).unwrap();
    config.domain_id = domain;
    config.localhost_only = true;
    assert!(config.parameters.iter().any(|(n, v)| n == "engine.max_outage_s" && v.as_f64() == Some(12.5)));
    let fqn = format!("/{}", config.node_name);
    let node = spawn(config).expect("node");

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().unwrap();
    let names = rt.block_on(async {
        let ctx = make_context(domain, true).unwrap();
        let mut peer = ctx
            .new_node(NodeName::new("/", "param_peer").unwrap(), NodeOptions::new().enable_rosout(false).start_parameter_services(false))
            .unwrap();
        let qos = QosProfile::publisher_default().history(History::KeepLast { depth: 1 });
        let client = peer
            .create_client::<ListParametersRequest, ListParametersResponse>(
                ServiceMapping::Enhanced,
                &Name::new(&fqn, "list_parameters").unwrap(),
                &ServiceTypeName::new("rcl_interfaces", "ListParameters"),
                qos.clone(),
                qos,
            )
            .unwrap();
        let spin = peer.spinner().unwrap().spin();
        let body = async {
            tokio::time::timeout(Duration::from_secs(30), client.wait_for_service(&peer))
                .await
                .expect("list_parameters service on loopback within 30 s");
            let id = client.async_send_request(ListParametersRequest { depth: 0, prefixes: vec![] }).await.expect("request");
            let resp = tokio::time::timeout(Duration::from_secs(15), client.async_receive_response(id))
                .await
                .expect("response within 15 s")
                .expect("response");
            resp.result.names
        };
        tokio::select! { n = body => n, _ = spin => panic!("spinner ended") }
    });
    node.stop().expect("node stops");
    for spec in table() {
        assert!(names.iter().any(|n| n == spec.name), "{} not listed; got {names:?}", spec.name);
    }
}
