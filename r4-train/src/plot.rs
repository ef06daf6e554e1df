//! The evaluation picture: predicted return against rating class (left) and,
//! when the data has it, against the true return (right), coloured by class
//! with a legend, the metrics in the title; as SVG or PNG. Experiment
//! pictures (SVG). Text is drawn with the bundled DejaVu Sans subset
//! (`assets/`), so no system font is needed.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::data::Dataset;
use crate::metrics::Metrics;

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

/// The bundled font (a subset of DejaVu Sans: Latin-1, Greek, arrows and a
/// few symbols; `assets/DejaVuSans-LICENSE.txt`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans-subset.ttf");

/// Registers the bundled font as `sans-serif` once per process.
fn fonts() -> Result<(), PlotError> {
    static OK: OnceLock<bool> = OnceLock::new();
    let ok = *OK.get_or_init(|| {
        [FontStyle::Normal, FontStyle::Bold]
            .into_iter()
            .all(|style| plotters::style::register_font("sans-serif", style, FONT).is_ok())
    });
    if ok {
        Ok(())
    } else {
        Err(PlotError::Draw("the bundled font cannot be read".into()))
    }
}

/// Picture formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics.
    Svg,
    /// A PNG bitmap.
    Png,
}

impl Format {
    /// The format a path's extension names (`.png`, else SVG).
    pub fn of(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("png") => Self::Png,
            _ => Self::Svg,
        }
    }
}

/// Writes `bytes` atomically (a full disk leaves the old file, not a
/// truncated one).
fn save(path: &Path, bytes: &[u8]) -> Result<(), PlotError> {
    r4_infer::write_atomic(path, |f| std::io::Write::write_all(f, bytes)).map_err(|source| {
        PlotError::Io {
            path: path.to_path_buf(),
            source,
        }
    })
}

fn png_bytes(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, PlotError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut wr = enc.write_header().map_err(fail)?;
    wr.write_image_data(rgb).map_err(fail)?;
    wr.finish().map_err(fail)?;
    Ok(out)
}

