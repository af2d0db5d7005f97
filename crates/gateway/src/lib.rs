//! The cell's Zenoh gateway (`dqcell gateway`, issue 17): the only process of the cell that
//! talks to the network. It attaches to the bus as a subscriber (as the recorder does, so it can
//! never slow a writer) and puts the cell's non-real-time view on Zenoh, as `crates/remote`
//! defines it; the real-time loops never leave the host.
//!
//! The testable core, without the process's shell (`cell::process::run_gateway` adds the
//! heartbeat, systemd's notify and the logs):
//!
//! - [`GatewayPlan`]: what the gateway runs on, resolved once from `[gateway]`
//!   (`cell::plan` resolves it with the others);
//! - [`policy`]: which topics go out ([`policy::exported`], never [`remote::NEVER_EXPORTED`])
//!   and each one's [`policy::RateLimiter`];
//! - [`acl`]: the Zenoh configuration the gateway runs with, its access control generated from
//!   the never-exported list;
//! - [`commands`]: what a remote command must pass (the same checks and texts as a local
//!   `cellctl`'s, `cellconfig::commands`);
//! - [`info`]: the `@info` description;
//! - [`ros`]: the ROS 2 view on Zenoh (rmw_zenoh's keys, tokens and attachment; the encoding is
//!   `rosview`'s);
//! - [`Gateway`]: the loop, one [`Gateway::cycle`] per poll.

pub mod acl;
pub mod commands;
pub mod info;
pub mod policy;
pub mod ros;
mod run;

use std::net::IpAddr;

use cellconfig::commands::Reach;
use cellconfig::gateway::{Endpoint, Interface, RosDistro};
use cellconfig::{CellConfig, ConfigError};
use control::goal::GoalLimits;
use model::SerialChain;

pub use run::{Gateway, GatewayError, wall_clock_offset};

/// The ROS 2 view's settings (`[gateway.ros]`, when on).
#[derive(Clone, Debug, PartialEq)]
pub struct RosPlan {
    /// The distribution of the ROS 2 machines.
    pub distro: RosDistro,
    /// Their `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// The cell's robot, which the view describes (the URDF, the links' transforms): given by
    /// the cell's plan ([`GatewayPlan::with_robot`]); without it the gateway refuses to start
    /// the view.
    pub robot: Option<RosRobot>,
}

/// The robot the ROS 2 view describes: the chain the cell's plan loaded and the wrench
/// pipeline's control frame.
#[derive(Clone, Debug)]
pub struct RosRobot {
    /// The robot description file it was loaded from (for messages).
    pub source: String,
    /// The chain.
    pub chain: SerialChain,
    /// The control frame in the flange, vec8 (`x^f_c`, the wrench file's
    /// `control_in_flange`): the frame of `/<c>/wrench`.
    pub control_in_flange: [f64; 8],
}

impl PartialEq for RosRobot {
    /// The same file, control frame, chain parameters and locked joints (a chain is built
    /// from these alone).
    fn eq(&self, other: &RosRobot) -> bool {
        self.source == other.source
            && self.control_in_flange == other.control_in_flange
            && self.chain.params() == other.chain.params()
            && self.chain.locked() == other.chain.locked()
    }
}

impl RosPlan {
    /// The [`rosview::RosView`] of cell `cell` on this plan.
    ///
    /// # Errors
    /// Why it cannot be built, naming the cause: no robot given, a robot the view cannot
    /// describe, a domain id out of range, a control frame that is not a pose.
    pub fn view(&self, cell: &str) -> Result<rosview::RosView, String> {
        let Some(robot) = &self.robot else {
            return Err(format!(
                "the ROS 2 view of cell \"{cell}\" has no robot to describe (the cell's plan \
                 gives it; this gateway plan was made without one)"
            ));
        };
        let settings = rosview::RosSettings {
            cell: cell.to_string(),
            domain_id: self.domain_id,
            distro: match self.distro {
                RosDistro::Jazzy => rosview::rmw::Distro::Jazzy,
                RosDistro::Humble => rosview::rmw::Distro::Humble,
            },
            control_in_flange: robot.control_in_flange,
        };
        rosview::RosView::new(settings, &robot.chain).map_err(|e| {
            format!(
                "the ROS 2 view of cell \"{cell}\" (robot {}) cannot be built: {e}",
                robot.source
            )
        })
    }
}

/// The TLS files (`[gateway.tls]`), their paths resolved.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsPlan {
    /// The certificate authority's certificate.
    pub root_ca: String,
    /// The gateway's certificate.
    pub certificate: String,
    /// The gateway's private key.
    pub private_key: String,
}

/// What a remote goal is checked against: the same as `cellctl goal` on the host.
#[derive(Clone, Debug, PartialEq)]
pub struct GoalChecks {
    /// The robot's reach sphere.
    pub reach: Reach,
    /// The supervisor's workspace box and end-effector speeds.
    pub limits: GoalLimits,
    /// Where they came from, as `cellctl goal` names them (`[supervisor] of FILE`).
    pub source: String,
}

