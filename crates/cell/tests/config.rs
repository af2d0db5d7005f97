//! `config/cell.toml`: the shipped file loads; bad files are refused with the file, the line
//! and the reason.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic, missing_docs)]

use cell::config::CellConfig;

fn shipped() -> (String, String) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml").to_string();
    let text = std::fs::read_to_string(&path).unwrap();
    (path, text)
}

#[test]
fn the_shipped_configuration_loads_and_its_paths_resolve() {
    let (path, _) = shipped();
    let c = CellConfig::load(&path).unwrap();
    assert_eq!(c.cell.name, "lwr");
    assert_eq!(c.servo.rate_hz, 1000.0);
    assert_eq!(c.admittance.rate_hz, 500.0);
    let robot = CellConfig::resolve(&path, &c.cell.robot);
    assert!(std::path::Path::new(&robot).exists(), "{robot}");
    let wrench = CellConfig::resolve(&path, &c.admittance.wrench);
    assert!(std::path::Path::new(&wrench).exists(), "{wrench}");
}

fn refused(edit: impl Fn(&str) -> String) -> cell::config::ConfigError {
    let (path, text) = shipped();
    CellConfig::parse(&path, &edit(&text)).unwrap_err()
}

fn line_of(text: &str, needle: &str) -> usize {
    text.lines().position(|l| l.starts_with(needle)).unwrap() + 1
}

#[test]
fn an_unknown_key_is_refused_at_its_line() {
    let (_, text) = shipped();
    let e = refused(|t| t.replace("hold_deceleration = 2.0", "hold_deceleraton = 2.0"));
    assert_eq!(e.line, line_of(&text, "hold_deceleration"), "{e}");
    assert!(e.reason.contains("hold_deceleraton"), "{e}");
    assert!(e.to_string().contains("cell.toml:"), "{e}");
}

#[test]
fn a_value_out_of_range_names_the_key_its_line_and_the_range() {
    let (_, text) = shipped();
    let e = refused(|t| t.replacen("rate_hz = 500.0", "rate_hz = 0.0", 1));
    assert_eq!(e.line, line_of(&text, "rate_hz = 500.0"), "{e}");
    assert!(
        e.reason.contains("admittance.rate_hz") && e.reason.contains("[10, 10000]"),
        "{e}"
    );
    let e = refused(|t| t.replace("filter_alpha = 1.0", "filter_alpha = 1.5"));
    assert!(e.reason.contains("servo.filter_alpha"), "{e}");
    let e = refused(|t| t.replace("name = \"lwr\"", "name = \"Left Arm\""));
    assert!(e.reason.contains("cell.name"), "{e}");
    assert_eq!(e.line, line_of(&text, "name = \"lwr\""));
}

#[test]
fn the_admittance_trigger_is_the_sensor_by_default_and_a_wrong_one_is_refused_at_its_line() {
    use cell::config::AdmittanceTrigger;
    let (path, text) = shipped();
    let c = CellConfig::parse(&path, &text).unwrap();
    assert_eq!(c.admittance.trigger, AdmittanceTrigger::Sensor);
    let c = CellConfig::parse(&path, &text.replace("trigger = \"sensor\"\n", "")).unwrap();
    assert_eq!(
        c.admittance.trigger,
        AdmittanceTrigger::Sensor,
        "the default"
    );
    let c = CellConfig::parse(
        &path,
        &text.replace("trigger = \"sensor\"", "trigger = \"timer\""),
    )
    .unwrap();
    assert_eq!(c.admittance.trigger, AdmittanceTrigger::Timer);
    let e = refused(|t| t.replace("trigger = \"sensor\"", "trigger = \"clock\""));
    assert_eq!(e.line, line_of(&text, "trigger = \"sensor\""), "{e}");
    assert!(
        e.reason.contains("clock") && e.reason.contains("sensor") && e.reason.contains("timer"),
        "{e}"
    );
}

