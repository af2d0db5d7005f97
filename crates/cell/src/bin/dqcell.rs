//! `dqcell`: the robot-cell control daemon. One binary, one subcommand per process of the cell,
//! plus `up` (the whole cell as child processes) and `demo` (the cell against the simulator
//! through a scripted interaction).
//!
//! Exit status: 0 done, 1 a runtime failure (a process ended, shared memory unavailable; and
//! `gateway --check-enabled` of a cell whose gateway is off), 2 bad input (arguments,
//! configuration).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Args, Parser, Subcommand};

use cell::plan::{Overrides, Plan};

/// The dqcell robot-cell control daemon.
#[derive(Parser)]
#[command(name = "dqcell", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Role,
}

#[derive(Args, Clone)]
struct Common {
    /// The cell's configuration.
    #[arg(long, default_value = "config/cell.toml", value_name = "FILE")]
    config: String,
    /// Run in lockstep with the simulator (overrides `cell.lockstep`).
    #[arg(long)]
    lockstep: bool,
    /// The cell's name (overrides `cell.name`): topics live under dqcell/<name>/.
    #[arg(long, value_name = "NAME")]
    cell: Option<String>,
    /// Against the simulator over shared memory, whatever `cell.link`, `cell.sensor` and
    /// `cell.simulated` say (hardware-in-the-loop swap): the configuration's [sim] table is
    /// used. `--lockstep` implies it.
    #[arg(long)]
    sim: bool,
    /// The log filter, RUST_LOG-style directives (e.g. "debug", "warn,cell=debug"): wins over
    /// the RUST_LOG environment variable, which wins over `cell.log`; else "info". `up`, `demo`
    /// and `soak` pass it on to every process.
    #[arg(long, value_name = "FILTER")]
    log: Option<String>,
}

#[derive(Subcommand)]
enum Role {
    /// The hard real-time servo: the inner loop and the robot link.
    Servo(Common),
    /// The soft real-time admittance: wrench pipeline and admittance law.
    Admittance(Common),
    /// The supervisor: heartbeats, freshness, finiteness; holds the cell when one fails.
    Supervisor(Common),
    /// The simulated LWR4+ and its wrist F/T sensor.
    Sim(Common),
    /// The Zenoh gateway: the cell's view for other machines (`[gateway]`; docs/operations.md,
    /// The gateway). Needs `[gateway] enabled = true`.
    ///
    /// Example: dqcell gateway --config /etc/dqcell/cell.toml
    Gateway {
        #[command(flatten)]
        common: Common,
        /// Only say whether `[gateway] enabled` is true (exit 0) or false (exit 1) and stop
        /// (systemd's ExecCondition: a cell without a gateway skips its unit); a refused
        /// configuration exits 2.
        #[arg(long)]
        check_enabled: bool,
    },
    /// The whole cell as child processes; a status line a second; Ctrl-C stops it in order.
    ///
    /// Example: dqcell up --sim --config config/cell.toml
    Up(Common),
    /// The cell against the simulator through a scripted interaction (a 10 N push, a 0.74 kg
    /// object, a goal change), then a summary and a plot.
    ///
    /// Example: dqcell demo --out out/demo
    Demo {
        #[command(flatten)]
        common: Common,
        /// Where to write demo.csv and demo.png.
        #[arg(long, default_value = "out/demo", value_name = "DIR")]
        out: String,
    },
    /// The cell against the simulator for a long run with random pushes (a soak test, not
    /// for CI): a progress line every 10 s, then the servo's overruns and worst lateness and
    /// each process's resident memory at the start and at the end.
    ///
    /// Example: dqcell soak --for 3600 --max-force 15
    Soak {
        #[command(flatten)]
        common: Common,
        /// How long (s).
        #[arg(long = "for", default_value_t = 3600.0, value_name = "SECONDS")]
        seconds: f64,
        /// The largest push (N).
        #[arg(long, default_value_t = 15.0, value_name = "N")]
        max_force: f64,
    },
}

enum Failure {
    Input(String),
    Runtime(String),
    /// `dqcell gateway --check-enabled` of a configuration whose gateway is off.
    Disabled,
}

/// The plan of the configuration, the command line's overrides applied before it is
/// validated.
fn load(common: &Common) -> Result<Plan, Failure> {
    let overrides = Overrides {
        lockstep: common.lockstep,
        sim: common.sim,
        cell: common.cell.clone(),
    };
    Plan::load(&common.config, &overrides).map_err(|e| Failure::Input(e.to_string()))
}

fn passthrough(common: &Common) -> Vec<String> {
    let mut v = Vec::new();
    if common.lockstep {
        v.push("--lockstep".to_string());
    }
    if common.sim || common.lockstep {
        v.push("--sim".to_string());
    }
    if let Some(name) = &common.cell {
        v.push("--cell".to_string());
        v.push(name.clone());
    }
    if let Some(filter) = &common.log {
        v.push("--log".to_string());
        v.push(filter.clone());
    }
    v
}