/// Draws with `draw` on a `size` canvas and writes it to `path` as `format`.
fn render(
    path: &Path,
    format: Format,
    size: (u32, u32),
    draw: impl Fn(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
    draw_bitmap: impl Fn(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<(), PlotError> {
    fonts()?;
    match format {
        Format::Svg => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
                draw(&root)?;
                root.present().map_err(fail)?;
            }
            save(path, svg.as_bytes())
        }
        Format::Png => {
            let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
            {
                let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
                draw_bitmap(&root)?;
                root.present().map_err(fail)?;
            }
            save(path, &png_bytes(&rgb, size)?)
        }
    }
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

/// Class colours, worst to best.
const CLASS_COLOURS: [RGBColor; 8] = [
    RGBColor(200, 30, 30),
    RGBColor(230, 140, 0),
    RGBColor(40, 150, 40),
    RGBColor(30, 90, 200),
    RGBColor(150, 40, 170),
    RGBColor(0, 160, 170),
    RGBColor(120, 60, 0),
    RGBColor(60, 60, 60),
];

fn class_colour(c: u32) -> RGBColor {
    CLASS_COLOURS[c as usize % CLASS_COLOURS.len()]
}

/// The title line: `title`, then the metrics that exist.
pub fn eval_title(title: &str, m: &Metrics) -> String {
    let mut parts = vec![title.to_string()];
    if let Some(a) = m.pairwise_accuracy {
        parts.push(format!("pairwise accuracy {a:.3}"));
    }
    if let Some(t) = m.tau_b {
        parts.push(format!("TAC (tau-b) {t:.3}"));
    }
    parts.join(" — ")
}

/// Writes the picture of `pred` (one predicted return per trajectory of `ds`)
/// to `path` as SVG, with `title` and the metrics in the title line.
pub fn write_svg(path: &Path, ds: &Dataset, pred: &[f64], title: &str) -> Result<(), PlotError> {
    write_eval(path, Format::Svg, ds, pred, title)
}

/// Writes the evaluation picture as `format`; `title` is drawn as given
/// (see [`eval_title`] for one with the metrics).
///
/// ```
/// use r4_train::plot::{Format, eval_title, write_eval};
/// let (ds, _) = r4_train::sim::arm::generate(12, 3, 0);
/// let pred = ds.true_return.clone().unwrap();
/// let m = r4_train::metrics::Metrics::of(&pred, &ds);
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("eval.png");
/// write_eval(&p, Format::Png, &ds, &pred, &eval_title("truth", &m))?;
/// assert!(std::fs::read(&p)?.starts_with(b"\x89PNG"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write_eval(
    path: &Path,
    format: Format,
    ds: &Dataset,
    pred: &[f64],
    title: &str,
) -> Result<(), PlotError> {
    write_eval_named(path, format, ds, pred, title, None)
}

/// [`write_eval`] with a name for each class on the axis and in the legend
/// (the studio's labels), instead of the class index.
///
/// ```
/// use r4_train::plot::{Format, write_eval_named};
/// let (ds, _) = r4_train::sim::arm::generate(20, 3, 0);
/// let pred: Vec<f64> = (0..20).map(|i| i as f64).collect();
/// let dir = tempfile::tempdir()?;
/// let p = dir.path().join("e.svg");
/// let names = ["bad".to_string(), "ok".into(), "good".into()];
/// write_eval_named(&p, Format::Svg, &ds, &pred, "t", Some(&names))?;
/// assert!(std::fs::read_to_string(&p)?.contains("good"));
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub fn write_eval_named(
    path: &Path,
    format: Format,
    ds: &Dataset,
    pred: &[f64],
    title: &str,
    names: Option<&[String]>,
) -> Result<(), PlotError> {
    let panels = if ds.true_return.is_some() { 2 } else { 1 };
    render(
        path,
        format,
        (560 * panels as u32, 440),
        |root| draw_eval(root, ds, pred, title, names),
        |root| draw_eval(root, ds, pred, title, names),
    )
}

fn draw_eval<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    ds: &Dataset,
    pred: &[f64],
    title: &str,
    names: Option<&[String]>,
) -> Result<(), PlotError> {
    let name = |c: usize| -> String {
        names
            .and_then(|n| n.get(c).cloned())
            .unwrap_or_else(|| c.to_string())
    };
    let panels = if ds.true_return.is_some() { 2 } else { 1 };
    root.fill(&WHITE).map_err(fail)?;
    let root = root.titled(title, ("sans-serif", 16)).map_err(fail)?;
    let areas = root.split_evenly((1, panels));
    let (ylo, yhi) = range(pred.iter().copied());
    let k = ds.num_classes.max(1);
    let rated = ds.is_rated();
    {
        let mut chart = ChartBuilder::on(&areas[0])
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .caption(
                if rated {
                    "predicted return by rating class"
                } else {
                    "predicted return (unrated data)"
                },
                ("sans-serif", 14),
            )
            .build_cartesian_2d(-0.5..k as f64 - 0.5, ylo..yhi)
            .map_err(fail)?;
        chart
            .configure_mesh()
            .x_desc(if rated { "rating class" } else { "" })
            .y_desc("predicted return")
            .x_labels(k.max(2))
            .x_label_formatter(&|x| {
                let i = x.round();
                if (x - i).abs() < 1e-6 && rated && i >= 0.0 {
                    name(i as usize)
                } else {
                    String::new()
                }
            })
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
                (c as f64 + jitter, p, c)
            });
        chart
            .draw_series(
                pts.map(|(x, y, c)| Circle::new((x, y), 2, class_colour(c).mix(0.6).filled())),
            )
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
        if rated {
            // One series per class, so that the legend names each.
            for c in 0..ds.num_classes as u32 {
                let colour = class_colour(c);
                let n = ds.ratings.iter().filter(|&&r| r == c).count();
                chart
                    .draw_series(
                        tr.iter()
                            .zip(pred)
                            .zip(&ds.ratings)
                            .filter(|(_, r)| **r == c)
                            .map(|((&x, &y), _)| Circle::new((x, y), 2, colour.mix(0.6).filled())),
                    )
                    .map_err(fail)?
                    .label(match names {
                        Some(_) => format!("{} ({n})", name(c as usize)),
                        None => format!("class {c} ({n})"),
                    })
                    .legend(move |(x, y)| Circle::new((x + 6, y), 4, colour.filled()));
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK.mix(0.4))
                .label_font(("sans-serif", 12))
                .draw()
                .map_err(fail)?;
        } else {
            chart
                .draw_series(
                    tr.iter()
                        .zip(pred)
                        .map(|(&x, &y)| Circle::new((x, y), 2, BLUE.mix(0.6).filled())),
                )
                .map_err(fail)?;
        }
    }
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
    fonts()?;
    let mut svg = String::new();
    draw_experiment(&mut svg, title, x_desc, sums)?;
    save(path, svg.as_bytes())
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