#[test]
fn the_sensor_trigger_runs_the_admittance_on_whole_sensor_periods() {
    use cell::plan::{Overrides, Plan};
    use cell::trigger::Trigger;
    let (path, text) = shipped();
    // the shipped cell: a 1 kHz Net F/T and a 500 Hz admittance, every second sample
    let p = Plan::from_text(&path, &text, &Overrides::default()).unwrap();
    assert_eq!(p.admittance.trigger, Trigger::Sensor { every: 2 });
    assert_eq!(p.servo.admittance_trigger, p.admittance.trigger);
    assert_eq!(p.admittance.period_ns, 2_000_000);
    // 300 Hz asked of a 1 kHz sensor: every fourth sample, 250 Hz (never faster than asked)
    let p = Plan::from_text(
        &path,
        &text.replacen("rate_hz = 500.0", "rate_hz = 300.0", 1),
        &Overrides::default(),
    )
    .unwrap();
    assert_eq!(p.admittance.trigger, Trigger::Sensor { every: 4 });
    assert_eq!(p.admittance.period_ns, 4_000_000);
    // the timer: its own rate, as before
    let p = Plan::from_text(
        &path,
        &text
            .replacen("rate_hz = 500.0", "rate_hz = 300.0", 1)
            .replace("trigger = \"sensor\"", "trigger = \"timer\""),
        &Overrides::default(),
    )
    .unwrap();
    assert_eq!(p.admittance.trigger, Trigger::Timer);
    assert_eq!(p.admittance.period_ns, 3_333_333);
    // the simulator's topic (--sim): one sample per servo cycle
    let sim = Overrides {
        sim: true,
        ..Overrides::default()
    };
    let p = Plan::from_text(&path, &text, &sim).unwrap();
    assert_eq!(p.admittance.trigger, Trigger::Sensor { every: 2 });
}

#[test]
fn a_log_filter_that_does_not_parse_is_refused_at_its_line() {
    let (path, text) = shipped();
    let e = refused(|t| t.replace("log = \"info\"", "log = \"cell=loud\""));
    assert_eq!(e.line, line_of(&text, "log = \"info\""), "{e}");
    assert!(
        e.reason.contains("cell.log") && e.reason.contains("\"cell=loud\""),
        "{e}"
    );
    let c = CellConfig::parse(
        &path,
        &text.replace("log = \"info\"", "log = \"warn,cell=debug\""),
    )
    .unwrap();
    assert_eq!(c.cell.log.as_deref(), Some("warn,cell=debug"));
    let c = CellConfig::parse(&path, &text.replace("log = \"info\"\n", "")).unwrap();
    assert_eq!(c.cell.log, None);
}

#[test]
fn a_wrong_type_and_a_missing_table_are_refused() {
    let e = refused(|t| t.replace("rate_hz = 1000.0", "rate_hz = \"fast\""));
    assert!(e.line > 0, "{e}");
    let e = refused(|t| t.split("[sim]").next().unwrap().to_string());
    assert!(
        e.reason.contains("[sim]") && e.reason.contains("cell.simulated"),
        "{e}"
    );
    let e = refused(|t| t.replace("priority = 80", "priority = 120"));
    assert!(e.reason.contains("servo.rt"), "{e}");
}

