//! PNG line plots of time series and profiles, with plotters.
//!
//! Text is drawn with DejaVu Sans embedded in the binary (`io/assets/DejaVuSans.ttf`, Bitstream
//! Vera licence with DejaVu changes in the public domain: redistribution allowed; the licence is
//! in `io/assets/DejaVuSans-LICENSE.txt`), so no system font is needed. The picture is drawn
//! into a pixel buffer and encoded with the `png` crate, which also stores the provenance as
//! PNG `tEXt` chunks.

use crate::provenance::Provenance;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Errors of plotting.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// Nothing to plot, or non-finite data only.
    #[error("plot {title:?}: {message}")]
    Data {
        /// Plot title.
        title: String,
        /// What is wrong.
        message: String,
    },
    /// Drawing failed.
    #[error("plot {title:?}: drawing failed: {message}")]
    Draw {
        /// Plot title.
        title: String,
        /// Why.
        message: String,
    },
    /// Writing the file failed.
    #[error("{}: {message}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Solid line.
    Line,
    /// Dashed line (e.g. an exact solution).
    Dashed,
    /// Markers only (e.g. measured points).
    Markers,
}

/// One curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// (x, y) points; non-finite points are skipped.
    pub points: Vec<(f64, f64)>,
    /// Drawing style.
    pub style: Style,
}

/// A line plot.
#[derive(Clone, Debug, PartialEq)]
pub struct LinePlot {
    /// Title.
    pub title: String,
    /// x-axis label.
    pub x_label: String,
    /// y-axis label.
    pub y_label: String,
    /// Curves.
    pub series: Vec<Series>,
}

fn register_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "the embedded font could not be loaded".to_string())
    })
    .clone()
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws `plot` into an RGB buffer of `size` pixels.
pub fn render(plot: &LinePlot, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    render_scaled(plot, size, false)
}

/// Draws `plot` on log–log axes: the points are drawn at (log₁₀ x, log₁₀ y) and the ticks
/// labelled with the values (points with x ≤ 0 or y ≤ 0 are skipped).
pub fn render_log_log(plot: &LinePlot, size: (u32, u32)) -> Result<Vec<u8>, PlotError> {
    let mut logs = plot.clone();
    for s in &mut logs.series {
        s.points = s
            .points
            .iter()
            .filter(|(x, y)| *x > 0.0 && *y > 0.0)
            .map(|(x, y)| (x.log10(), y.log10()))
            .collect();
    }
    render_scaled(&logs, size, true)
}

fn render_scaled(plot: &LinePlot, size: (u32, u32), log: bool) -> Result<Vec<u8>, PlotError> {
    let draw = |e: String| PlotError::Draw {
        title: plot.title.clone(),
        message: e,
    };
    register_font().map_err(draw)?;
    let pts: Vec<(f64, f64)> = plot
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(PlotError::Data {
            title: plot.title.clone(),
            message: "no finite point to plot".into(),
        });
    }
    let span = |v: &mut dyn Iterator<Item = f64>| {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for x in v {
            lo = lo.min(x);
            hi = hi.max(x);
        }
        if hi - lo <= f64::EPSILON * hi.abs().max(lo.abs()).max(1e-300) {
            let pad = if hi == 0.0 { 1.0 } else { 0.05 * hi.abs() };
            (lo - pad, hi + pad)
        } else {
            let pad = 0.04 * (hi - lo);
            (lo - pad, hi + pad)
        }
    };
    let (x0, x1) = span(&mut pts.iter().map(|p| p.0));
    let (y0, y1) = span(&mut pts.iter().map(|p| p.1));
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw(e.to_string()))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(&plot.title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| draw(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc(&plot.x_label)
            .y_desc(&plot.y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .x_label_formatter(&|v| if log { log_tick(*v) } else { tick(*v, x1 - x0) })
            .y_label_formatter(&|v| if log { log_tick(*v) } else { tick(*v, y1 - y0) })
            .draw()
            .map_err(|e| draw(e.to_string()))?;
        for (k, s) in plot.series.iter().enumerate() {
            let c = PALETTE[k % PALETTE.len()];
            let data: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            let anno = match s.style {
                Style::Line => chart.draw_series(LineSeries::new(data, c.stroke_width(2))),
                Style::Dashed => {
                    chart.draw_series(DashedLineSeries::new(data, 8, 5, c.stroke_width(2)))
                }
                Style::Markers => {
                    chart.draw_series(data.into_iter().map(move |p| Circle::new(p, 3, c.filled())))
                }
            }
            .map_err(|e| draw(e.to_string()))?;
            anno.label(s.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
            });
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 14))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| draw(e.to_string()))?;
        root.present().map_err(|e| draw(e.to_string()))?;
    }
    Ok(buf)
}

