//! The evaluation picture: predicted return against rating class (left) and,
//! when the data has it, against the true return (right), as SVG.

use std::path::Path;

use plotters::prelude::*;

use crate::data::Dataset;

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
        (l.min(x), h.max(x))
    });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

/// Writes the picture of `pred` (one predicted return per trajectory of `ds`)
/// to `path` (SVG).
pub fn write_svg(path: &Path, ds: &Dataset, pred: &[f64], title: &str) -> Result<(), String> {
    let fail = |e: &dyn std::fmt::Display| format!("cannot draw {}: {e}", path.display());
    let panels = if ds.true_return.is_some() { 2 } else { 1 };
    let root = SVGBackend::new(path, (520 * panels as u32, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let root = root
        .titled(title, ("sans-serif", 18))
        .map_err(|e| fail(&e))?;
    let areas = root.split_evenly((1, panels));
    let (ylo, yhi) = range(pred.iter().copied());
    let k = ds.num_classes as f64;
    {
        let mut chart = ChartBuilder::on(&areas[0])
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .caption("predicted return by rating class", ("sans-serif", 14))
            .build_cartesian_2d(-0.5..k - 0.5, ylo..yhi)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("rating class")
            .y_desc("predicted return")
            .x_labels(ds.num_classes.max(2))
            .x_label_formatter(&|x| format!("{:.0}", x))
            .draw()
            .map_err(|e| fail(&e))?;
        // Deterministic jitter so points of one class do not overlap.
        let pts = pred
            .iter()
            .zip(&ds.ratings)
            .enumerate()
            .map(|(i, (&p, &c))| {
                let jitter =
                    (((i as u64).wrapping_mul(2654435761) % 1000) as f64 / 1000.0 - 0.5) * 0.5;
                (c as f64 + jitter, p)
            });
        chart
            .draw_series(pts.map(|(x, y)| Circle::new((x, y), 2, BLUE.mix(0.5).filled())))
            .map_err(|e| fail(&e))?;
    }
    if let Some(tr) = &ds.true_return {
        let (xlo, xhi) = range(tr.iter().copied());
        let mut chart = ChartBuilder::on(&areas[1])
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .caption("predicted against true return", ("sans-serif", 14))
            .build_cartesian_2d(xlo..xhi, ylo..yhi)
            .map_err(|e| fail(&e))?;
        chart
            .configure_mesh()
            .x_desc("true return")
            .y_desc("predicted return")
            .draw()
            .map_err(|e| fail(&e))?;
        let palette = [
            BLUE,
            GREEN,
            RGBColor(230, 140, 0),
            RED,
            MAGENTA,
            CYAN,
            BLACK,
            RGBColor(120, 60, 0),
        ];
        chart
            .draw_series(tr.iter().zip(pred).zip(&ds.ratings).map(|((&x, &y), &c)| {
                Circle::new(
                    (x, y),
                    2,
                    palette[c as usize % palette.len()].mix(0.6).filled(),
                )
            }))
            .map_err(|e| fail(&e))?;
    }
    root.present().map_err(|e| fail(&e))?;
    Ok(())
}