#[test]
fn the_links_are_checked_against_each_other_and_their_addresses() {
    use cell::config::{Link, SensorLink};
    let (path, text) = shipped();
    // the shipped cell: the simulator behind FRI and RDT on loopback
    let c = CellConfig::load(&path).unwrap();
    assert_eq!(
        (c.cell.link, c.cell.sensor, c.cell.simulated),
        (Link::Fri, SensorLink::Netft, true)
    );
    let (local, cabinet) = c.fri_addresses().unwrap();
    assert!(local.ip().is_loopback() && cabinet.port() != 0);
    // "sim" is the shared-memory link's earlier name
    let c = CellConfig::parse(&path, &text.replace("link = \"fri\"", "link = \"sim\"")).unwrap();
    assert_eq!(c.cell.link, Link::Shm);
    // a [fri] table is needed for "fri", a [netft] one for "netft"
    let cut = |t: &str, table: &str| {
        let start = t.find(&format!("\n{table}")).unwrap() + 1;
        let end = t[start + 1..]
            .find("\n[")
            .map_or(t.len(), |off| start + off + 2);
        format!("{}{}", &t[..start], &t[end..])
    };
    let e = refused(|t| cut(t, "[fri]"));
    assert!(
        e.reason.contains("cell.link") && e.reason.contains("[fri]"),
        "{e}"
    );
    let e = refused(|t| cut(t, "[netft]"));
    assert!(
        e.reason.contains("cell.sensor") && e.reason.contains("[netft]"),
        "{e}"
    );
    // one interface, not all of them; the peer's port must be given
    let e = refused(|t| t.replace("local = \"127.0.0.1:49938\"", "local = \"0.0.0.0:49938\""));
    assert!(
        e.reason.contains("fri.local") && e.reason.contains("0.0.0.0"),
        "{e}"
    );
    assert_eq!(e.line, line_of(&text, "local = \"127.0.0.1:49938\""), "{e}");
    let e = refused(|t| t.replace("cabinet = \"127.0.0.1:49939\"", "cabinet = \"127.0.0.1:0\""));
    assert!(
        e.reason.contains("fri.cabinet") && e.reason.contains("port"),
        "{e}"
    );
    let e = refused(|t| t.replace("sensor = \"127.0.0.1:49152\"", "sensor = \"box:49152\""));
    assert!(e.reason.contains("netft.sensor"), "{e}");
    let e = refused(|t| t.replace("counts_per_force = 1000000.0", "counts_per_force = 0.0"));
    assert!(e.reason.contains("netft.counts_per_force"), "{e}");
    // over FRI the servo runs at the cabinet's cycle
    let e = refused(|t| t.replace("rate_hz = 1000.0", "rate_hz = 800.0"));
    assert!(
        e.reason.contains("servo.rate_hz") && e.reason.contains("FRI"),
        "{e}"
    );
    // lockstep steps the simulator through the bus
    let e = refused(|t| t.replace("lockstep = false", "lockstep = true"));
    assert!(e.reason.contains("cell.lockstep"), "{e}");
    // the real robot is not reached over shared memory
    let e = refused(|t| {
        t.replace("simulated = true", "simulated = false")
            .replace("link = \"fri\"", "link = \"shm\"")
    });
    assert!(e.reason.contains("cell.link"), "{e}");
    let e = refused(|t| {
        t.replace("simulated = true", "simulated = false")
            .replace("sensor = \"netft\"", "sensor = \"shm\"")
    });
    assert!(e.reason.contains("cell.sensor"), "{e}");
    // the real robot's configuration needs no [sim]
    let c = CellConfig::parse(
        &path,
        &cut(
            &text.replace("simulated = true", "simulated = false"),
            "[sim]",
        ),
    )
    .unwrap();
    assert!(!c.cell.simulated && c.sim.is_none());
    let e = refused(|t| t.replace("link = \"fri\"", "link = \"ethercat\""));
    assert!(e.reason.contains("ethercat"), "{e}");
}

#[test]
fn the_shipped_hardware_configuration_is_the_same_cell_on_the_real_robot() {
    use cell::config::{Link, SensorLink};
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/cell-lwr4plus.toml"
    );
    let hw = CellConfig::load(path).unwrap();
    let (sim_path, _) = shipped();
    let sim = CellConfig::load(&sim_path).unwrap();
    assert!(!hw.cell.simulated && hw.sim.is_none());
    assert_eq!(
        (hw.cell.link, hw.cell.sensor),
        (Link::Fri, SensorLink::Netft)
    );
    let (local, cabinet) = hw.fri_addresses().unwrap();
    assert!(!local.ip().is_loopback() && !cabinet.ip().is_loopback());
    // everything but the links, the simulator and the sensor's wrench file is the same cell
    assert_eq!(hw.servo, sim.servo);
    assert_eq!(hw.admittance.law, sim.admittance.law);
    assert_eq!(hw.supervisor, sim.supervisor);
    let wrench = CellConfig::resolve(path, &hw.admittance.wrench);
    assert!(std::path::Path::new(&wrench).exists(), "{wrench}");
}

