//! `r4 certify`: the feasible-set certificate for linear rewards.

use std::path::PathBuf;

use anyhow::{Context, Result};

use clap::Args;
use r4_train::certify::{FeatureConfig, ReportOptions, report};

use crate::common::{InputArgs, load_model};

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct CertifyArgs {
    /// Rated trajectories (.npz or .csv).
    #[arg(
        long = "data",
        value_name = "DATA",
        required_unless_present = "data_pos"
    )]
    data_flag: Option<PathBuf>,
    /// The same, as a positional argument (kept for older scripts).
    #[arg(value_name = "DATA_FILE", conflicts_with = "data_flag", hide = true)]
    data_pos: Option<PathBuf>,
    /// Features from the state only (φ = s instead of [s, a]).
    #[arg(long)]
    state_only: bool,
    /// Append a constant feature (its return is Σγ^t; matters when lengths differ).
    #[arg(long)]
    constant: bool,
    /// Discount γ of the returns Φ = Σ γ^t φ.
    #[arg(long, default_value_t = 1.0)]
    gamma: f64,
    /// A linear model file (trained with --linear) to check for membership.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Skip the soft certificate when infeasible.
    #[arg(long)]
    no_soft: bool,
    /// Fixed margin of the soft certificate (units of the class-mean score gap).
    #[arg(long, default_value_t = 1e-3)]
    soft_margin: f64,
    /// Margins below this fraction of max |Φ − mean Φ| count as zero.
    #[arg(long, default_value_t = 1e-6)]
    tolerance: f64,
    /// Conflicts and flagged ratings listed in the text output.
    #[arg(long, default_value_t = 20)]
    show: usize,
    #[command(flatten)]
    input: InputArgs,
    #[arg(skip)]
    data: PathBuf,
}

/// The verdict, for the exit status: 0 feasible, 1 infeasible (2: errors).
pub enum Verdict {
    /// A linear reward respects every rating.
    Feasible,
    /// No linear reward does.
    Infeasible,
}

/// `r4 certify`.
pub fn run(mut a: CertifyArgs) -> Result<Verdict> {
    a.data = a.data_flag.take().or(a.data_pos.take()).unwrap_or_default();
    let data = a.input.load(&a.data)?;
    let opts = ReportOptions {
        features: FeatureConfig {
            state_only: a.state_only,
            constant: a.constant,
            gamma: a.gamma,
        },
        tolerance: a.tolerance,
        soft: !a.no_soft,
        soft_margin: a.soft_margin,
    };
    let owned = a.model.as_deref().map(load_model).transpose()?;
    let model = owned.as_ref().map(|m| m.model());
    let rep = report(&data, &opts, model.as_ref()).with_context(|| match &a.model {
        Some(p) => format!("{} with {}", a.data.display(), p.display()),
        None => a.data.display().to_string(),
    })?;
    if a.json {
        let mut j = rep.json();
        j["data"] = serde_json::json!(a.data);
        if a.model.is_some() {
            j["membership"]["model"] = serde_json::json!(a.model);
        }
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(verdict(rep.cert.feasible));
    }
    let (f, cert, soft_result) = (&rep.features, &rep.cert, &rep.soft);
    let member = rep
        .membership
        .as_ref()
        .zip(a.model.as_ref())
        .map(|((w, m), p)| (p, w, m));

    println!(
        "{}: {} trajectories, {} features ({}), gamma {}, classes {:?}",
        a.data.display(),
        f.n,
        f.d,
        names_summary(&f.names),
        a.gamma,
        cert.classes
    );
    if cert.feasible {
        println!("FEASIBLE: a linear reward over these features respects every rating.");
        println!(
            "  margin {:.6e} (with ‖w‖∞ ≤ 1), smallest gap {:.6e}, re-checked in f64 on every trajectory",
            cert.margin, cert.smallest_gap
        );
        let th: Vec<String> = cert.thresholds.iter().map(|t| format!("{t:.6e}")).collect();
        println!("  thresholds  {}", th.join(", "));
        println!(
            "  w           {}",
            weights_summary(&f.names, &cert.w, a.show)
        );
    } else {
        println!(
            "INFEASIBLE: no linear reward over these features respects every rating (the dual bounds the margin by {:.3e}).",
            cert.margin_bound
        );
        println!(
            "  {} trajectories in the dual's support (ratings that contradict each other); largest weight first:",
            cert.conflicts.len()
        );
        println!("    trajectory  class  weight");
        for c in cert.conflicts.iter().take(a.show) {
            println!("    {:>10}  {:>5}  {:.4}", c.trajectory, c.class, c.weight);
        }
        if cert.conflicts.len() > a.show {
            println!(
                "    ... {} more (--show, --json)",
                cert.conflicts.len() - a.show
            );
        }
        if cert.stats.working_rows < cert.stats.total_rows {
            println!(
                "  (found within a working set of {} of {} rows: a proof of infeasibility, not every conflict)",
                cert.stats.working_rows, cert.stats.total_rows
            );
        }
    }
    match soft_result {
        None => {}
        Some(Err(e)) => println!("soft certificate: not available: {e}"),
        Some(Ok(s)) => {
            println!(
                "soft certificate: change these {} rating(s) and the rest is {}:",
                s.flagged.len(),
                if s.rest_feasible {
                    format!("consistent (margin {:.3e})", s.rest_margin)
                } else {
                    "still inconsistent (repair rounds exhausted)".to_string()
                }
            );
            println!("    trajectory  class  suggested  return under w");
            for g in s.flagged.iter().take(a.show) {
                println!(
                    "    {:>10}  {:>5}  {:>9}  {:.4e}",
                    g.trajectory, g.class, g.suggested_class, g.score
                );
            }
            if s.flagged.len() > a.show {
                println!("    ... {} more (--show, --json)", s.flagged.len() - a.show);
            }
        }
    }
    if let Some((p, _, m)) = &member {
        println!(
            "model {}: {} inside the feasible set; {} of {} cross-class pairs misordered, normalised margin {:.6e}{}",
            p.display(),
            if m.inside { "IS" } else { "is NOT" },
            m.violating_pairs,
            m.total_pairs,
            m.normalized_margin,
            m.ratio_to_optimum
                .map(|r| format!(", {:.3} of the optimum", r))
                .unwrap_or_default()
        );
    }
    println!(
        "solver: clarabel, {} round(s), {} of {} rows, {} iterations, {:.3} s, status {}",
        cert.stats.rounds,
        cert.stats.working_rows,
        cert.stats.total_rows,
        cert.stats.iterations,
        cert.stats.seconds,
        cert.stats.status
    );
    Ok(verdict(cert.feasible))
}

fn verdict(feasible: bool) -> Verdict {
    if feasible {
        Verdict::Feasible
    } else {
        Verdict::Infeasible
    }
}

fn names_summary(names: &[String]) -> String {
    match names {
        [] => String::new(),
        [one] => one.clone(),
        [first, .., last] => format!("{first}..{last}"),
    }
}

fn weights_summary(names: &[String], w: &[f64], show: usize) -> String {
    let mut parts: Vec<String> = names
        .iter()
        .zip(w)
        .take(show)
        .map(|(n, v)| format!("{n} {v:+.4}"))
        .collect();
    if w.len() > show {
        parts.push(format!("... {} more (--json)", w.len() - show));
    }
    parts.join(", ")
}
