//! The `@info` description of a cell ([`remote::info_key`]), for `cellctl --remote list`: a
//! JSON object.
//!
//! ```json
//! { "cell": "lwr", "host": "servo-pc", "dqcell": "0.1.0",
//!   "processes": [{ "name": "servo", "pid": 4242, "executable": "dqcell" }],
//!   "topics": [{ "name": "state", "key": "dqcell/lwr/state", "type": "dqcell::RobotState/v1",
//!                "size": 1024, "layout_hash": "0123456789abcdef", "rate_hz": 100.0 }],
//!   "allow_commands": false, "commands": ["operator"],
//!   "ros": { "enabled": false } }
//! ```
//!
//! `processes` are the cell's alive nodes but client tools (the gateway is one of them);
//! `rate_hz` is `null` for a topic exported at its full rate; `commands` the command topics
//! the gateway takes (`operator` alone, for a hold, without `allow_commands`). With
//! `[gateway.ros] enabled`, `ros` is
//! `{ "enabled": true, "distro": "jazzy", "domain_id": 0, "running": true,
//!    "namespace": "/lwr", "node": "/lwr/dqcell_gateway" }`: `running` whether the gateway
//! declared the view (it does not start without it).

use serde_json::{Value, json};

use crate::GatewayPlan;

/// This host's name (`/proc/sys/kernel/hostname`; `"unknown"` if it cannot be read).
#[must_use]
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_string())
}

/// The description of the cell of `plan` whose alive nodes are `nodes`; `ros_running`:
/// whether the ROS 2 view is declared.
#[must_use]
pub fn describe(
    plan: &GatewayPlan,
    host: &str,
    nodes: &[bus::NodeInfo],
    ros_running: bool,
) -> Value {
    let processes: Vec<Value> = nodes
        .iter()
        .filter(|n| n.process != Some(bus::Process::Client))
        .map(|n| {
            json!({
                "name": n.process.map_or_else(|| n.name.clone(), |p| p.name().to_string()),
                "pid": n.pid,
                "executable": n.executable,
            })
        })
        .collect();
    let topics: Vec<Value> = bus::TOPICS
        .iter()
        .filter(|t| remote::exportable(t.name))
        .map(|t| {
            json!({
                "name": t.name,
                "key": remote::topic_key(&plan.cell, t.name),
                "type": t.type_name,
                "size": t.size,
                "layout_hash": bus::format_hash(t.layout_hash),
                "rate_hz": plan.rate_of(t.name),
            })
        })
        .collect();
    let commands: Vec<&str> = if plan.allow_commands {
        remote::COMMAND_TOPICS.to_vec()
    } else {
        vec!["operator"]
    };
    let ros = match &plan.ros {
        Some(r) => json!({
            "enabled": true,
            "distro": match r.distro {
                cellconfig::gateway::RosDistro::Jazzy => "jazzy",
                cellconfig::gateway::RosDistro::Humble => "humble",
            },
            "domain_id": r.domain_id,
            "running": ros_running,
            "namespace": format!("/{}", rosview::ros_name(&plan.cell)),
            "node": format!("/{}/{}", rosview::ros_name(&plan.cell), rosview::NODE_NAME),
        }),
        None => json!({ "enabled": false }),
    };
    json!({
        "cell": plan.cell,
        "host": host,
        "dqcell": env!("CARGO_PKG_VERSION"),
        "processes": processes,
        "topics": topics,
        "allow_commands": plan.allow_commands,
        "commands": commands,
        "ros": ros,
    })
}