/// The gateway, resolved (`[gateway]`).
#[derive(Clone, Debug, PartialEq)]
pub struct GatewayPlan {
    /// Whether it runs (`dqcell up`, the systemd unit).
    pub enabled: bool,
    /// The configuration file.
    pub file: String,
    /// The cell's name.
    pub cell: String,
    /// The Zenoh endpoints it listens on, with the interface's binding.
    pub listen: Vec<String>,
    /// The Zenoh endpoints it connects to, with the interface's binding.
    pub connect: Vec<String>,
    /// The interface it may use.
    pub interface: Option<Interface>,
    /// The addresses it must keep off (`fri.local`, `netft.local`, when not loopback): a
    /// named interface that carries one is refused when the gateway starts.
    pub guarded: Vec<(&'static str, IpAddr)>,
    /// Every exported topic with its rate limit (Hz; `None`: full), in [`bus::TOPICS`] order.
    pub rates: Vec<(&'static str, Option<f64>)>,
    /// Commands beyond a hold are taken.
    pub allow_commands: bool,
    /// The ROS 2 view, when on.
    pub ros: Option<RosPlan>,
    /// The TLS files, when `[gateway.tls]` is given.
    pub tls: Option<TlsPlan>,
    /// A Zenoh configuration file for the rest, resolved.
    pub zenoh_config: Option<String>,
    /// What a remote goal is checked against.
    pub goal: GoalChecks,
}

/// `endpoint` bound to `interface`: Zenoh's `#iface=NAME`, or `#bind=ADDRESS:0` for a
/// connection from an address (a listen endpoint is on that address already).
fn bound(endpoint: &str, interface: Option<&Interface>, listening: bool) -> String {
    match interface {
        Some(Interface::Name(n)) => format!("{endpoint}#iface={n}"),
        Some(Interface::Address(a)) if !listening => match a {
            IpAddr::V4(v4) => format!("{endpoint}#bind={v4}:0"),
            IpAddr::V6(v6) => format!("{endpoint}#bind=[{v6}]:0"),
        },
        _ => endpoint.to_string(),
    }
}

impl GatewayPlan {
    /// `[gateway]` of the validated configuration `config` (read from `file`, whose text is
    /// `text`), for cell `cell` (the command line may have renamed it) whose robot reaches
    /// `reach`.
    ///
    /// # Errors
    /// A rate for no topic, or for one that never leaves the host (the configuration's own
    /// validation does not know the topics).
    pub fn resolve(
        file: &str,
        text: &str,
        config: &CellConfig,
        cell: &str,
        reach: Reach,
    ) -> Result<GatewayPlan, ConfigError> {
        let g = &config.gateway;
        let fail = |key: &str, reason: String| ConfigError::at(file, text, "gateway", key, reason);
        let interface = g.interface().map_err(|r| fail("interface", r))?;
        let endpoints = |key: &str, list: &[String], listening: bool| {
            list.iter()
                .map(|e| {
                    let ep = Endpoint::parse(e).map_err(|r| fail(key, r))?;
                    Ok(bound(&ep.to_zenoh(), interface.as_ref(), listening))
                })
                .collect::<Result<Vec<String>, ConfigError>>()
        };
        // a rate for each topic named, and only for exported ones
        for name in g.rates.keys() {
            let reason = if !bus::TOPICS.iter().any(|t| t.name == name) {
                format!(
                    "no topic \"{name}\"; the exported topics are {}",
                    policy::exported().join(", ")
                )
            } else if !remote::exportable(name) {
                format!(
                    "\"{name}\" never leaves the host ({}: the robot link's and the sensor's raw \
                     traffic and the supervisor's word to the servo), so it has no rate",
                    remote::NEVER_EXPORTED.join(", ")
                )
            } else {
                continue;
            };
            return Err(cellconfig::gateway::rate_error(
                file,
                text,
                &cellconfig::gateway::rate_key(name),
                reason,
            ));
        }
        let listen = endpoints("listen", &g.listen_or_default(), true)?;
        let connect = endpoints("connect", &g.connect, false)?;
        let mut guarded = Vec::new();
        if let Ok((local, _)) = config.fri_addresses() {
            guarded.push(("fri.local", local.ip()));
        }
        if let Ok((local, _)) = config.netft_addresses() {
            guarded.push(("netft.local", local.ip()));
        }
        guarded.retain(|(_, a)| !a.is_loopback());
        Ok(GatewayPlan {
            enabled: g.enabled,
            file: file.to_string(),
            cell: cell.to_string(),
            listen,
            connect,
            interface,
            guarded,
            rates: policy::exported()
                .into_iter()
                .map(|name| (name, g.rate_of(name)))
                .collect(),
            allow_commands: g.allow_commands,
            ros: g.ros.enabled.then_some(RosPlan {
                distro: g.ros.distro,
                domain_id: g.ros.domain_id,
                robot: None,
            }),
            tls: g.tls.as_ref().map(|t| TlsPlan {
                root_ca: CellConfig::resolve(file, &t.root_ca),
                certificate: CellConfig::resolve(file, &t.certificate),
                private_key: CellConfig::resolve(file, &t.private_key),
            }),
            zenoh_config: g
                .zenoh_config
                .as_ref()
                .map(|z| CellConfig::resolve(file, z)),
            goal: GoalChecks {
                reach,
                limits: config.supervisor.goal_limits(),
                source: format!("[supervisor] of {file}"),
            },
        })
    }

    /// The plan with the robot the ROS 2 view describes, when the view is on (`source`: the
    /// robot description file; `control_in_flange`: the wrench pipeline's control frame in
    /// the flange, vec8). Off, the plan is unchanged.
    #[must_use]
    pub fn with_robot(
        mut self,
        source: &str,
        chain: &SerialChain,
        control_in_flange: [f64; 8],
    ) -> GatewayPlan {
        if let Some(ros) = &mut self.ros {
            ros.robot = Some(RosRobot {
                source: source.to_string(),
                chain: chain.clone(),
                control_in_flange,
            });
        }
        self
    }

    /// The rate limit of exported topic `name` (Hz; `None`: full or not exported).
    #[must_use]
    pub fn rate_of(&self, name: &str) -> Option<f64> {
        self.rates
            .iter()
            .find(|(n, _)| *n == name)
            .and_then(|(_, r)| *r)
    }

    /// Checks that a named interface exists on this host and carries none of the addresses
    /// the gateway must keep off (an address interface was checked at load).
    ///
    /// # Errors
    /// Why the interface may not be used.
    pub fn check_interface(&self) -> Result<(), String> {
        let Some(Interface::Name(name)) = &self.interface else {
            return Ok(());
        };
        let all = pnet_datalink::interfaces();
        let Some(iface) = all.iter().find(|i| &i.name == name) else {
            let names: Vec<&str> = all.iter().map(|i| i.name.as_str()).collect();
            return Err(format!(
                "{}: gateway.interface \"{name}\": no such interface on this host (it has {})",
                self.file,
                names.join(", ")
            ));
        };
        for (key, a) in &self.guarded {
            if iface.ips.iter().any(|n| n.ip() == *a) {
                return Err(format!(
                    "{}: gateway.interface \"{name}\" carries {key}'s address {a}: the gateway \
                     never uses the robot's or the sensor's network; give it an interface of \
                     its own",
                    self.file
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn endpoints_are_bound_to_the_interface() {
        let name = Interface::Name("eth2".into());
        let address = Interface::Address("10.10.0.5".parse().unwrap());
        let v6 = Interface::Address("fd00::5".parse().unwrap());
        assert_eq!(
            bound("tcp/0.0.0.0:7447", Some(&name), true),
            "tcp/0.0.0.0:7447#iface=eth2"
        );
        assert_eq!(
            bound("tcp/10.0.0.1:7447", Some(&name), false),
            "tcp/10.0.0.1:7447#iface=eth2"
        );
        assert_eq!(
            bound("tcp/10.10.0.5:7447", Some(&address), true),
            "tcp/10.10.0.5:7447"
        );
        assert_eq!(
            bound("tcp/10.0.0.1:7447", Some(&address), false),
            "tcp/10.0.0.1:7447#bind=10.10.0.5:0"
        );
        assert_eq!(
            bound("tcp/[fd00::1]:7447", Some(&v6), false),
            "tcp/[fd00::1]:7447#bind=[fd00::5]:0"
        );
        assert_eq!(bound("tcp/10.0.0.1:7447", None, false), "tcp/10.0.0.1:7447");
    }

    #[test]
    fn a_named_interface_that_carries_a_link_address_is_refused_when_the_gateway_starts() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
        let text = std::fs::read_to_string(path).unwrap();
        let config = CellConfig::parse(path, &text).unwrap();
        let reach = Reach {
            centre: dq::Vec3::zeros(),
            radius: 1.0,
            source: "test",
        };
        let mut plan = GatewayPlan::resolve(path, &text, &config, "lwr", reach).unwrap();
        // the simulated cell's links are on loopback: nothing to keep off
        assert!(plan.guarded.is_empty());
        plan.interface = Some(Interface::Name("lo".into()));
        assert_eq!(plan.check_interface(), Ok(()));
        // as if the robot's network were on it
        plan.guarded = vec![("fri.local", "127.0.0.1".parse().unwrap())];
        let e = plan.check_interface().unwrap_err();
        assert!(
            e.contains("\"lo\" carries fri.local's address 127.0.0.1"),
            "{e}"
        );
        plan.interface = Some(Interface::Name("no-such-if0".into()));
        let e = plan.check_interface().unwrap_err();
        assert!(e.contains("no such interface"), "{e}");
    }
}
