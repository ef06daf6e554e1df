//! Reading `.csv` files (see [the data module](super)).

use std::collections::HashMap;
use std::path::Path;

use super::{DataError, Dataset, RawTrajectory};

/// Loads a `.csv` file (see [the module docs](self)).
pub fn load_csv(path: &Path) -> Result<Dataset, DataError> {
    let mut rdr = ::csv::ReaderBuilder::new()
        .trim(::csv::Trim::All)
        .from_path(path)
        .map_err(|e| DataError::new(path, format!("cannot open: {e}")))?;
    let headers = rdr
        .headers()
        .map_err(|e| DataError::new(path, format!("cannot read header: {e}")))?
        .clone();
    let find = |names: &[&str]| {
        headers
            .iter()
            .position(|h| names.iter().any(|n| h.eq_ignore_ascii_case(n)))
    };
    let id_col = find(&["trajectory", "traj", "episode", "id"])
        .ok_or_else(|| DataError::new(path, "no trajectory column (header `trajectory`)"))?;
    let rating_col =
        find(&["rating", "class"]).ok_or_else(|| DataError::new(path, "no `rating` column"))?;
    let tr_col = find(&["true_return"]);
    let indexed = |prefix: &str| -> Result<Vec<usize>, DataError> {
        let mut cols: Vec<(usize, usize)> = Vec::new();
        for (c, h) in headers.iter().enumerate() {
            if let Some(rest) = h.strip_prefix(prefix) {
                let k: usize = rest.parse().map_err(|_| {
                    DataError::new(path, format!("column {h:?}: expected {prefix}<index>"))
                })?;
                cols.push((k, c));
            }
        }
        cols.sort();
        for (want, &(k, _)) in cols.iter().enumerate() {
            if k != want {
                return Err(DataError::new(
                    path,
                    format!("columns {prefix}0..: {prefix}{want} is missing"),
                ));
            }
        }
        Ok(cols.into_iter().map(|(_, c)| c).collect())
    };
    let obs_cols = indexed("obs_")?;
    let act_cols = indexed("act_")?;
    if obs_cols.is_empty() {
        return Err(DataError::new(path, "no obs_0.. columns"));
    }
    let mut order: Vec<String> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut trajs: Vec<RawTrajectory> = Vec::new();
    for (row, rec) in rdr.records().enumerate() {
        let line = row + 2;
        let rec = rec.map_err(|e| DataError::new(path, format!("line {line}: {e}")))?;
        let id = rec.get(id_col).unwrap_or("").to_string();
        let t = *index.entry(id.clone()).or_insert_with(|| {
            order.push(id.clone());
            trajs.push((Vec::new(), Vec::new(), i64::MIN, None));
            trajs.len() - 1
        });
        let step = trajs[t].0.len() / obs_cols.len();
        let num = |c: usize, what: &str| -> Result<f64, DataError> {
            let s = rec.get(c).unwrap_or("");
            s.parse::<f64>().map_err(|_| {
                DataError::new(path, format!("line {line}: {what} {s:?} is not a number"))
                    .at(t, Some(step))
            })
        };
        let rating = num(rating_col, "rating")?;
        if rating.fract() != 0.0 {
            return Err(DataError::new(
                path,
                format!("line {line}: rating {rating} is not an integer"),
            )
            .at(t, Some(step)));
        }
        let rating = rating as i64;
        if trajs[t].2 != i64::MIN && trajs[t].2 != rating {
            return Err(DataError::new(
                path,
                format!(
                    "line {line}: rating {rating} differs from the trajectory's earlier rating {}",
                    trajs[t].2
                ),
            )
            .at(t, Some(step)));
        }
        trajs[t].2 = rating;
        for &c in &obs_cols {
            let v = num(c, "obs")?;
            trajs[t].0.push(v as f32);
        }
        for &c in &act_cols {
            let v = num(c, "act")?;
            trajs[t].1.push(v as f32);
        }
        if let Some(c) = tr_col {
            trajs[t].3 = Some(num(c, "true_return")?);
        }
    }
    if trajs.is_empty() {
        return Err(DataError::new(path, "no rows"));
    }
    Dataset::from_trajectories(path, obs_cols.len(), act_cols.len(), trajs)
}
