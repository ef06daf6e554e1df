//! The evaluation picture: predicted return against rating class (left) and,
//! when the data has it, against the true return (right), as SVG.

use std::path::Path;

use plotters::prelude::*;

use crate::data::Dataset;

/// Why a picture could not be made or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// The drawing library failed.
    #[error("cannot draw: {0}")]
    Draw(String),
    /// The file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The picture's path.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}

fn fail(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Writes the SVG text atomically (a full disk leaves the old file, not a
/// truncated one).
fn save(path: &Path, svg: &str) -> Result<(), PlotError> {
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, svg.as_bytes())).map_err(
        |source| PlotError::Io {
            path: path.to_path_buf(),
            source,
        },
    )
}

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
pub fn write_svg(path: &Path, ds: &Dataset, pred: &[f64], title: &str) -> Result<(), PlotError> {
    let mut svg = String::new();
    draw_eval(&mut svg, ds, pred, title)?;
    save(path, &svg)
}

fn draw_eval(svg: &mut String, ds: &Dataset, pred: &[f64], title: &str) -> Result<(), PlotError> {
    let panels = if ds.true_return.is_some() { 2 } else { 1 };
    let root = SVGBackend::with_string(svg, (520 * panels as u32, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(fail)?;
    let root = root.titled(title, ("sans-serif", 18)).map_err(fail)?;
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
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("rating class")
            .y_desc("predicted return")
            .x_labels(ds.num_classes.max(2))
            .x_label_formatter(&|x| format!("{:.0}", x))
            .draw()
            .map_err(fail)?;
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
            .map_err(fail)?;
    }
    if let Some(tr) = &ds.true_return {
        let (xlo, xhi) = range(tr.iter().copied());
        let mut chart = ChartBuilder::on(&areas[1])
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .caption("predicted against true return", ("sans-serif", 14))
            .build_cartesian_2d(xlo..xhi, ylo..yhi)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc("true return")
            .y_desc("predicted return")
            .draw()
            .map_err(fail)?;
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
            .map_err(fail)?;
    }
    root.present().map_err(fail)?;
    Ok(())
}

const PALETTE: [RGBColor; 6] = [
    BLUE,
    RED,
    RGBColor(0, 150, 0),
    RGBColor(230, 140, 0),
    MAGENTA,
    BLACK,
];

/// Writes an experiment picture: one panel per task, TAC (mean, with a bar
/// from the lowest to the highest run) against the swept value for each
/// method. With `x_desc = None` the methods themselves are the x axis.
pub fn write_experiment_svg(
    path: &Path,
    title: &str,
    x_desc: Option<&str>,
    sums: &[crate::experiment::Summary],
) -> Result<(), PlotError> {
    let mut svg = String::new();
    draw_experiment(&mut svg, title, x_desc, sums)?;
    save(path, &svg)
}

fn draw_experiment(
    svg: &mut String,
    title: &str,
    x_desc: Option<&str>,
    sums: &[crate::experiment::Summary],
) -> Result<(), PlotError> {
    let mut tasks: Vec<&str> = Vec::new();
    let mut methods: Vec<&str> = Vec::new();
    for s in sums {
        if !tasks.contains(&s.task.as_str()) {
            tasks.push(&s.task);
        }
        if !methods.contains(&s.method.as_str()) {
            methods.push(&s.method);
        }
    }
    if tasks.is_empty() {
        return Err(PlotError::Draw("no results to plot".into()));
    }
    let root = SVGBackend::with_string(svg, (460 * tasks.len() as u32, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(fail)?;
    let root = root.titled(title, ("sans-serif", 18)).map_err(fail)?;
    let areas = root.split_evenly((1, tasks.len()));
    for (area, task) in areas.iter().zip(&tasks) {
        let rows: Vec<_> = sums.iter().filter(|s| s.task == *task).collect();
        let (ylo, yhi) = range(rows.iter().flat_map(|s| [s.min, s.max]));
        // Methods side by side so that their bars do not overlap.
        let (x0, x1) = range(rows.iter().map(|s| s.x));
        let x0_raw = rows.iter().map(|s| s.x).fold(f64::INFINITY, f64::min);
        let x1_raw = rows.iter().map(|s| s.x).fold(f64::NEG_INFINITY, f64::max);
        let nudge = |s: &crate::experiment::Summary| -> f64 {
            let mi = methods.iter().position(|m| *m == s.method).unwrap_or(0) as f64;
            (mi - (methods.len() as f64 - 1.0) / 2.0) * 0.012 * (x1 - x0)
        };
        let xpos = |s: &crate::experiment::Summary| -> f64 {
            match x_desc {
                Some(_) => s.x + nudge(s),
                None => methods.iter().position(|m| *m == s.method).unwrap_or(0) as f64,
            }
        };
        let (xlo, xhi) = match x_desc {
            Some(_) => range(rows.iter().map(|s| s.x)),
            None => (-0.5, methods.len() as f64 - 0.5),
        };
        let mut chart = ChartBuilder::on(area)
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .caption(*task, ("sans-serif", 14))
            .build_cartesian_2d(xlo..xhi, ylo..yhi)
            .map_err(fail)?;
        let names = methods.clone();
        let fmt = move |x: &f64| -> String {
            match x_desc {
                Some(_) => format!("{}", (x * 1000.0).round() / 1000.0),
                None => {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 {
                        names
                            .get(i as usize)
                            .map_or(String::new(), |s| s.to_string())
                    } else {
                        String::new()
                    }
                }
            }
        };
        let mut mesh = chart.configure_mesh();
        mesh.x_desc(x_desc.unwrap_or("method"))
            .y_desc("test TAC (tau-b)")
            .x_label_formatter(&fmt);
        if x_desc.is_none() {
            mesh.x_labels(methods.len() * 2 + 1);
        }
        mesh.draw().map_err(fail)?;
        for (mi, m) in methods.iter().enumerate() {
            let color = PALETTE[mi % PALETTE.len()];
            let mut pts: Vec<_> = rows.iter().filter(|s| s.method == *m).collect();
            pts.sort_by(|a, b| a.x.total_cmp(&b.x));
            if x_desc.is_some() {
                chart
                    .draw_series(LineSeries::new(
                        pts.iter().map(|s| (xpos(s), s.mean)),
                        color,
                    ))
                    .map_err(fail)?
                    .label(*m)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
            }
            chart
                .draw_series(pts.iter().map(|s| {
                    ErrorBar::new_vertical(xpos(s), s.min, s.mean, s.max, color.filled(), 6)
                }))
                .map_err(fail)?;
            chart
                .draw_series(
                    pts.iter()
                        .map(|s| Circle::new((xpos(s), s.mean), 3, color.filled())),
                )
                .map_err(fail)?;
        }
        if x_desc.is_some() {
            // The legend goes in the corner the curves leave empty.
            let mean_at = |x: f64| {
                let v: Vec<f64> = rows.iter().filter(|s| s.x == x).map(|s| s.mean).collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            };
            let rising = mean_at(x1_raw) > mean_at(x0_raw);
            chart
                .configure_series_labels()
                .position(if rising {
                    SeriesLabelPosition::LowerRight
                } else {
                    SeriesLabelPosition::UpperRight
                })
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(fail)?;
        }
    }
    root.present().map_err(fail)?;
    Ok(())
}
