//! PNG plots of a trajectory against ground truth (plotters): the path in the W x–y plane,
//! the W z coordinate against time (for a descent, the boresight of the first scan is W's z)
//! and the position error against time.
//!
//! Text is drawn with the first TrueType font found in the usual system places (DejaVu,
//! Liberation, FreeFont: Debian's `fonts-dejavu-core`). Without one the plot is still made,
//! without text, and [`TrajectoryPlot::text`] says so.

use crate::accuracy::Trajectory;
use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;

/// Where system fonts are looked for, in order.
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
];

/// Registers a system font as plotters' "sans-serif" once; whether one was found.
fn font() -> bool {
    static FOUND: OnceLock<bool> = OnceLock::new();
    *FOUND.get_or_init(|| {
        for path in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(path) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// What was drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TrajectoryPlot {
    /// Whether a font was found (labels and legend drawn).
    pub text: bool,
}

/// A plotting failure.
#[derive(Debug, thiserror::Error)]
#[error("plotting {path}: {reason}")]
pub struct PlotError {
    /// The PNG file.
    pub path: String,
    /// What failed.
    pub reason: String,
}

/// One panel: axis labels and ranges.
struct Panel {
    x_label: &'static str,
    y_label: &'static str,
    x: (f64, f64),
    y: (f64, f64),
}

/// One line: points, colour, legend label.
type Line = (Vec<(f64, f64)>, RGBColor, &'static str);

fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    (lo - pad, hi + pad)
}

/// Draws `est` (red) against `gt` (black) into a 1500 × 500 PNG at `path`.
pub fn trajectory_png(
    path: &Path,
    title: &str,
    est: &Trajectory,
    gt: &Trajectory,
) -> Result<TrajectoryPlot, PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let text = font();
    let root = BitMapBackend::new(path, (1500, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = if text {
        root.titled(title, ("sans-serif", 22))
            .map_err(|e| err(&e))?
    } else {
        root
    };
    let panels = root.split_evenly((1, 3));
    let xyz = |t: &Trajectory, i: usize| -> Vec<f64> {
        t.poses.iter().map(|p| p.translation.vector[i]).collect()
    };
    let t0 = gt.stamps.first().copied().unwrap_or(0.0);
    let times = |t: &Trajectory| -> Vec<f64> { t.stamps.iter().map(|s| s - t0).collect() };
    let both = |i: usize| xyz(est, i).into_iter().chain(xyz(gt, i));

    // The three panels: (x label, y label, x data, y data) per trajectory.
    let errors: Vec<f64> = est
        .poses
        .iter()
        .zip(&gt.poses)
        .map(|(e, g)| (e.translation.vector - g.translation.vector).norm())
        .collect();
    let specs = [
        Panel {
            x_label: "W x (m)",
            y_label: "W y (m)",
            x: extent(both(0)),
            y: extent(both(1)),
        },
        Panel {
            x_label: "time (s)",
            y_label: "W z (m)",
            x: extent(times(gt).into_iter()),
            y: extent(both(2)),
        },
        Panel {
            x_label: "time (s)",
            y_label: "|position error| (m)",
            x: extent(times(gt).into_iter()),
            y: extent(errors.iter().copied().chain([0.0])),
        },
    ];
    for (k, (panel, spec)) in panels.iter().zip(specs).enumerate() {
        let (xl, yl, xr, yr) = (spec.x_label, spec.y_label, spec.x, spec.y);
        let mut builder = ChartBuilder::on(panel);
        builder.margin(12);
        if text {
            builder.x_label_area_size(40).y_label_area_size(60);
        }
        let mut chart = builder
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| err(&e))?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(xl).y_desc(yl);
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| err(&e))?;
        let series: Vec<Line> = match k {
            0 => vec![
                (
                    xyz(gt, 0).into_iter().zip(xyz(gt, 1)).collect(),
                    BLACK,
                    "ground truth",
                ),
                (
                    xyz(est, 0).into_iter().zip(xyz(est, 1)).collect(),
                    RED,
                    "estimate",
                ),
            ],
            1 => vec![
                (
                    times(gt).into_iter().zip(xyz(gt, 2)).collect(),
                    BLACK,
                    "ground truth",
                ),
                (
                    times(est).into_iter().zip(xyz(est, 2)).collect(),
                    RED,
                    "estimate",
                ),
            ],
            _ => vec![(
                times(est).into_iter().zip(errors.iter().copied()).collect(),
                RED,
                "error",
            )],
        };
        for (points, color, label) in series {
            let drawn = chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(|e| err(&e))?;
            if text {
                drawn
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        if text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| err(&e))?;
        }
    }
    root.present().map_err(|e| err(&e))?;
    Ok(TrajectoryPlot { text })
}