/// The configuration, then the process's logs from `--log`, `RUST_LOG` or `cell.log`.
fn start(common: &Common) -> Result<Plan, Failure> {
    let plan = load(common)?;
    cell::logging::init(common.log.as_deref(), plan.log.as_deref())
        .map_err(|e| Failure::Input(e.to_string()))?;
    Ok(plan)
}

fn runtime(e: impl std::fmt::Display) -> Failure {
    Failure::Runtime(e.to_string())
}

fn stop_flag() -> Result<Arc<AtomicBool>, Failure> {
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    ctrlc::set_handler(move || s.store(true, Ordering::Relaxed))
        .map_err(|e| Failure::Runtime(format!("cannot install the Ctrl-C handler: {e}")))?;
    Ok(stop)
}

fn write_demo(out: &str, summary: &cell::launcher::DemoSummary) -> Result<(), Failure> {
    use std::fmt::Write as _;
    let dir = std::path::Path::new(out);
    std::fs::create_dir_all(dir).map_err(|e| Failure::Runtime(format!("{out}: {e}")))?;
    let mut csv = String::from("t,x,y,z,x_c,y_c,z_c,x_d,y_d,z_d\n");
    for s in &summary.samples {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{},{},{},{}",
            s.t, s.x[0], s.x[1], s.x[2], s.x_c[0], s.x_c[1], s.x_c[2], s.x_d[0], s.x_d[1], s.x_d[2]
        );
    }
    let csv_path = dir.join("demo.csv");
    std::fs::write(&csv_path, csv)
        .map_err(|e| Failure::Runtime(format!("{}: {e}", csv_path.display())))?;
    // everything relative to the desired pose at the start, in millimetres
    let Some(first) = summary.samples.first() else {
        return Err(Failure::Runtime("the demo recorded nothing".into()));
    };
    let o = first.x_d;
    let pick = |f: &dyn Fn(&cell::launcher::DemoSample) -> f64| -> Vec<(f64, f64)> {
        summary.samples.iter().map(|s| (s.t, 1e3 * f(s))).collect()
    };
    let series = [
        ("x_d (desired), x", pick(&|s| s.x_d[0] - o[0])),
        ("x_c (compliant), x", pick(&|s| s.x_c[0] - o[0])),
        ("x (robot), x", pick(&|s| s.x[0] - o[0])),
        ("x_d (desired), y", pick(&|s| s.x_d[1] - o[1])),
        ("x_c (compliant), y", pick(&|s| s.x_c[1] - o[1])),
        ("x_c (compliant), z", pick(&|s| s.x_c[2] - o[2])),
        ("x (robot), z", pick(&|s| s.x[2] - o[2])),
    ];
    let s: Vec<plot::Series> = series
        .iter()
        .map(|(l, p)| plot::Series {
            label: l,
            points: p.clone(),
        })
        .collect();
    let png = dir.join("demo.png");
    plot::line_plot(
        &png,
        "dqcell demo: push 10 N along x, 0.74 kg object, goal 5 cm along y",
        "time (s)",
        "position from the start of x_d (mm)",
        &s,
        false,
    )
    .map_err(|e| Failure::Runtime(e.0))
}

