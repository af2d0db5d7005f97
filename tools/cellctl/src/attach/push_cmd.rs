//! `cellctl push`: a wrench the simulator applies to the arm for a while.

use bus::{Process, SimPush};
use clap::Args;

use super::goal_cmd::LINGER;
use super::{CellArg, attach, emit, input, parse_duration, parse_numbers, port_error};
use crate::CliError;

/// Arguments of `cellctl push`.
#[derive(Args, Debug)]
#[command(after_help = "Examples:\n  cellctl push --force 10,0,0 --for 2s\n  \
cellctl push --force 0,0,-7.26 --torque 0,0.5,0 --for 500ms\n\n\
The wrench is in the reference frame at the end-effector. A cell without a sim process (on \
hardware) refuses it.\n\n\
Exit status: 0 sent, 1 output failed, 2 refused or bad input, 3 no such cell.")]
pub struct PushArgs {
    /// Force fx,fy,fz (N).
    #[arg(long, value_name = "fx,fy,fz", allow_hyphen_values = true)]
    force: String,
    /// Torque mx,my,mz (N m).
    #[arg(
        long,
        value_name = "mx,my,mz",
        allow_hyphen_values = true,
        default_value = "0,0,0"
    )]
    torque: String,
    /// How long (2s, 500ms, 2).
    #[arg(long = "for", value_name = "DURATION")]
    for_: String,
    #[command(flatten)]
    cell: CellArg,
}

/// Runs `cellctl push`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &PushArgs) -> Result<(), CliError> {
    let f = parse_numbers("--force", &args.force, 3)?;
    let m = parse_numbers("--torque", &args.torque, 3)?;
    let duration = parse_duration("--for", &args.for_)?;
    if let Some(remote) = super::remote_endpoint() {
        // whether the cell has a simulator is the gateway's to check
        let push = SimPush {
            wrench: [f[0], f[1], f[2], m[0], m[1], m[2]],
            duration_s: duration.as_secs_f64(),
            ..SimPush::default()
        };
        return super::remote::send(remote, &args.cell.cell, push, "push");
    }
    let (cell, processes) = attach(&args.cell.cell)?;
    if !processes.iter().any(|n| n.process == Some(Process::Sim)) {
        return Err(input(cellconfig::commands::push_needs_sim(cell.name())));
    }
    let mut push = SimPush {
        wrench: [f[0], f[1], f[2], m[0], m[1], m[2]],
        duration_s: duration.as_secs_f64(),
        ..SimPush::default()
    };
    let mut publisher = cell.publisher::<SimPush>().map_err(port_error)?;
    publisher
        .publish_stamped(&mut push, true)
        .map_err(port_error)?;
    std::thread::sleep(LINGER);
    emit(&format!(
        "push sent to cell \"{}\": f = ({}, {}, {}) N, m = ({}, {}, {}) N m for {} s",
        cell.name(),
        f[0],
        f[1],
        f[2],
        m[0],
        m[1],
        m[2],
        push.duration_s
    ))?;
    Ok(())
}
