//! `cellctl gains`: the running admittance law's gains, shown (`--show`, as the TOML of
//! `[admittance.law]`) or changed on a running cell (any subset of that table's keys; the rest
//! stay as running).
//!
//! A change is sent on `admittance/gains` with a request sequence of this process's own, and
//! answered by the admittance on `admittance/gains_in_force`: applied (the law keeps its state,
//! so x_c does not jump), or refused with its cause and words, the running gains kept (not
//! positive definite, not for the running law, a non-finite energy, outside the supervisor's
//! `[supervisor.gain_bounds]`). `gains` waits for the answer to its own request.
//!
//! Exit status: 0 shown or applied, 1 output failed, 2 bad input or refused, 3 no such cell or
//! no admittance answering.

use std::time::{Duration, Instant};

use bus::{AdmittanceGains, AdmittanceGainsInForce};
use clap::Args;
use control::admittance::{AdmittanceKind, AdmittanceLaw};
use serde::Serialize;

use super::{CellArg, POLL, attach, emit, input, parse_duration, parse_numbers, port_error};
use crate::CliError;

/// Arguments of `cellctl gains`.
#[derive(Args, Debug, Clone)]
#[command(after_help = "Examples:\n  cellctl gains --show\n  \
cellctl gains --stiffness-translation 400,400,400\n  \
cellctl gains --damping 10,10,10,200,200,200 --inertia 2,2,2,2,2,2\n\n\
Vectors are diagonals, rotation first, as in [admittance.law] of config/cell.toml; the keys not \
given stay as running. --stiffness is ACLogOnly's (6); --stiffness-rotation and \
--stiffness-translation are ACLog's and ACIm's (3 each): a set for another law than the running \
one is refused.\n\n\
Exit status: 0 shown or applied, 1 output failed, 2 bad input or refused (the running gains are \
kept), 3 no such cell or no admittance answered.")]
pub struct GainsArgs {
    #[command(flatten)]
    pub gains: GainFlags,
    /// Print the running gains as the TOML of `[admittance.law]` (the default without a
    /// change).
    #[arg(long)]
    pub show: bool,
    /// How long to wait for the admittance's answer.
    #[arg(long, value_name = "DURATION", default_value = "3s")]
    pub timeout: String,
    #[command(flatten)]
    pub cell: CellArg,
}

/// The keys of `[admittance.law]` as options (`cellctl gains`, `cellctl admittance --replay`):
/// any subset.
#[derive(Args, Debug, Clone, Default)]
pub struct GainFlags {
    /// `M_d`'s diagonal (6 numbers, rotation first).
    #[arg(long, value_name = "V6", allow_hyphen_values = true)]
    pub inertia: Option<String>,
    /// `B_d`'s diagonal (6).
    #[arg(long, value_name = "V6", allow_hyphen_values = true)]
    pub damping: Option<String>,
    /// `K_phi`'s diagonal (3; ACLog, ACIm).
    #[arg(long, value_name = "V3", allow_hyphen_values = true)]
    pub stiffness_rotation: Option<String>,
    /// `K_p`'s diagonal (3; ACLog, ACIm).
    #[arg(long, value_name = "V3", allow_hyphen_values = true)]
    pub stiffness_translation: Option<String>,
    /// `K_d`'s diagonal (6; ACLogOnly).
    #[arg(long, value_name = "V6", allow_hyphen_values = true)]
    pub stiffness: Option<String>,
}

/// The changes a command line asks for, parsed (every vector of its size, finite).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GainChanges {
    /// `--inertia`.
    pub inertia: Option<[f64; 6]>,
    /// `--damping`.
    pub damping: Option<[f64; 6]>,
    /// `--stiffness-rotation`.
    pub stiffness_rotation: Option<[f64; 3]>,
    /// `--stiffness-translation`.
    pub stiffness_translation: Option<[f64; 3]>,
    /// `--stiffness`.
    pub stiffness: Option<[f64; 6]>,
}

fn vector<const N: usize>(flag: &str, v: Option<&String>) -> Result<Option<[f64; N]>, CliError> {
    let Some(text) = v else {
        return Ok(None);
    };
    let numbers = parse_numbers(flag, text, N)?;
    let mut out = [0.0; N];
    out.copy_from_slice(&numbers);
    Ok(Some(out))
}

