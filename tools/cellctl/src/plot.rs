//! Line plots to PNG with plotters, text drawn from the DejaVu Sans font shipped in
//! `tools/cellctl/assets/` (no system font library needed).

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::CliError;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

fn register() {
    // registering twice is harmless; a failure leaves text undrawn, not the plot
    let _ = register_font("sans-serif", FontStyle::Normal, FONT);
}

/// One curve: a legend label and its points.
pub struct Series<'a> {
    /// The legend.
    pub label: &'a str,
    /// `(x, y)` points.
    pub points: Vec<(f64, f64)>,
}

/// A line plot with a title, axis labels (with units) and a legend, to `path` (PNG, 1000 x 600).
pub fn line_plot(
    path: &std::path::Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<(), CliError> {
    register();
    let err = |e: String| CliError::Output(format!("{}: {e}", path.display()));
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for s in series {
        for &(x, y) in &s.points {
            if x.is_finite() && y.is_finite() && (!log_y || y > 0.0) {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
    }
    if !(x0.is_finite() && y0.is_finite()) {
        return Err(err("nothing finite to plot".into()));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let colors = [
        BLUE,
        RED,
        GREEN,
        MAGENTA,
        CYAN,
        BLACK,
        RGBColor(255, 140, 0),
    ];
    let y_fmt = |v: &f64| {
        if log_y {
            format!("{v:.0e}")
        } else {
            format!("{v:.3}")
        }
    };
    macro_rules! draw {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .y_label_formatter(&y_fmt)
                .label_style(("sans-serif", 16))
                .draw()
                .map_err(|e| err(e.to_string()))?;
            for (i, s) in series.iter().enumerate() {
                let c = colors[i % colors.len()];
                chart
                    .draw_series(LineSeries::new(
                        s.points.iter().copied().filter(|(x, y)| {
                            x.is_finite() && y.is_finite() && (!log_y || *y > 0.0)
                        }),
                        c.stroke_width(2),
                    ))
                    .map_err(|e| err(e.to_string()))?
                    .label(s.label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(|e| err(e.to_string()))?;
        }};
    }
    let mut builder = ChartBuilder::on(&root);
    builder
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(80);
    if log_y {
        draw!(
            builder
                .build_cartesian_2d(x0..x1, (y0..y1 * 1.05).log_scale())
                .map_err(|e| err(e.to_string()))?
        );
    } else {
        let pad = 0.05 * (y1 - y0);
        draw!(
            builder
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                .map_err(|e| err(e.to_string()))?
        );
    }
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
