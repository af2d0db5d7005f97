//! `cellctl`: the client tool of a dqcell robot cell.
//!
//! Offline: `cellctl model` (a robot description at a configuration), `cellctl admittance` (an
//! admittance law on a scenario), `cellctl experiment`, `cellctl tool-identify`, `cellctl plot`
//! (a recording). Attached to a running cell (`attach/`): `list`, `echo`, `hz`, `stats`,
//! `status`, `goal`, `push`, `gains`, `record`, `bridge`.

mod admittance_cmd;
mod attach;
mod experiment_cmd;
mod fs_source;
mod model_cmd;
mod replay;
mod tool_identify_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// The client tool of a dqcell robot cell.
#[derive(Parser)]
#[command(name = "cellctl", version, about)]
struct Cli {
    /// Read the cell through its gateway over Zenoh instead of this host's shared memory: a
    /// Zenoh endpoint (tcp/HOST:7447, tls/HOST:7447) or a Zenoh configuration file. For list,
    /// echo, hz, stats, status, record, bridge and the commands (hold, goal, resume, reset,
    /// push, tare, tool).
    #[arg(long, global = true, value_name = "ENDPOINT|ZENOH_CONFIG_FILE")]
    remote: Option<String>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate a robot description at a configuration and print one JSON object.
    Model(model_cmd::ModelArgs),
    /// Run one admittance law on a free-flying body (perfect inner loop) and print one JSON
    /// object; or replay a recording through it (`--replay`).
    Admittance(admittance_cmd::AdmittanceArgs),
    /// Reproduce the thesis's results table in simulation (E1-E11, or all): CSV, PNG plots and a
    /// summary per experiment.
    Experiment(experiment_cmd::ExperimentArgs),
    /// Identify the tool on the wrist F/T sensor (mass, centre of mass, sensor bias) from static
    /// poses and print one JSON object.
    ToolIdentify(tool_identify_cmd::ToolIdentifyArgs),
    /// Attach to a running cell: its services (publishers, subscribers, rates) and the
    /// processes alive.
    List(attach::list_cmd::ListArgs),
    /// Attach to a running cell: print one topic's messages, decoded (text or JSON lines).
    Echo(attach::echo_cmd::EchoArgs),
    /// Attach to a running cell: one topic's rate, sequence gaps and intervals, once a second.
    Hz(attach::hz_cmd::HzArgs),
    /// Attach to a running cell: the loops' cycle statistics (lateness, compute time).
    Stats(attach::stats_cmd::StatsArgs),
    /// Attach to a running cell: the supervisor's state, cause and the processes alive.
    Status(attach::status_cmd::StatusArgs),
    /// Attach to a running cell: send a target pose, validated first.
    Goal(attach::goal_cmd::GoalArgs),
    /// Attach to a simulated cell: push the arm with a wrench for a while.
    Push(attach::push_cmd::PushArgs),
    /// Attach to a running cell: tare the wrench pipeline (the arm free of contact).
    Tare(attach::operator_cmd::OperatorArgs),
    /// Attach to a running cell: change the tool on the wrist sensor (mass, centre of mass).
    Tool(attach::operator_cmd::ToolArgs),
    /// Attach to a running cell: hold it until `cellctl resume`.
    Hold(attach::operator_cmd::OperatorArgs),
    /// Attach to a running cell: release an operator's hold.
    Resume(attach::operator_cmd::OperatorArgs),
    /// Attach to a running cell: clear a latched stop (it runs once no limit is crossed).
    Reset(attach::operator_cmd::OperatorArgs),
    /// Attach to a running cell: show the admittance law's gains (TOML for `[admittance.law]`)
    /// or change them while it runs (validated by the cell, acknowledged).
    Gains(attach::gains_cmd::GainsArgs),
    /// Attach to a running cell: record topics into an MCAP file (Foxglove, Python's mcap).
    Record(attach::record_cmd::RecordArgs),
    /// Plot a recording of `cellctl record` (poses, wrench, joints against time) to PNG.
    Plot(attach::plot_cmd::PlotArgs),
    /// Attach to a running cell: serve it live to Foxglove over WebSocket (poses as frame
    /// transforms, wrench, joints, errors, statistics, status).
    Bridge(attach::bridge_cmd::BridgeArgs),
}