impl GainChanges {
    /// The changes of `args`.
    ///
    /// # Errors
    /// A vector of the wrong size or not finite, naming its flag.
    pub fn parse(args: &GainFlags) -> Result<GainChanges, CliError> {
        Ok(GainChanges {
            inertia: vector("--inertia", args.inertia.as_ref())?,
            damping: vector("--damping", args.damping.as_ref())?,
            stiffness_rotation: vector("--stiffness-rotation", args.stiffness_rotation.as_ref())?,
            stiffness_translation: vector(
                "--stiffness-translation",
                args.stiffness_translation.as_ref(),
            )?,
            stiffness: vector("--stiffness", args.stiffness.as_ref())?,
        })
    }

    /// True iff nothing is to change.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        *self == GainChanges::default()
    }

    /// The request for a running law `running`: its gains with these changes. `--stiffness`
    /// makes it an ACLogOnly set and `--stiffness-rotation`/`--stiffness-translation` an ACLog
    /// (or ACIm) one, whatever runs: the admittance refuses a set for another law, and says so.
    #[must_use]
    pub fn request(&self, running: &AdmittanceGainsInForce) -> AdmittanceGains {
        let mut law = running.law;
        let mut stiffness = running.stiffness;
        if let Some(k) = self.stiffness {
            law = AdmittanceGains::ACLOG_ONLY;
            stiffness = k;
        }
        let wants_split = self.stiffness_rotation.is_some() || self.stiffness_translation.is_some();
        if wants_split && law == AdmittanceGains::ACLOG_ONLY {
            law = AdmittanceGains::ACLOG;
        }
        if let Some(r) = self.stiffness_rotation {
            stiffness[..3].copy_from_slice(&r);
        }
        if let Some(t) = self.stiffness_translation {
            stiffness[3..].copy_from_slice(&t);
        }
        AdmittanceGains {
            law,
            inertia: self.inertia.unwrap_or(running.inertia),
            damping: self.damping.unwrap_or(running.damping),
            stiffness,
            ..AdmittanceGains::default()
        }
    }
}

impl GainChanges {
    /// `law` with these changes (offline: `--stiffness` makes it ACLogOnly, the split
    /// stiffnesses ACLog unless it is ACIm), validated.
    ///
    /// # Errors
    /// The changed law does not validate (not positive definite), naming the key.
    pub fn apply(&self, law: &AdmittanceLaw) -> Result<AdmittanceLaw, CliError> {
        let in_force = in_force_of(law);
        let r = self.request(&in_force);
        let changed = law_of(&AdmittanceGainsInForce {
            law: r.law,
            inertia: r.inertia,
            damping: r.damping,
            stiffness: r.stiffness,
            ..in_force
        })
        .unwrap_or_else(|| law.clone());
        control::admittance::AdmittanceController::new(&changed)
            .map_err(|e| input(format!("the replay's gains: {e}")))?;
        Ok(changed)
    }
}

/// A law's gains as the bus carries them (the other fields zero).
#[must_use]
pub fn in_force_of(law: &AdmittanceLaw) -> AdmittanceGainsInForce {
    let (inertia, damping, stiffness) = law.diagonals();
    let kind = match law.kind() {
        AdmittanceKind::AcLog => AdmittanceGains::ACLOG,
        AdmittanceKind::AcLogOnly => AdmittanceGains::ACLOG_ONLY,
        AdmittanceKind::AcIm => AdmittanceGains::ACIM,
    };
    AdmittanceGainsInForce {
        law: kind,
        inertia,
        damping,
        stiffness,
        ..AdmittanceGainsInForce::default()
    }
}