fn run(cli: Cli) -> Result<(), Failure> {
    match cli.command {
        Role::Servo(c) => {
            let config = start(&c)?;
            let stop = stop_flag()?;
            cell::process::run_servo(&config, &stop).map_err(runtime)
        }
        Role::Admittance(c) => {
            let config = start(&c)?;
            let stop = stop_flag()?;
            cell::process::run_admittance(&config, &stop).map_err(runtime)
        }
        Role::Supervisor(c) => {
            let config = start(&c)?;
            let stop = stop_flag()?;
            cell::process::run_supervisor(&config, &stop).map_err(runtime)
        }
        Role::Sim(c) => {
            let config = start(&c)?;
            let Some(sim) = &config.sim else {
                return Err(Failure::Input(format!(
                    "sim: {} has cell.simulated = false: the real robot is this cell's robot",
                    c.config
                )));
            };
            let stop = stop_flag()?;
            cell::process::run_sim(&config, sim, &stop).map_err(runtime)
        }
        Role::Gateway {
            common,
            check_enabled,
        } => {
            let config = load(&common)?;
            if check_enabled {
                println!(
                    "gateway: [gateway] enabled = {} in {}",
                    config.gateway.enabled, common.config
                );
                return if config.gateway.enabled {
                    Ok(())
                } else {
                    Err(Failure::Disabled)
                };
            }
            if !config.gateway.enabled {
                return Err(Failure::Input(format!(
                    "gateway: {} has [gateway] enabled = false: set it to true to run the gateway",
                    common.config
                )));
            }
            cell::logging::init(common.log.as_deref(), config.log.as_deref())
                .map_err(|e| Failure::Input(e.to_string()))?;
            let stop = stop_flag()?;
            cell::process::run_gateway(&config, &stop).map_err(|e| match e {
                // the interface named is not usable here: the configuration's fault
                cell::process::ProcessError::Gateway(gateway::GatewayError::Interface(m)) => {
                    Failure::Input(m)
                }
                e => runtime(e),
            })
        }
        Role::Up(c) => {
            let config = start(&c)?;
            let stop = stop_flag()?;
            cell::launcher::up(&config, &passthrough(&c), &stop).map_err(runtime)
        }
        Role::Soak {
            common,
            seconds,
            max_force,
        } => {
            let config = start(&common)?;
            if !config.simulated() {
                return Err(Failure::Input(format!(
                    "soak: {} is for the real robot; the soak pushes the simulated arm",
                    common.config
                )));
            }
            if !(seconds.is_finite() && seconds > 0.0 && seconds <= 7.0 * 86400.0) {
                return Err(Failure::Input(format!(
                    "--for {seconds}: a duration in (0, 604800] s"
                )));
            }
            if !(max_force.is_finite() && max_force > 0.0 && max_force <= 100.0) {
                return Err(Failure::Input(format!(
                    "--max-force {max_force}: a force in (0, 100] N"
                )));
            }
            let stop = stop_flag()?;
            let s = cell::launcher::soak(
                &config,
                &passthrough(&common),
                &stop,
                std::time::Duration::from_secs_f64(seconds),
                max_force,
            )
            .map_err(runtime)?;
            println!("dqcell soak: summary");
            println!(
                "  {:.0} s, {} pushes, the supervisor not running for {:.1} s",
                s.seconds, s.pushes, s.not_running_s
            );
            println!(
                "  servo: {} cycles, {} overruns; lateness p50 {:.0} us, p99 {:.0} us, max {:.0} us",
                s.cycles, s.overruns, s.lateness_us[0], s.lateness_us[1], s.lateness_us[2]
            );
            println!(
                "  tracking |x - x_c|: at most {:.2} mm",
                s.tracking_error * 1e3
            );
            for (role, start, end) in &s.memory_kb {
                println!(
                    "  {role:<11} resident memory {start} kB at the start, {end} kB at the end"
                );
            }
            Ok(())
        }
        Role::Demo { common, out } => {
            let config = start(&common)?;
            if !config.simulated() {
                return Err(Failure::Input(format!(
                    "demo: {} is for the real robot (cell.simulated = false); the demo pushes the \
                     simulated arm: give a simulated configuration, or --sim",
                    common.config
                )));
            }
            // the plan validated the wrench file: a bad one stopped the demo before anything
            // started
            let w = &config.admittance.wrench_config;
            // the deadband takes threshold + edge / 2 off a force well above it
            let offset = w.deadband.force + 0.5 * w.deadband.force_edge;
            let stop = stop_flag()?;
            let t = std::time::Instant::now();
            let s = cell::launcher::demo(&config, &passthrough(&common), &stop, offset)
                .map_err(runtime)?;
            write_demo(&out, &s)?;
            println!("dqcell demo: summary");
            println!(
                "  push {} N along x:     peak deflection of x_c {:.1} mm (the stiffness predicts {:.1} mm at rest; {:.0} %)",
                cell::launcher::PUSH_N,
                s.peak_deflection.0 * 1e3,
                s.peak_deflection.1 * 1e3,
                100.0 * s.peak_deflection.0 / s.peak_deflection.1
            );
            println!(
                "  {} kg object:          deflection of x_c {:.1} mm downwards (predicted {:.1} mm)",
                cell::launcher::OBJECT_KG,
                s.object_deflection.0 * 1e3,
                s.object_deflection.1 * 1e3
            );
            println!(
                "  return to x_d:          {:.2} mm, {:.3} deg",
                s.return_error.0 * 1e3,
                s.return_error.1.to_degrees()
            );
            println!(
                "  tracking |x - x_c|:     at most {:.2} mm",
                s.tracking_error * 1e3
            );
            println!(
                "  servo lateness:         p50 {:.0} us, p99 {:.0} us, max {:.0} us",
                s.lateness_us[0], s.lateness_us[1], s.lateness_us[2]
            );
            println!(
                "  written: {out}/demo.csv, {out}/demo.png ({:.1} s)",
                t.elapsed().as_secs_f64()
            );
            Ok(())
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // iceoryx2's own notices (no config file: its defaults are what the cell wants) only from
    // errors up, unless IOX2_LOG_LEVEL asks for more
    bus::iceoryx2::prelude::set_log_level_from_env_or(bus::iceoryx2::prelude::LogLevel::Error);
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Input(m)) => {
            cell::logging::report_failure(&m);
            ExitCode::from(2)
        }
        Err(Failure::Runtime(m)) => {
            cell::logging::report_failure(&m);
            ExitCode::from(1)
        }
        Err(Failure::Disabled) => ExitCode::from(1),
    }
}
