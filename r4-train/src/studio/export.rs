//! Export: the ratings joined with the rollouts, as `r4 train` reads them.
//!
//! `export/` in the project folder gets
//! * `ratings.npz`: the rated trajectories with their combined ratings
//!   (padded layout; `true_return` when the data has it);
//! * `ratings.csv`: the same as a step CSV (`trajectory,obs_*,act_*,rating`);
//! * `labels.csv`: `trajectory,rating` by index into the data file, for
//!   `r4 train --data <the data> --ratings labels.csv`;
//! * `raters.csv`: every rating that stands, `trajectory,rater,rating,time_ms`;
//! * `pace.csv`: each rater's pace, `rater,ratings,median_seconds,ratings_per_minute`
//!   ([`Ratings::pace`](super::ratings::Ratings::pace)).
//!
//! Rater names are written so that a spreadsheet shows them as text: one
//! that starts like a formula (`=`, `+`, `-`, `@`, tab, CR) gets a leading `'`.

use std::io::Write;

use serde_json::{Value, json};

use super::{RequestError, Studio, StudioError};
use crate::data::write_dataset_npz;

fn csv_field(s: &str) -> String {
    let s = if s.starts_with(['=', '+', '-', '@', '\t', '\r']) {
        format!("'{s}")
    } else {
        s.to_string()
    };
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Writes the export files; returns their names and counts.
pub(crate) fn write(studio: &Studio) -> Result<Value, RequestError> {
    let (combined, standing, pace) = {
        let b = studio.lock();
        let standing: Vec<(usize, String, u32, u64)> = b
            .ratings
            .standing()
            .into_iter()
            .map(|(t, r, g)| (t, r.to_string(), g.rating, g.time_ms))
            .collect();
        (b.ratings.combined_all(), standing, b.ratings.pace())
    };
    let (ds, idx) = studio.rated_subset(&combined)?;
    let data = &*studio.data();
    let dir = studio.project.export_dir();
    let fail = |p: &std::path::Path, e: std::io::Error| RequestError::Failed(StudioError::io(p, e));
    std::fs::create_dir_all(&dir).map_err(|e| fail(&dir, e))?;
    let npz = dir.join("ratings.npz");
    write_dataset_npz(&npz, &ds, &[]).map_err(|e| fail(&npz, e))?;

    let mut steps = String::from("trajectory");
    for k in 0..data.obs_dim {
        steps.push_str(&format!(",obs_{k}"));
    }
    for k in 0..data.act_dim {
        steps.push_str(&format!(",act_{k}"));
    }
    steps.push_str(",rating");
    if data.true_return.is_some() {
        steps.push_str(",true_return");
    }
    steps.push('\n');
    for (row, &i) in idx.iter().enumerate() {
        for t in data.offsets[i]..data.offsets[i + 1] {
            steps.push_str(&i.to_string());
            for v in &data.obs[t * data.obs_dim..(t + 1) * data.obs_dim] {
                steps.push_str(&format!(",{v}"));
            }
            for v in &data.act[t * data.act_dim..(t + 1) * data.act_dim] {
                steps.push_str(&format!(",{v}"));
            }
            steps.push_str(&format!(",{}", ds.ratings[row]));
            if let Some(tr) = &data.true_return {
                steps.push_str(&format!(",{}", tr[i]));
            }
            steps.push('\n');
        }
    }
    let mut labels = String::from("trajectory,rating\n");
    for &i in &idx {
        labels.push_str(&format!("{i},{}\n", combined[i].unwrap_or(0)));
    }
    let mut raters = String::from("trajectory,rater,rating,time_ms\n");
    for (t, r, g, time) in &standing {
        raters.push_str(&format!("{t},{},{g},{time}\n", csv_field(r)));
    }
    let mut paces = String::from("rater,ratings,median_seconds,ratings_per_minute\n");
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.3}"));
    for p in &pace {
        paces.push_str(&format!(
            "{},{},{},{}\n",
            csv_field(&p.rater),
            p.ratings,
            opt(p.median_seconds),
            opt(p.per_minute)
        ));
    }
    for (name, text) in [
        ("ratings.csv", &steps),
        ("labels.csv", &labels),
        ("raters.csv", &raters),
        ("pace.csv", &paces),
    ] {
        let p = dir.join(name);
        r4_infer::write_atomic(&p, |f| f.write_all(text.as_bytes())).map_err(|e| fail(&p, e))?;
    }
    Ok(json!({
        "folder": dir.display().to_string(),
        "files": ["ratings.npz", "ratings.csv", "labels.csv", "raters.csv", "pace.csv"],
        "trajectories": idx.len(),
        "ratings": standing.len(),
    }))
}

#[cfg(test)]
mod tests {
    #[test]
    fn formula_like_names_are_text() {
        assert_eq!(super::csv_field("=SUM(A1)"), "'=SUM(A1)");
        assert_eq!(super::csv_field("-1,2"), "\"'-1,2\"");
        assert_eq!(super::csv_field("ann"), "ann");
    }
}