/// The law of the gains in force (`None` for a law number this version does not know).
#[must_use]
pub fn law_of(g: &AdmittanceGainsInForce) -> Option<AdmittanceLaw> {
    let rot = [g.stiffness[0], g.stiffness[1], g.stiffness[2]];
    let trans = [g.stiffness[3], g.stiffness[4], g.stiffness[5]];
    Some(match g.law {
        AdmittanceGains::ACLOG => AdmittanceLaw::Aclog {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        AdmittanceGains::ACLOG_ONLY => AdmittanceLaw::AclogOnly {
            inertia: g.inertia,
            damping: g.damping,
            stiffness: g.stiffness,
        },
        AdmittanceGains::ACIM => AdmittanceLaw::Acim {
            inertia: g.inertia,
            damping: g.damping,
            stiffness_rotation: rot,
            stiffness_translation: trans,
        },
        _ => return None,
    })
}

/// `law` as the `[admittance.law]` table of `config/cell.toml`.
///
/// # Errors
/// The law could not be written as TOML (not finite).
pub fn law_toml(law: &AdmittanceLaw) -> Result<String, CliError> {
    #[derive(Serialize)]
    struct Admittance<'a> {
        law: &'a AdmittanceLaw,
    }
    #[derive(Serialize)]
    struct Doc<'a> {
        admittance: Admittance<'a>,
    }
    toml::to_string(&Doc {
        admittance: Admittance { law },
    })
    .map_err(|e| CliError::Output(format!("cannot write the gains as TOML: {e}")))
}

/// A request sequence of this process's own: its process id above, a counter below, so that
/// two clients' requests never share one (the stamp tells apart the same client's runs).
fn request_sequence() -> u64 {
    (u64::from(std::process::id()) << 32) | 1
}

/// Waits up to `timeout` for a gains-in-force message for which `wanted` holds.
fn wait_for(
    sub: &mut bus::Subscriber<AdmittanceGainsInForce>,
    timeout: Duration,
    mut wanted: impl FnMut(&AdmittanceGainsInForce) -> bool,
) -> Result<Option<AdmittanceGainsInForce>, CliError> {
    let until = Instant::now() + timeout;
    loop {
        let mut found = None;
        sub.for_each(|g| {
            if g.header.is_valid() && found.is_none() && wanted(g) {
                found = Some(*g);
            }
        })
        .map_err(port_error)?;
        if found.is_some() {
            return Ok(found);
        }
        if Instant::now() >= until || super::stopped() {
            return Ok(None);
        }
        std::thread::sleep(POLL);
    }
}

