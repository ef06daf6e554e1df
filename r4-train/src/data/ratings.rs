//! From the ratings a file holds to class indices `0..n`: the scale's base
//! ([`LoadOptions::rating_base`]), levels nobody used (re-indexed with a
//! warning, or refused when [`LoadOptions::strict`]), and ratings given in a
//! separate `trajectory,rating` CSV ([`LoadOptions::ratings`]).

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use super::csv::{RATING_COLUMNS, TRAJECTORY_COLUMNS, column};
use super::npy::quote;
use super::{DataError, LoadOptions};

/// Most levels named in one warning.
const NAMED: usize = 8;

/// Class indices of ratings given on the user's scale.
#[derive(Debug)]
pub(crate) struct Classes {
    /// Class of each trajectory, `0..levels.len()`.
    pub ratings: Vec<u32>,
}

fn list(levels: &[i64]) -> String {
    let mut s: Vec<String> = levels.iter().take(NAMED).map(|l| l.to_string()).collect();
    if levels.len() > NAMED {
        s.push(format!("and {} more", levels.len() - NAMED));
    }
    s.join(", ")
}

/// Maps `raw` ratings (one per trajectory, on the file's scale) to classes:
/// `rating_base` is class 0; levels between it and the highest rating that
/// no trajectory has are a warning (classes re-indexed) or, when `strict`,
/// an error.
pub(crate) fn classes(
    file: &Path,
    raw: &[i64],
    opts: &LoadOptions,
    warnings: &mut Vec<String>,
) -> Result<Classes, DataError> {
    let base = opts.rating_base;
    if let Some((i, &r)) = raw.iter().enumerate().find(|&(_, &r)| r < base) {
        return Err(DataError::new(
            file,
            format!("rating {r} is below the scale's lowest level {base} (`rating_base`)"),
        )
        .at(i, None));
    }
    let mut levels: Vec<i64> = raw.to_vec();
    levels.sort_unstable();
    levels.dedup();
    let Some(&top) = levels.last() else {
        return Ok(Classes {
            ratings: Vec::new(),
        });
    };
    if levels.len() < 2 {
        return Err(DataError::new(
            file,
            format!("ratings need at least 2 classes, found only level {top}"),
        ));
    }
    // Levels base..=top that nobody used, without enumerating a huge range.
    let mut missing = Vec::new();
    let mut gaps = 0u128;
    let mut expect = base;
    for &l in &levels {
        if l > expect {
            gaps += (l - expect) as u128;
            let mut m = expect;
            while m < l && missing.len() <= NAMED {
                missing.push(m);
                m += 1;
            }
        }
        expect = l + 1;
    }
    if gaps > 0 {
        let named = list(&missing[..missing.len().min(NAMED)]);
        let more = if gaps as usize > missing.len().min(NAMED) {
            format!(" (and {} more)", gaps - missing.len().min(NAMED) as u128)
        } else {
            String::new()
        };
        let hint = if missing.first() == Some(&base) && base == 0 && levels[0] == 1 {
            " (1-based ratings? set `rating_base` to 1)"
        } else {
            ""
        };
        let what = format!(
            "rating level{} {named}{more} of the scale {base}..={top} {} no trajectory{hint}",
            if gaps == 1 { "" } else { "s" },
            if gaps == 1 { "has" } else { "have" },
        );
        if opts.strict {
            return Err(DataError::new(file, format!("{what} (`strict`)")));
        }
        warnings.push(format!(
            "{}: {what}; the {} levels used become classes 0..={}: {}",
            file.display(),
            levels.len(),
            levels.len() - 1,
            levels
                .iter()
                .take(NAMED)
                .enumerate()
                .map(|(c, l)| format!("{l}→{c}"))
                .chain((levels.len() > NAMED).then(|| "…".to_string()))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let ratings = raw
        .iter()
        .map(|r| levels.binary_search(r).unwrap_or(0) as u32)
        .collect();
    Ok(Classes { ratings })
}

/// `x` as an integer rating, or why not.
pub(crate) fn as_rating(x: f64) -> Result<i64, String> {
    if x.is_finite() && x.fract() == 0.0 && x.abs() < 9.0e15 {
        Ok(x as i64)
    } else {
        Err(format!("rating {x} is not an integer"))
    }
}

/// A `trajectory,rating` CSV: the rating of each trajectory named in it
/// (by index for NPZ data, by label for CSV data).
pub(crate) fn read_file(
    path: &Path,
    opts: &LoadOptions,
) -> Result<HashMap<String, i64>, DataError> {
    let f = super::open_bounded(path, opts)?;
    let mut rdr = ::csv::ReaderBuilder::new()
        .trim(::csv::Trim::All)
        .from_reader(f.take(opts.max_input_bytes.saturating_add(1)));
    let headers = rdr
        .headers()
        .map_err(|e| DataError::new(path, format!("cannot read header: {e}")))?
        .clone();
    let (Some(id_col), Some(r_col)) = (
        column(&headers, TRAJECTORY_COLUMNS, "trajectory", path)?,
        column(&headers, RATING_COLUMNS, "rating", path)?,
    ) else {
        return Err(DataError::new(
            path,
            format!(
                "a ratings file needs the columns \"trajectory\" and \"rating\"; its header is {}",
                quote(&headers.iter().collect::<Vec<_>>().join(","))
            ),
        ));
    };
    let mut out: HashMap<String, i64> = HashMap::new();
    let mut lines: HashMap<String, u64> = HashMap::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| DataError::new(path, e.to_string()))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rec
            .position()
            .is_some_and(|p| p.byte() > opts.max_input_bytes)
        {
            return Err(DataError::new(
                path,
                "more than the input limit of bytes (raise it with --max-input-bytes / LoadOptions::max_input_bytes)",
            ));
        }
        let id = rec.get(id_col).unwrap_or("").to_string();
        let s = rec.get(r_col).unwrap_or("");
        let r = s
            .parse::<f64>()
            .map_err(|_| format!("rating {} is not a number", quote(s)))
            .and_then(as_rating)
            .map_err(|m| DataError::new(path, format!("line {line}: {m}")))?;
        if let Some(prev) = lines.get(&id) {
            return Err(DataError::new(
                path,
                format!(
                    "line {line}: trajectory {} is rated twice (first on line {prev})",
                    quote(&id)
                ),
            ));
        }
        lines.insert(id.clone(), line);
        out.insert(id, r);
    }
    if out.is_empty() {
        return Err(DataError::new(path, "no ratings"));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(raw: &[i64], base: i64, strict: bool) -> (Result<Vec<u32>, String>, Vec<String>) {
        let opts = LoadOptions {
            rating_base: base,
            strict,
            ..LoadOptions::default()
        };
        let mut w = Vec::new();
        let r = classes(Path::new("f"), raw, &opts, &mut w)
            .map(|c| c.ratings)
            .map_err(|e| e.to_string());
        (r, w)
    }

    #[test]
    fn contiguous_levels_map_without_warning() {
        assert_eq!(run(&[2, 0, 1], 0, false), (Ok(vec![2, 0, 1]), vec![]));
        assert_eq!(run(&[3, 1, 2], 1, true), (Ok(vec![2, 0, 1]), vec![]));
    }

    #[test]
    fn gaps_warn_and_reindex_or_fail_when_strict() {
        let (r, w) = run(&[0, 3, 3, 1], 0, false);
        assert_eq!(r, Ok(vec![0, 2, 2, 1]));
        assert_eq!(w.len(), 1);
        assert!(w[0].contains("level 2 "), "{w:?}");
        assert!(w[0].contains("0→0, 1→1, 3→2"), "{w:?}");
        let (r, _) = run(&[0, 3, 3, 1], 0, true);
        assert!(r.unwrap_err().contains("level 2 "));
        // 1-based ratings read as 0-based: the hint names the setting.
        let (_, w) = run(&[1, 2, 3], 0, false);
        assert!(w[0].contains("rating_base"), "{w:?}");
    }

    #[test]
    fn huge_gaps_are_named_briefly() {
        let (r, w) = run(&[0, 1_000_000_000_000], 0, false);
        assert_eq!(r, Ok(vec![0, 1]));
        assert!(w[0].len() < 400, "{}", w[0]);
        assert!(w[0].contains("more"), "{}", w[0]);
    }

    #[test]
    fn below_base_and_single_class_are_errors() {
        assert!(run(&[0, 1], 1, false).0.unwrap_err().contains("below"));
        assert!(run(&[4, 4], 0, false).0.unwrap_err().contains("2 classes"));
    }
}
