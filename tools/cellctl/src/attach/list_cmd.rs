//! `cellctl list`: the cell's services, their publishers and subscribers, their rates, and
//! the processes alive; with `--remote`, every cell on the Zenoh network (`remote::list`).

use std::time::Instant;

use bus::iceoryx2::prelude::{PortFactory, ServiceName};
use bus::{Cell, Topic};
use clap::Args;

use super::{DEFAULT_CELL, POLL, attach, emit, parse_duration, port_error};
use crate::CliError;

/// Arguments of `cellctl list`.
#[derive(Args, Debug)]
#[command(
    after_help = "Examples:\n  cellctl list --cell lwr --rate-window 2s\n  \
cellctl --remote tcp/192.168.10.2:7447 list        # every cell on that Zenoh network\n\n\
Exit status: 0 ok, 1 output failed, 2 bad input, 3 no such cell."
)]
pub struct ListArgs {
    /// The cell to attach to: its name (`[cell] name` of its configuration); lwr by default,
    /// or with --remote every cell on the network.
    #[arg(long, value_name = "NAME")]
    cell: Option<String>,
    /// How long the rates are measured (subscribing to every topic): 1s, 500ms, 2.
    #[arg(long, value_name = "DURATION", default_value = "1s")]
    rate_window: String,
}

/// The publishers and subscribers of an existing service.
#[derive(Debug, Clone, Copy)]
struct Ports {
    publishers: usize,
    subscribers: usize,
}

/// Opens (never creates) the service of `T` and counts its ports; `None` when it does not
/// exist.
fn ports<T: Topic>(cell: &Cell) -> Result<Option<Ports>, CliError> {
    let service = cell.service_name::<T>();
    let name = ServiceName::new(&service)
        .map_err(|e| CliError::Output(format!("{service}: invalid service name: {e}")))?;
    match cell.node().service_builder(&name).publish_subscribe::<T>().open() {
        Ok(factory) => {
            let d = factory.dynamic_config();
            Ok(Some(Ports {
                publishers: d.number_of_publishers(),
                subscribers: d.number_of_subscribers(),
            }))
        }
        Err(bus::iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError::DoesNotExist) => {
            Ok(None)
        }
        Err(e) => Err(CliError::Output(format!("{service}: {e}"))),
    }
}

type Counter = Box<dyn FnMut() -> Result<usize, CliError>>;

fn counter<T: Topic>(cell: &Cell) -> Result<Counter, CliError> {
    let mut sub = cell.subscriber::<T>().map_err(port_error)?;
    Ok(Box::new(move || sub.for_each(|_| {}).map_err(port_error)))
}

struct Row {
    info: &'static bus::TopicInfo,
    ports: Option<Ports>,
    counter: Option<Counter>,
    received: usize,
}

/// Runs `cellctl list`.
///
/// # Errors
/// [`CliError`].
pub fn run(args: &ListArgs) -> Result<(), CliError> {
    let window = parse_duration("--rate-window", &args.rate_window)?;
    super::install_stop_handler();
    if let Some(remote) = super::remote_endpoint() {
        return super::remote::list(remote, args.cell.as_deref(), window);
    }
    let (cell, processes) = attach(args.cell.as_deref().unwrap_or(DEFAULT_CELL))?;
    let mut rows = Vec::new();
    for info in &bus::TOPICS {
        let ports = crate::with_topic!(info.name, T => ports::<T>(&cell)?, _ => None);
        rows.push(Row {
            info,
            ports,
            counter: None,
            received: 0,
        });
    }
    // the counts are taken before our own subscribers join; the rates after
    for row in &mut rows {
        if row.ports.is_some() {
            row.counter =
                crate::with_topic!(row.info.name, T => Some(counter::<T>(&cell)?), _ => None);
        }
    }
    // what the subscribers received on connecting (history) is not part of the rate
    for row in &mut rows {
        if let Some(c) = &mut row.counter {
            c()?;
        }
    }
    let start = Instant::now();
    while start.elapsed() < window && !super::stopped() {
        let mut any = false;
        for row in &mut rows {
            if let Some(c) = &mut row.counter {
                let n = c()?;
                row.received += n;
                any |= n > 0;
            }
        }
        if !any {
            std::thread::sleep(POLL);
        }
    }
    let seconds = start.elapsed().as_secs_f64().max(1e-9);
    let mut lines = vec![
        format!(
            "cell \"{}\": services dqcell/{}/<topic>, rates over {:.1} s",
            cell.name(),
            cell.name(),
            seconds
        ),
        format!(
            "{:<20} {:<34} {:>4} {:>4} {:>11}",
            "TOPIC", "TYPE", "PUB", "SUB", "RATE"
        ),
    ];
    for row in &rows {
        let (pubs, subs, rate) = match row.ports {
            Some(p) => (
                p.publishers.to_string(),
                p.subscribers.to_string(),
                format!("{:.1} Hz", row.received as f64 / seconds),
            ),
            None => ("-".into(), "-".into(), "absent".into()),
        };
        lines.push(format!(
            "{:<20} {:<34} {:>4} {:>4} {:>11}",
            row.info.name, row.info.type_name, pubs, subs, rate
        ));
    }
    let alive: Vec<String> = processes
        .iter()
        .map(|n| {
            let name = n
                .process
                .map_or_else(|| n.name.clone(), |p| p.name().to_string());
            format!("{name} (pid {})", n.pid)
        })
        .collect();
    lines.push(format!(
        "processes alive: {} ({})",
        alive.join(", "),
        processes.len()
    ));
    let clients = cell
        .alive_nodes()
        .map(|n| {
            n.iter()
                .filter(|n| n.process == Some(bus::Process::Client))
                .count()
        })
        .unwrap_or(1);
    lines.push(format!(
        "clients attached: {} (this one included); PUB and SUB counted before this one \
         subscribed",
        clients
    ));
    for l in lines {
        if !emit(&l)? {
            break;
        }
    }
    Ok(())
}
