//! PNG and SVG line plots of training metrics (one or more runs overlaid), with an embedded
//! font so that no system font is needed.

use std::path::Path;

use plotters::prelude::*;

use crate::error::IoContext;

/// One curve: a label and its (x, y) points, and optionally a band around it: (x, low, high)
/// drawn shaded in the curve's colour (e.g. an interval over seeds); empty for none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub band: Vec<(f64, f64, f64)>,
}

/// Makes the embedded font the one plotters draws text with (once).
pub fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // DejaVu Sans, embedded by the `dejavu` crate; failure leaves plots without text
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
    });
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Draws panels (title, y label, series) side by side into `path` (.png or .svg by extension).
pub fn plot_panels(path: &Path, panels: &[Panel], x_label: &str) -> crate::Result<()> {
    register_font();
    let width = 520 * panels.len().max(1) as u32;
    let tmp = path.with_extension(format!(
        "tmp.{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or("png")
    ));
    let svg = path.extension().is_some_and(|e| e == "svg");
    {
        if svg {
            draw(
                SVGBackend::new(&tmp, (width, 400)).into_drawing_area(),
                panels,
                x_label,
            )
            .map_err(|reason| plot_error(path, reason))?;
        } else {
            draw(
                BitMapBackend::new(&tmp, (width, 400)).into_drawing_area(),
                panels,
                x_label,
            )
            .map_err(|reason| plot_error(path, reason))?;
        }
    }
    std::fs::rename(&tmp, path).io(format!("renaming {} to", tmp.display()), path)?;
    Ok(())
}

fn plot_error(path: &Path, reason: String) -> crate::Error {
    crate::Error::Plot {
        path: path.to_path_buf(),
        reason,
    }
}

type Panel = (String, String, Vec<Series>);

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    panels: &[Panel],
    x_label: &str,
) -> Result<(), String>
where
    DB::ErrorType: 'static,
{
    {
        {
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let areas = root.split_evenly((1, panels.len().max(1)));
            for (area, (title, y_label, series)) in areas.iter().zip(panels) {
                let pts = series.iter().flat_map(|s| {
                    s.points
                        .iter()
                        .copied()
                        .chain(s.band.iter().flat_map(|&(x, lo, hi)| [(x, lo), (x, hi)]))
                });
                let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
                for (x, y) in pts {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
                if x0 > x1 {
                    (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
                }
                if (x1 - x0).abs() < 1e-12 {
                    x1 = x0 + 1.0;
                }
                if (y1 - y0).abs() < 1e-12 {
                    y1 = y0 + 1.0;
                }
                let pad = 0.05 * (y1 - y0);
                let mut chart = ChartBuilder::on(area)
                    .caption(title, ("sans-serif", 18))
                    .margin(10)
                    .x_label_area_size(35)
                    .y_label_area_size(55)
                    .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                    .map_err(|e| e.to_string())?;
                chart
                    .configure_mesh()
                    .x_desc(x_label)
                    .y_desc(y_label.as_str())
                    .label_style(("sans-serif", 12))
                    .draw()
                    .map_err(|e| e.to_string())?;
                for (i, s) in series.iter().enumerate() {
                    let color = COLORS[i % COLORS.len()];
                    if s.band.len() >= 2 {
                        let outline: Vec<(f64, f64)> = s
                            .band
                            .iter()
                            .map(|&(x, _, hi)| (x, hi))
                            .chain(s.band.iter().rev().map(|&(x, lo, _)| (x, lo)))
                            .collect();
                        chart
                            .draw_series(std::iter::once(Polygon::new(
                                outline,
                                color.mix(0.2).filled(),
                            )))
                            .map_err(|e| e.to_string())?;
                    }
                    chart
                        .draw_series(LineSeries::new(
                            s.points.iter().cloned(),
                            color.stroke_width(2),
                        ))
                        .map_err(|e| e.to_string())?
                        .label(s.label.clone())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
                        });
                    // sparse curves (evaluations) show their points
                    if s.points.len() <= 40 {
                        chart
                            .draw_series(
                                s.points.iter().map(|p| Circle::new(*p, 3, color.filled())),
                            )
                            .map_err(|e| e.to_string())?;
                    }
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()
                    .map_err(|e| e.to_string())?;
            }
            root.present().map_err(|e| e.to_string())?;
            Ok(())
        }
    }
}
