//! `[gateway.ros]` of the cell's configuration, resolved into the gateway's plan and the view
//! it builds: `enabled = true, distro = "humble"` gives the Humble view (no type hash in the
//! keys or tokens), the default distribution Jazzy's RIHS01 hashes; off, no view. The keys are
//! written out here from rmw_zenoh's conventions, not computed by the code under test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use std::path::PathBuf;

use cellconfig::CellConfig;
use cellconfig::commands::Reach;
use cellconfig::gateway::RosDistro;
use model::{DescriptionSource, Robot, SerialChain};
use rosview::TopicId;
use rosview::rmw::TYPE_HASH_NOT_SUPPORTED;

struct RepoRobots;

impl DescriptionSource for RepoRobots {
    fn read(&mut self, path: &str) -> Result<String, String> {
        let full = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../../config/robots")
            .join(path);
        std::fs::read_to_string(&full).map_err(|e| format!("{}: {e}", full.display()))
    }
}

fn chain() -> SerialChain {
    match model::description::load(&mut RepoRobots, "lwr4plus.toml")
        .unwrap()
        .robot
    {
        Robot::Serial(c) => c,
        Robot::BimanualMobile(_) => panic!("not a serial chain"),
    }
}

/// The repository's `config/cell.toml` with its `[gateway.ros]` table's body replaced by
/// `ros`, resolved into the gateway's plan with the LWR4+ given to it.
fn plan_with(ros: &str) -> Result<gateway::GatewayPlan, String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    let text = std::fs::read_to_string(path).unwrap();
    let start = text
        .find("[gateway.ros]\n")
        .expect("cell.toml has [gateway.ros]");
    let body = start + "[gateway.ros]\n".len();
    let end = body
        + text[body..]
            .find("\n\n")
            .expect("a blank line after the table");
    let text = format!("{}{}{}", &text[..body], ros, &text[end..]);
    let config = CellConfig::parse(path, &text).map_err(|e| e.to_string())?;
    config.validate(path, &text).map_err(|e| e.to_string())?;
    let reach = Reach {
        centre: dq::Vec3::zeros(),
        radius: 1.0,
        source: "test",
    };
    let plan = gateway::GatewayPlan::resolve(path, &text, &config, "lwr", reach)
        .map_err(|e| e.to_string())?;
    Ok(plan.with_robot(
        "config/robots/lwr4plus.toml",
        &chain(),
        dq::UnitDualQuat::IDENTITY.to_array(),
    ))
}

#[test]
fn gateway_ros_enabled_with_distro_humble_gives_the_humble_view_without_type_hashes() {
    let plan = plan_with("enabled = true\ndistro = \"humble\"").unwrap();
    let ros = plan.ros.as_ref().expect("the view is on");
    assert_eq!(ros.distro, RosDistro::Humble);
    assert_eq!(ros.domain_id, 0);
    assert!(ros.robot.is_some(), "the robot was given to the plan");
    let view = ros.view(&plan.cell).unwrap();
    assert_eq!(
        view.topic(TopicId::JointStates).key_expr,
        "0/lwr/joint_states/sensor_msgs::msg::dds_::JointState_/TypeHashNotSupported"
    );
    assert_eq!(TYPE_HASH_NOT_SUPPORTED, "TypeHashNotSupported");
    for t in view.topics() {
        assert!(
            t.key_expr.ends_with("/TypeHashNotSupported"),
            "{}",
            t.key_expr
        );
        assert!(!t.key_expr.contains("RIHS01"), "{}", t.key_expr);
        let token = view
            .publisher_token(t.id, "0123456789abcdef0123456789abcdef", 0, 10)
            .unwrap();
        assert!(!token.contains("RIHS01"), "{token}");
        assert!(token.contains("/TypeHashNotSupported/"), "{token}");
    }
}

#[test]
fn gateway_ros_enabled_alone_gives_the_jazzy_view_with_rihs01_hashes_on_its_domain() {
    let plan = plan_with("enabled = true\ndomain_id = 42").unwrap();
    let ros = plan.ros.as_ref().expect("the view is on");
    assert_eq!(ros.distro, RosDistro::Jazzy);
    let view = ros.view(&plan.cell).unwrap();
    assert_eq!(
        view.topic(TopicId::JointStates).key_expr,
        "42/lwr/joint_states/sensor_msgs::msg::dds_::JointState_/\
         RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"
    );
    for t in view.topics() {
        assert!(t.key_expr.starts_with("42/"), "{}", t.key_expr);
        assert!(t.key_expr.contains("/RIHS01_"), "{}", t.key_expr);
    }
}

#[test]
fn gateway_ros_off_or_badly_set_gives_no_view() {
    // as shipped: off
    let plan = plan_with("enabled = false\ndistro = \"jazzy\"\ndomain_id = 0").unwrap();
    assert_eq!(plan.ros, None);
    // a distribution rmw_zenoh's view does not know, and a domain ROS 2 does not have, are
    // refused at load, naming the key
    let e = plan_with("enabled = true\ndistro = \"kilted\"").unwrap_err();
    assert!(e.contains("distro") || e.contains("kilted"), "{e}");
    let e = plan_with("enabled = true\ndomain_id = 233").unwrap_err();
    assert!(e.contains("domain_id"), "{e}");
}