#[test]
fn cell_latency_refuses_bad_input_with_exit_2_before_starting_a_cell() {
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/cell.toml");
    for (args, says) in [
        (vec!["--samples", "many"], "--samples many"),
        (vec!["--samples", "0"], "--samples 0"),
        (vec!["--bogus"], "--bogus"),
        (vec!["--config"], "--config: a value is missing"),
        (
            vec!["--config", "/nonexistent/cell.toml"],
            "/nonexistent/cell.toml",
        ),
        (
            vec!["--config", config, "--log", "servo=loud"],
            "servo=loud",
        ),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_cell_latency"))
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
    }
}

#[test]
fn the_gain_bounds_are_checked_at_load_and_the_configured_law_within_them() {
    let (path, _) = shipped();
    let c = CellConfig::load(&path).unwrap();
    // the shipped file writes the defaults out
    assert_eq!(
        c.supervisor.gain_bounds,
        control::admittance::GainBounds::default()
    );
    let e = refused(|t| t.replace("damping = [0.1, 10000.0]", "damping = [100.0, 10.0]"));
    assert!(
        e.reason.contains("supervisor.gain_bounds.damping") && e.reason.contains("min < max"),
        "{e}"
    );
    let e = refused(|t| t.replace("gain_change_energy_j = 1.0", "gain_change_energy_j = -1.0"));
    assert!(e.reason.contains("supervisor.gain_change_energy_j"), "{e}");
    assert_eq!(c.supervisor.gain_change_energy_j, 1.0);
    // the configured law itself outside them: named by its key and entry
    let e = refused(|t| {
        t.replace(
            "stiffness_translation = [200.0, 200.0, 200.0]",
            "stiffness_translation = [200.0, 200.0, 50000.0]",
        )
    });
    assert!(
        e.reason.contains("admittance.law.stiffness_translation")
            && e.reason
                .contains("stiffness_translation[2] = 50000 is outside [0.1, 20000]"),
        "{e}"
    );
}

#[test]
fn the_gateway_is_off_by_default_on_loopback_with_the_state_at_100_hz() {
    use cell::config::gateway::{GatewaySection, RosDistro};
    let (path, text) = shipped();
    let c = CellConfig::parse(&path, &text).unwrap();
    let g = &c.gateway;
    assert!(!g.enabled && !g.allow_commands && !g.ros.enabled);
    assert_eq!(g.ros.distro, RosDistro::Jazzy);
    assert_eq!(g.listen_or_default(), vec!["tcp/127.0.0.1:7447"]);
    assert_eq!(g.rate_of("state"), Some(100.0));
    assert_eq!(g.rate_of("servo/status"), None, "the full rate");
    // without the table at all: the same defaults
    let bare = CellConfig::parse(&path, &text[..text.find("\n[gateway]").unwrap()]).unwrap();
    assert_eq!(bare.gateway, GatewaySection::default());
    assert_eq!(bare.gateway.rate_of("state"), Some(100.0));
    // the plan: every exported topic with its rate, the never-exported ones absent
    let p = cell::plan::Plan::from_text(&path, &text, &cell::plan::Overrides::default()).unwrap();
    assert!(!p.gateway.enabled);
    assert_eq!(p.gateway.rate_of("state"), Some(100.0));
    for t in bus::TOPICS {
        assert_eq!(
            p.gateway.rates.iter().any(|(n, _)| *n == t.name),
            !bus::NEVER_EXPORTED.contains(&t.name),
            "{}",
            t.name
        );
    }
    assert_eq!(p.gateway.goal.source, format!("[supervisor] of {path}"));
    // rates as numbers, 0 and "full"
    let c = CellConfig::parse(
        &path,
        &text.replace(
            "state = 100\n",
            "state = 250.0\n\"servo/status\" = 0\nwrench = \"full\"\nreference = 50\n",
        ),
    )
    .unwrap();
    assert_eq!(c.gateway.rate_of("state"), Some(250.0));
    assert_eq!(c.gateway.rate_of("servo/status"), None);
    assert_eq!(c.gateway.rate_of("wrench"), None);
    assert_eq!(c.gateway.rate_of("reference"), Some(50.0));
}

