//! Per-frame error plots like the paper's Figs. 10, 13, 16 and 19: the mean 3D joint error in
//! mm against the frame number, one line per filter or condition, drawn with plotters into a
//! PNG. Frames without an error (no ground truth, no estimate) and frames left out of the run
//! break the line.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::FontStyle;

use ecpf::{Error, Result};

/// The font every plot uses (DejaVu Sans, Bitstream Vera licence: `assets/`).
static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static FONT_ONCE: Once = Once::new();

/// One line of a plot.
#[derive(Debug, Clone)]
pub struct Series {
    /// The legend entry.
    pub label: String,
    /// `(frame number, error mm)`; `None` breaks the line.
    pub points: Vec<(i64, Option<f64>)>,
}

/// Plot size, px.
pub const PLOT_SIZE_PX: (u32, u32) = (1000, 420);

/// Matplotlib's ten "tab10" colours: `compare --smooth` draws eight series (four filters and
/// their smoothed trajectories), which all get colours of their own.
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn plot_error(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Image {
        path: path.to_path_buf(),
        message: format!("cannot draw the plot: {e}"),
    }
}

/// Draws `series` (title `title`) into an RGB buffer of [`PLOT_SIZE_PX`]; `path` only names
/// errors.
pub fn render_error_plot(title: &str, series: &[Series], path: &Path) -> Result<image::RgbImage> {
    FONT_ONCE.call_once(|| {
        // The embedded font is valid; a failure would only leave the text out.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
    let (w, h) = PLOT_SIZE_PX;
    let mut buffer = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        let all = series.iter().flat_map(|s| s.points.iter());
        let (mut x0, mut x1, mut y1) = (i64::MAX, i64::MIN, 0.0f64);
        for &(x, y) in all {
            x0 = x0.min(x);
            x1 = x1.max(x);
            if let Some(y) = y.filter(|v| v.is_finite()) {
                y1 = y1.max(y);
            }
        }
        if x0 > x1 {
            (x0, x1) = (0, 1);
        }
        if x1 == x0 {
            x1 = x0 + 1;
        }
        let y1 = if y1 > 0.0 { y1 * 1.08 } else { 100.0 };
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, 0.0..y1)
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("frame")
            .y_desc("mean joint error (mm)")
            .label_style(("sans-serif", 15))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (k, s) in series.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            // Frames left out of the run (a drop) break the line as missing errors do: a gap
            // wider than twice the series' usual frame step is a break.
            let step = s
                .points
                .windows(2)
                .map(|w| w[1].0 - w[0].0)
                .filter(|&d| d > 0)
                .min()
                .unwrap_or(1);
            let mut runs: Vec<Vec<(i64, f64)>> = vec![Vec::new()];
            let mut previous: Option<i64> = None;
            for &(x, y) in &s.points {
                let gap = previous.is_some_and(|p| x - p > 2 * step);
                previous = Some(x);
                let value = y.filter(|v| v.is_finite());
                if (gap || value.is_none()) && runs.last().is_some_and(|r| !r.is_empty()) {
                    runs.push(Vec::new());
                }
                if let (Some(y), Some(run)) = (value, runs.last_mut()) {
                    run.push((x, y));
                }
            }
            let mut first = true;
            for run in runs.into_iter().filter(|r| !r.is_empty()) {
                let drawn = chart
                    .draw_series(LineSeries::new(run, colour.stroke_width(2)))
                    .map_err(|e| plot_error(path, e))?;
                if first {
                    drawn.label(s.label.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
                    first = false;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    image::RgbImage::from_raw(w, h, buffer).ok_or_else(|| plot_error(path, "buffer size"))
}

/// Draws `series` and writes the PNG to `path` atomically (replacing an existing file).
pub fn write_error_plot(path: &Path, title: &str, series: &[Series]) -> Result<()> {
    let image = render_error_plot(title, series, path)?;
    let mut bytes = Vec::new();
    image
        .write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| plot_error(path, e))?;
    ecpf::atomic::write_file(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eight_series_are_drawn_in_eight_colours() {
        // `compare --smooth` draws four filters and their smoothed trajectories.
        let series: Vec<Series> = (0..8)
            .map(|k| Series {
                label: format!("series {k}"),
                points: (0..50)
                    .map(|f| (f, Some(100.0 + 50.0 * k as f64)))
                    .collect(),
            })
            .collect();
        let image = render_error_plot("eight", &series, Path::new("eight.png")).unwrap();
        let drawn = |c: &RGBColor| image.pixels().filter(|p| p.0 == [c.0, c.1, c.2]).count();
        let used: Vec<usize> = COLOURS[..8].iter().map(drawn).collect();
        assert!(used.iter().all(|&n| n > 50), "pixels per colour {used:?}");
    }
}