/// A failure the user can act on, and the exit status it gets.
#[derive(Debug)]
pub enum CliError {
    /// Bad input: arguments, numbers, a description file. Exit status 2.
    Input(String),
    /// Standard output failed (other than a closed pipe). Exit status 1.
    Output(String),
    /// No process of the cell looked for is alive. Exit status 3.
    NoCell(String),
}

/// Writes one line to standard output; a reader that went away (`| head`) is not an error.
pub fn print_line(line: &str) -> Result<(), CliError> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{line}").and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => Err(CliError::Output(format!(
            "cannot write to standard output: {e}"
        ))),
    }
}

impl CliError {
    fn exit_code(&self) -> ExitCode {
        match self {
            CliError::Input(_) => ExitCode::from(2),
            CliError::Output(_) => ExitCode::from(1),
            CliError::NoCell(_) => ExitCode::from(3),
        }
    }
}

impl From<plot::PlotError> for CliError {
    fn from(e: plot::PlotError) -> Self {
        CliError::Output(e.0)
    }
}

impl std::fmt::Display for CliError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CliError::Input(m) | CliError::Output(m) | CliError::NoCell(m) => f.write_str(m),
        }
    }
}

/// The commands that do not read a running cell, and so have no remote form.
fn local_only(command: &Command) -> Option<&'static str> {
    match command {
        Command::Model(_) => Some("model"),
        Command::Admittance(_) => Some("admittance"),
        Command::Experiment(_) => Some("experiment"),
        Command::ToolIdentify(_) => Some("tool-identify"),
        Command::Plot(_) => Some("plot"),
        _ => None,
    }
}

fn run(cli: Cli) -> Result<(), CliError> {
    if let Some(remote) = cli.remote {
        if let Some(name) = local_only(&cli.command) {
            return Err(CliError::Input(format!(
                "--remote \"{remote}\": `cellctl {name}` works on local files and does not read \
                 a running cell; run it without --remote"
            )));
        }
        attach::set_remote(remote);
    }
    match cli.command {
        Command::Model(args) => model_cmd::run(&args),
        Command::Admittance(args) => admittance_cmd::run(&args),
        Command::Experiment(args) => experiment_cmd::run(&args),
        Command::ToolIdentify(args) => tool_identify_cmd::run(&args),
        Command::List(args) => attach::list_cmd::run(&args),
        Command::Echo(args) => attach::echo_cmd::run(&args),
        Command::Hz(args) => attach::hz_cmd::run(&args),
        Command::Stats(args) => attach::stats_cmd::run(&args),
        Command::Status(args) => attach::status_cmd::run(&args),
        Command::Goal(args) => attach::goal_cmd::run(&args),
        Command::Push(args) => attach::push_cmd::run(&args),
        Command::Tare(args) => {
            attach::operator_cmd::run(attach::operator_cmd::Operator::Tare, &args)
        }
        Command::Tool(args) => attach::operator_cmd::run_tool(&args),
        Command::Hold(args) => {
            attach::operator_cmd::run(attach::operator_cmd::Operator::Hold, &args)
        }
        Command::Resume(args) => {
            attach::operator_cmd::run(attach::operator_cmd::Operator::Resume, &args)
        }
        Command::Reset(args) => {
            attach::operator_cmd::run(attach::operator_cmd::Operator::Reset, &args)
        }
        Command::Gains(args) => attach::gains_cmd::run(&args),
        Command::Record(args) => attach::record_cmd::run(&args),
        Command::Plot(args) => attach::plot_cmd::run(&args),
        Command::Bridge(args) => attach::bridge_cmd::run(&args),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