/// Runs `cellctl gains`.
///
/// # Errors
/// [`CliError`]: bad input or a refused set (2), no cell or no admittance answering (3).
pub fn run(args: &GainsArgs) -> Result<(), CliError> {
    let changes = GainChanges::parse(&args.gains)?;
    let timeout = parse_duration("--timeout", &args.timeout)?;
    if args.show && !changes.is_empty() {
        return Err(input(
            "--show prints the running gains; give it alone, or the gains to change without it",
        ));
    }
    let (cell, _) = attach(&args.cell.cell)?;
    let name = cell.name().to_string();
    let mut sub = cell
        .subscriber::<AdmittanceGainsInForce>()
        .map_err(port_error)?;
    let silent = || {
        CliError::NoCell(format!(
            "no admittance of cell \"{name}\" answered within {} s (is its admittance process \
             running? `cellctl status --cell {name}`)",
            timeout.as_secs_f64()
        ))
    };
    // the gains in force: the topic's last value, said again once a second
    let running = wait_for(&mut sub, timeout, |_| true)?.ok_or_else(silent)?;
    let Some(running_law) = law_of(&running) else {
        return Err(CliError::Output(format!(
            "the admittance runs law number {}, which this cellctl does not know",
            running.law
        )));
    };
    if changes.is_empty() {
        let text = law_toml(&running_law)?;
        for line in text.lines() {
            if !emit(line)? {
                break;
            }
        }
        return Ok(());
    }
    let mut request = changes.request(&running);
    let sequence = request_sequence();
    request.header = bus::Header::new(sequence, bus::monotonic_ns(), true);
    let stamp = request.header.timestamp_ns;
    let mut publisher = cell.publisher::<AdmittanceGains>().map_err(port_error)?;
    publisher.publish(&request).map_err(port_error)?;
    let answer = wait_for(&mut sub, timeout, |g| {
        g.request_sequence == sequence && g.request_stamp_ns == stamp
    })?
    .ok_or_else(silent)?;
    match answer.outcome {
        AdmittanceGainsInForce::APPLIED => {
            emit(&format!(
                "gains applied on cell \"{name}\" from servo cycle {} (stored energy {:.4} J -> \
                 {:.4} J); in force:",
                answer.cycle, answer.energy_before, answer.energy_after
            ))?;
            let law = law_of(&answer).unwrap_or(running_law);
            for line in law_toml(&law)?.lines() {
                if !emit(line)? {
                    break;
                }
            }
            Ok(())
        }
        _ => Err(input(format!(
            "gain set refused by the admittance of cell \"{name}\": {} ({}); the running gains \
             are kept",
            bus::cause::gain_refusal_text(answer.cause),
            answer.text()
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn in_force() -> AdmittanceGainsInForce {
        AdmittanceGainsInForce {
            law: AdmittanceGains::ACLOG,
            inertia: [1.5; 6],
            damping: [10.0, 10.0, 10.0, 150.0, 150.0, 150.0],
            stiffness: [10.0, 10.0, 10.0, 200.0, 200.0, 200.0],
            ..AdmittanceGainsInForce::default()
        }
    }

    #[test]
    fn show_prints_toml_that_pastes_into_the_cells_configuration() {
        let g = in_force();
        let law = law_of(&g).unwrap();
        let text = law_toml(&law).unwrap();
        assert!(text.starts_with("[admittance.law]\n"), "{text}");
        // pasted over the shipped file's [admittance.law], the configuration reads it back
        let shipped = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/cell.toml"),
        )
        .unwrap();
        let start = shipped.find("[admittance.law]").unwrap();
        let end = start + shipped[start..].find("\n\n").unwrap();
        let stiffer = AdmittanceLaw::Aclog {
            inertia: [2.0; 6],
            damping: [12.5, 10.0, 10.0, 150.0, 150.0, 300.0],
            stiffness_rotation: [10.0, 10.0, 10.0],
            stiffness_translation: [400.0, 400.0, 400.25],
        };
        for l in [law, stiffer] {
            let pasted = format!(
                "{}{}{}",
                &shipped[..start],
                law_toml(&l).unwrap().trim_end(),
                &shipped[end..]
            );
            let cfg = cellconfig::CellConfig::parse_as_written("cell.toml", &pasted).unwrap();
            assert_eq!(cfg.admittance.law, l);
            // and it validates as a whole (within the default gain bounds)
            cellconfig::CellConfig::parse("cell.toml", &pasted).unwrap();
        }
    }

    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        gains: GainsArgs,
    }

    /// `cellctl gains ARGS...` as the command line parses them.
    fn args(line: &[&str]) -> GainsArgs {
        use clap::Parser as _;
        let mut v = vec!["gains"];
        v.extend_from_slice(line);
        Cli::try_parse_from(v).unwrap().gains
    }

    #[test]
    fn a_change_keeps_what_is_not_given() {
        let a = args(&["--stiffness-translation", "400, 400,400", "--cell", "x"]);
        assert_eq!(a.cell.cell, "x");
        let c = GainChanges::parse(&a.gains).unwrap();
        let r = c.request(&in_force());
        assert_eq!(r.law, AdmittanceGains::ACLOG);
        assert_eq!(r.inertia, [1.5; 6]);
        assert_eq!(r.stiffness, [10.0, 10.0, 10.0, 400.0, 400.0, 400.0]);
        // ACLogOnly's --stiffness on an ACLog cell: an ACLogOnly set (which the cell refuses)
        let r = GainChanges::parse(&args(&["--stiffness", "1,2,3,4,5,6"]).gains)
            .unwrap()
            .request(&in_force());
        assert_eq!(r.law, AdmittanceGains::ACLOG_ONLY);
        assert_eq!(r.stiffness, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let show = args(&["--show"]);
        assert!(show.show && GainChanges::parse(&show.gains).unwrap().is_empty());
    }

    #[test]
    fn bad_vectors_name_their_flag() {
        for (line, flag) in [
            (["--damping", "1,2,3"], "--damping"),
            (["--stiffness-rotation", "1,nan,3"], "--stiffness-rotation"),
            (["--inertia", "1,2,3,4,5,x"], "--inertia"),
        ] {
            let e = GainChanges::parse(&args(&line).gains).unwrap_err();
            assert!(
                matches!(&e, CliError::Input(m) if m.starts_with(flag)),
                "{e}"
            );
        }
    }
}
