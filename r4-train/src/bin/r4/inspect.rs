//! `r4 inspect`: a model file's spec, sizes and training settings.

use std::path::Path;

use anyhow::{Context, Result};

/// `r4 inspect`.
pub fn run(path: &Path, json: bool) -> Result<()> {
    let bytes = r4_infer::read_model_file(path)?;
    let r = r4_infer::decode(&bytes).with_context(|| path.display().to_string())?;
    let s = r.spec();
    let shape = r.shape();
    let widths: Vec<String> = std::iter::once(shape.inputs())
        .chain(shape.hidden().iter().copied())
        .chain(std::iter::once(1))
        .map(|w| w.to_string())
        .collect();
    if json {
        let j = serde_json::json!({
            "file": path, "bytes": bytes.len(), "format_version": r.format_version(),
            "obs_dim": s.obs_dim, "act_dim": s.act_dim, "uses_action": s.uses_action,
            "layers": widths, "parameters_per_member": shape.param_count(), "members": s.members,
            "activation": s.activation, "output_activation": s.output_activation, "gamma": s.gamma, "num_classes": s.num_classes,
            "output_scale": s.output_scale, "output_shift": s.output_shift,
            "soft_rank": { "kind": s.soft_rank.kind, "eps": s.soft_rank.eps, "zscore": s.soft_rank.zscore },
            "train": { "steps": s.train.steps, "batch": s.train.batch, "lr": s.train.lr, "l2": s.train.l2, "seed": s.train.seed, "trajectories": s.train.trajectories },
            "loss": s.notes.loss(), "reward_stats": s.notes.reward,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
        return Ok(());
    }
    println!(
        "{}: r4 model, format version {}, {} bytes",
        path.display(),
        r.format_version(),
        bytes.len()
    );
    println!(
        "  input       {} obs{}",
        s.obs_dim,
        if s.uses_action {
            format!(" + {} act", s.act_dim)
        } else {
            " (state only)".into()
        }
    );
    println!(
        "  network     {} ({}, {} output), {} parameters per member",
        widths.join("-"),
        s.activation.name(),
        s.output_activation.name(),
        shape.param_count()
    );
    println!("  ensemble    {} member(s)", s.members);
    println!(
        "  output      scale {}, shift {}",
        s.output_scale, s.output_shift
    );
    println!(
        "  returns     gamma {}, {} rating classes",
        s.gamma, s.num_classes
    );
    println!(
        "  soft rank   {:?}, eps {}, z-scored groups: {}",
        s.soft_rank.kind, s.soft_rank.eps, s.soft_rank.zscore
    );
    println!(
        "  training    {} steps, batch {}, lr {}, l2 {}, seed {}, {} trajectories",
        s.train.steps, s.train.batch, s.train.lr, s.train.l2, s.train.seed, s.train.trajectories
    );
    println!(
        "  loss        {}",
        s.notes
            .loss()
            .unwrap_or("not recorded (a file older than format version 4)")
    );
    if let Some(st) = s.notes.reward {
        let corr = st
            .return_length_corr
            .map_or("none (equal lengths)".to_string(), |c| format!("{c:.3}"));
        println!(
            "  reward      per step on the training data: mean {:.4}, std {:.4}, {:.1}% positive; return-length correlation {corr}",
            st.mean,
            st.std,
            100.0 * st.fraction_positive
        );
    }
    Ok(())
}