#[test]
fn a_bad_gateway_key_is_refused_at_its_line() {
    let (_, text) = shipped();
    // an unknown key
    let e = refused(|t| t.replace("allow_commands = false", "allow_comands = false"));
    assert_eq!(e.line, line_of(&text, "allow_commands = false"), "{e}");
    assert!(e.reason.contains("allow_comands"), "{e}");
    // a rate for a topic that never leaves the host, for no topic (the plan knows the topics),
    // out of range, a word
    let (path, _) = shipped();
    let planned = |edit: &str| {
        cell::plan::Plan::from_text(
            &path,
            &text.replace("state = 100\n", edit),
            &cell::plan::Overrides::default(),
        )
        .unwrap_err()
        .to_string()
    };
    let e = planned("\"robot/command\" = 10\n");
    assert!(
        e.contains("gateway.rates.\"robot/command\"") && e.contains("never leaves the host"),
        "{e}"
    );
    assert!(
        e.contains(&format!("cell.toml:{}:", line_of(&text, "state = 100"))),
        "{e}"
    );
    let e = planned("\"ft/raw\" = \"full\"\n");
    assert!(e.contains("never leaves the host"), "{e}");
    let e = planned("stat = 100\n");
    assert!(
        e.contains("gateway.rates.stat") && e.contains("no topic"),
        "{e}"
    );
    let e = refused(|t| t.replace("state = 100\n", "state = -1\n"));
    assert!(e.reason.contains("[0, 10000]"), "{e}");
    let e = refused(|t| t.replace("state = 100\n", "state = \"fast\"\n"));
    assert!(
        e.reason.contains("\"fast\"") && e.reason.contains("full"),
        "{e}"
    );
    // listening on every interface without naming one, a protocol that is not tcp or tls
    let e = refused(|t| {
        t.replace(
            "# listen = [\"tcp/127.0.0.1:7447\"]",
            "listen = [\"tcp/0.0.0.0:7447\"]",
        )
    });
    assert!(
        e.reason.contains("gateway.listen") && e.reason.contains("every interface"),
        "{e}"
    );
    assert_eq!(e.line, line_of(&text, "# listen = "), "{e}");
    let e = refused(|t| t.replace("connect = []", "connect = [\"udp/10.0.0.1:7447\"]"));
    assert!(
        e.reason.contains("gateway.connect") && e.reason.contains("udp"),
        "{e}"
    );
    // an endpoint off the interface
    let e = refused(|t| {
        t.replace("# interface = \"10.10.0.5\"", "interface = \"10.10.0.5\"")
            .replace(
                "# listen = [\"tcp/127.0.0.1:7447\"]",
                "listen = [\"tcp/10.10.0.6:7447\"]",
            )
    });
    assert!(e.reason.contains("not on gateway.interface"), "{e}");
    // the ROS view's distribution and domain
    let e = refused(|t| t.replace("distro = \"jazzy\"", "distro = \"iron\""));
    assert!(
        e.reason.contains("iron") && e.reason.contains("jazzy") && e.reason.contains("humble"),
        "{e}"
    );
    assert_eq!(e.line, line_of(&text, "distro = \"jazzy\""), "{e}");
    let e = refused(|t| t.replace("domain_id = 0", "domain_id = 300"));
    assert!(e.reason.contains("gateway.ros.domain_id"), "{e}");
    // a tls/ endpoint of a running gateway needs its certificates, and they must exist
    let tls = |t: &str| {
        t.replace(
            "enabled = false\n# The one network",
            "enabled = true\n# The one network",
        )
        .replace(
            "# listen = [\"tcp/127.0.0.1:7447\"]",
            "listen = [\"tls/127.0.0.1:7447\"]",
        )
    };
    let e = refused(|t| tls(t));
    assert!(e.reason.contains("[gateway.tls]"), "{e}");
    let e = refused(|t| {
        tls(t)
            .replace("# [gateway.tls]", "[gateway.tls]")
            .replace("# root_ca", "root_ca")
            .replace("# certificate", "certificate")
            .replace("# private_key", "private_key")
    });
    assert!(
        e.reason.contains("gateway.tls.root_ca") && e.reason.contains("no such file"),
        "{e}"
    );
    // the Zenoh file of a running gateway must exist
    let e = refused(|t| {
        t.replace(
            "enabled = false\n# The one network",
            "enabled = true\n# The one network",
        )
        .replace("# zenoh_config = ", "zenoh_config = ")
    });
    assert!(e.reason.contains("gateway.zenoh_config"), "{e}");
}

