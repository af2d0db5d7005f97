//! `cellctl tare`, `tool`, `hold`, `resume`, `reset`: an operator's commands, validated here and
//! sent on the cell's `operator` topic (the admittance takes the tare and the tool change, the
//! supervisor the hold, the resume and the reset; each validates again and refuses what it
//! cannot do, saying so in its log).

use bus::{OperatorCommand, Process};
use clap::Args;

use super::goal_cmd::LINGER;
use super::{CellArg, attach, emit, input, parse_numbers, port_error};
use crate::CliError;

/// Arguments of `cellctl tare`, `hold`, `resume` and `reset`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl tare\n  cellctl hold --cell left\n  cellctl resume\n  \
cellctl reset\n\n\
tare: the wrench pipeline averages the sensor at rest (accounting for the tool's weight at each \
pose) and blends the new bias in; keep the arm free of contact meanwhile.\n\
hold: the cell holds until `cellctl resume`.\n\
reset: clears a latched stop (docs/safety.md); the cell runs again once no limit is crossed.\n\n\
Exit status: 0 sent, 1 output failed, 2 bad input or no such receiver, 3 no such cell."
)]
pub struct OperatorArgs {
    #[command(flatten)]
    cell: CellArg,
}

/// Arguments of `cellctl tool`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl tool --mass 0.74 --com 0,0,0.06\n  \
cellctl tool --mass 0 --com 0,0,0\n\n\
A tool change: its weight (mass, centre of mass in the sensor frame) is blended in, so the \
wrench does not jump. Use `cellctl tool-identify` to measure a tool.\n\n\
Exit status: 0 sent, 1 output failed, 2 bad input, 3 no such cell."
)]
pub struct ToolArgs {
    /// The tool's mass (kg), 0 to 20.
    #[arg(long, value_name = "KG")]
    mass: f64,
    /// Its centre of mass x,y,z in the sensor frame (m), each within 0.5 m.
    #[arg(long, value_name = "x,y,z", allow_hyphen_values = true)]
    com: String,
    #[command(flatten)]
    cell: CellArg,
}

use cellconfig::commands::MAX_TOOL_MASS;

/// Which command, and who must be alive to take it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Operator {
    /// `cellctl tare`.
    Tare,
    /// `cellctl hold`.
    Hold,
    /// `cellctl resume`.
    Resume,
    /// `cellctl reset`.
    Reset,
}

impl Operator {
    fn command(self) -> u32 {
        match self {
            Operator::Tare => OperatorCommand::TARE,
            Operator::Hold => OperatorCommand::HOLD,
            Operator::Resume => OperatorCommand::RESUME,
            Operator::Reset => OperatorCommand::RESET,
        }
    }

    fn receiver(self) -> Process {
        match self {
            Operator::Tare => Process::Admittance,
            _ => Process::Supervisor,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Operator::Tare => "tare",
            Operator::Hold => "hold",
            Operator::Resume => "resume",
            Operator::Reset => "reset",
        }
    }
}

fn send(
    cell_arg: &CellArg,
    receiver: Process,
    mut c: OperatorCommand,
    what: &str,
) -> Result<(), CliError> {
    if let Some(remote) = super::remote_endpoint() {
        // who must be alive to take it is the gateway's to check
        return super::remote::send(remote, &cell_arg.cell, c, what);
    }
    let (cell, processes) = attach(&cell_arg.cell)?;
    if !processes.iter().any(|n| n.process == Some(receiver)) {
        return Err(input(cellconfig::commands::receiver_missing(
            what,
            cell.name(),
            receiver.name(),
        )));
    }
    let mut publisher = cell.publisher::<OperatorCommand>().map_err(port_error)?;
    publisher
        .publish_stamped(&mut c, true)
        .map_err(port_error)?;
    std::thread::sleep(LINGER);
    emit(&format!("{what} sent to cell \"{}\"", cell.name()))?;
    Ok(())
}

/// Runs `cellctl tare`, `hold`, `resume` or `reset`.
///
/// # Errors
/// [`CliError`].
pub fn run(which: Operator, args: &OperatorArgs) -> Result<(), CliError> {
    let c = OperatorCommand {
        command: which.command(),
        ..OperatorCommand::default()
    };
    send(&args.cell, which.receiver(), c, which.name())
}

/// The tool's values, validated: `[mass, x, y, z]`.
///
/// # Errors
/// [`CliError::Input`] naming the value.
pub fn tool_values(mass: f64, com: &str) -> Result<[f64; 4], CliError> {
    if !(mass.is_finite() && (0.0..=MAX_TOOL_MASS).contains(&mass)) {
        return Err(input(format!(
            "--mass {mass}: a mass in [0, {MAX_TOOL_MASS}] kg"
        )));
    }
    let c = parse_numbers("--com", com, 3)?;
    cellconfig::commands::check_tool(mass, &c, com).map_err(input)
}

/// Runs `cellctl tool`.
///
/// # Errors
/// [`CliError`].
pub fn run_tool(args: &ToolArgs) -> Result<(), CliError> {
    let v = tool_values(args.mass, &args.com)?;
    let mut c = OperatorCommand {
        command: OperatorCommand::TOOL,
        ..OperatorCommand::default()
    };
    c.values[..4].copy_from_slice(&v);
    send(
        &args.cell,
        Process::Admittance,
        c,
        &cellconfig::commands::tool_change(&v),
    )
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn tool_values_are_validated_before_anything_is_sent() {
        assert_eq!(
            tool_values(0.74, "0,0,0.06").unwrap(),
            [0.74, 0.0, 0.0, 0.06]
        );
        for (m, com) in [
            (-1.0, "0,0,0"),
            (f64::NAN, "0,0,0"),
            (25.0, "0,0,0"),
            (1.0, "0,0,0.9"),
            (1.0, "0,0"),
            (1.0, "a,b,c"),
        ] {
            let e = tool_values(m, com).unwrap_err();
            let text = e.to_string();
            assert!(text.contains("--mass") || text.contains("--com"), "{text}");
        }
    }
}