/// A tick label; values within round-off of zero (relative to the axis span) print as 0.
fn tick(v: f64, span: f64) -> String {
    if v.abs() <= 1e-9 * span.abs() {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.2e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The label of a tick at log₁₀ value `v`: the value itself, e.g. `3.2e-3`.
fn log_tick(v: f64) -> String {
    format!("{:.1e}", 10f64.powf(v))
}

/// Renders `plot` and writes it as a PNG with the provenance in `tEXt` chunks.
pub fn write_png(
    path: impl AsRef<Path>,
    plot: &LinePlot,
    provenance: &Provenance,
    size: (u32, u32),
) -> Result<(), PlotError> {
    write_rendered(path.as_ref(), plot, provenance, size, render(plot, size)?)
}

/// [`write_png`] on log–log axes ([`render_log_log`]).
pub fn write_png_log_log(
    path: impl AsRef<Path>,
    plot: &LinePlot,
    provenance: &Provenance,
    size: (u32, u32),
) -> Result<(), PlotError> {
    write_rendered(
        path.as_ref(),
        plot,
        provenance,
        size,
        render_log_log(plot, size)?,
    )
}

fn write_rendered(
    path: &Path,
    plot: &LinePlot,
    provenance: &Provenance,
    size: (u32, u32),
    buf: Vec<u8>,
) -> Result<(), PlotError> {
    let io = |e: String| PlotError::Io {
        path: path.to_path_buf(),
        message: e,
    };
    if let Some(dir) = path.parent()
        && !dir.as_os_str().is_empty()
    {
        std::fs::create_dir_all(dir).map_err(|e| io(e.to_string()))?;
    }
    let file = std::fs::File::create(path).map_err(|e| io(e.to_string()))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), size.0, size.1);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    // tEXt holds Latin-1 only; other text (a title with "10⁴", a path) goes to an iTXt chunk
    // (UTF-8).
    let mut text = |key: String, value: String| {
        if value.chars().all(|c| u32::from(c) < 256) {
            enc.add_text_chunk(key, value)
        } else {
            enc.add_itxt_chunk(key, value)
        }
        .map_err(|e| io(e.to_string()))
    };
    text("Title".into(), plot.title.clone())?;
    for (k, v) in provenance.pairs() {
        text(format!("pdsph:{k}"), v)?;
    }
    let mut w = enc.write_header().map_err(|e| io(e.to_string()))?;
    w.write_image_data(&buf).map_err(|e| io(e.to_string()))?;
    w.finish().map_err(|e| io(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_has_pixels_and_provenance() {
        let dir = std::env::temp_dir().join(format!("pdsph-io-plot-{}", std::process::id()));
        let path = dir.join("p.png");
        let plot = LinePlot {
            title: "top displacement".into(),
            x_label: "time (s)".into(),
            y_label: "u (m)".into(),
            series: vec![
                Series {
                    label: "computed".into(),
                    points: (0..100)
                        .map(|i| (i as f64 * 0.1, (i as f64 * 0.1).sin() * 1e-4))
                        .collect(),
                    style: Style::Line,
                },
                Series {
                    label: "exact".into(),
                    points: vec![(0.0, 8.464e-5), (9.9, 8.464e-5)],
                    style: Style::Dashed,
                },
                Series {
                    label: "points".into(),
                    points: vec![(1.0, 0.0), (2.0, f64::NAN)],
                    style: Style::Markers,
                },
            ],
        };
        write_png(&path, &plot, &Provenance::for_test(), (640, 400)).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&path).unwrap()));
        let mut r = dec.read_info().unwrap();
        let info = r.info();
        assert_eq!((info.width, info.height), (640, 400));
        let texts: Vec<(String, String)> = info
            .uncompressed_latin1_text
            .iter()
            .map(|t| (t.keyword.clone(), t.text.clone()))
            .collect();
        assert!(
            texts
                .iter()
                .any(|(k, v)| k == "pdsph:scene_sha256" && v.len() == 64),
            "{texts:?}"
        );
        let mut img = vec![0; r.output_buffer_size()];
        r.next_frame(&mut img).unwrap();
        // Text and curves drew non-white pixels, in more than one colour.
        let dark = img
            .chunks(3)
            .filter(|p| p[0] < 100 && p[1] < 100 && p[2] < 100)
            .count();
        let blue = img.chunks(3).filter(|p| p[2] > 150 && p[0] < 80).count();
        assert!(dark > 500 && blue > 100, "dark {dark}, blue {blue}");
        let empty = LinePlot {
            series: vec![],
            ..plot
        };
        assert!(
            write_png(
                dir.join("e.png"),
                &empty,
                &Provenance::for_test(),
                (100, 100)
            )
            .is_err()
        );
    }
}