#[test]
fn the_gateway_never_uses_the_robots_or_the_sensors_network() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/cell-lwr4plus.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    assert!(!CellConfig::load(path).unwrap().gateway.enabled);
    for (address, key) in [
        ("192.168.0.100", "fri.local"),
        ("192.168.1.100", "netft.local"),
    ] {
        let e = CellConfig::parse(
            path,
            &text.replace(
                "# interface = \"10.10.0.5\"",
                &format!("interface = \"{address}\""),
            ),
        )
        .unwrap_err();
        assert!(
            e.reason.contains("gateway.interface") && e.reason.contains(key),
            "{e}"
        );
        assert_eq!(e.line, line_of(&text, "# interface"), "{e}");
        let e = CellConfig::parse(
            path,
            &text.replace(
                "# listen = [\"tls/10.10.0.5:7447\"]",
                &format!("listen = [\"tcp/{address}:7447\"]"),
            ),
        )
        .unwrap_err();
        assert!(
            e.reason.contains("gateway.listen") && e.reason.contains(key),
            "{e}"
        );
    }
    // an address of its own: listened on, connections bound to it
    let text = text
        .replace("# interface = \"10.10.0.5\"", "interface = \"10.10.0.5\"")
        .replace("connect = []", "connect = [\"tcp/10.10.0.1:7447\"]");
    let p = cell::plan::Plan::from_text(path, &text, &cell::plan::Overrides::default()).unwrap();
    assert_eq!(p.gateway.listen, vec!["tcp/10.10.0.5:7447"]);
    assert_eq!(
        p.gateway.connect,
        vec!["tcp/10.10.0.1:7447#bind=10.10.0.5:0"]
    );
    assert_eq!(
        p.gateway
            .guarded
            .iter()
            .map(|(k, _)| *k)
            .collect::<Vec<_>>(),
        vec!["fri.local", "netft.local"]
    );
    // an interface's name: every endpoint bound to it, on every address of it
    let text = text.replace("interface = \"10.10.0.5\"", "interface = \"eth7\"");
    let p = cell::plan::Plan::from_text(path, &text, &cell::plan::Overrides::default()).unwrap();
    assert_eq!(p.gateway.listen, vec!["tcp/0.0.0.0:7447#iface=eth7"]);
    assert_eq!(p.gateway.connect, vec!["tcp/10.10.0.1:7447#iface=eth7"]);
    let e = p.gateway.check_interface().unwrap_err();
    assert!(e.contains("eth7") && e.contains("no such interface"), "{e}");
}
