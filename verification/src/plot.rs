//! PNG plots (plotters) of estimates against ground truth: the path in the W x–y plane (plan
//! view), the W z coordinate against time (for a descent, the boresight of the first scan is
//! W's z: altitude) and the position error against time; and the per-frame roll, pitch and
//! yaw errors of Table 7 against time.
//!
//! Text is drawn with the first TrueType font found in the usual system places (DejaVu,
//! Liberation, FreeFont: Debian's `fonts-dejavu-core`). Without one the plot is still made,
//! without text, and [`TrajectoryPlot::text`] says so.

use crate::accuracy::{rpy_errors_deg, Trajectory};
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
type Line = (Vec<(f64, f64)>, RGBColor, String);

/// The estimates' colours, in order (ground truth is black).
const COLOURS: [RGBColor; 4] = [RED, BLUE, RGBColor(0, 150, 0), MAGENTA];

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

/// Draws panels side by side into a `width` × 500 PNG at `path`, each with its lines.
fn draw_panels(
    path: &Path,
    title: &str,
    panels: Vec<(Panel, Vec<Line>)>,
) -> Result<TrajectoryPlot, PlotError> {
    let err = |e: &dyn std::fmt::Display| PlotError {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let text = font();
    let width = 500 * panels.len() as u32;
    let root = BitMapBackend::new(path, (width, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = if text {
        root.titled(title, ("sans-serif", 22))
            .map_err(|e| err(&e))?
    } else {
        root
    };
    let areas = root.split_evenly((1, panels.len()));
    for (area, (spec, series)) in areas.iter().zip(panels) {
        let mut builder = ChartBuilder::on(area);
        builder.margin(12);
        if text {
            builder.x_label_area_size(40).y_label_area_size(60);
        }
        let mut chart = builder
            .build_cartesian_2d(spec.x.0..spec.x.1, spec.y.0..spec.y.1)
            .map_err(|e| err(&e))?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc(spec.x_label).y_desc(spec.y_label);
        } else {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw().map_err(|e| err(&e))?;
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

/// Draws `est` (red) against `gt` (black) into a 1500 × 500 PNG at `path`.
pub fn trajectory_png(
    path: &Path,
    title: &str,
    est: &Trajectory,
    gt: &Trajectory,
) -> Result<TrajectoryPlot, PlotError> {
    trajectories_png(path, title, gt, &[("estimate", est)])
}

/// Draws each labelled estimate (red, blue, green, magenta) against `gt` (black): plan
/// view, altitude against time, position error against time. Estimates and ground truth
/// are associated already (the same frames).
pub fn trajectories_png(
    path: &Path,
    title: &str,
    gt: &Trajectory,
    ests: &[(&str, &Trajectory)],
) -> Result<TrajectoryPlot, PlotError> {
    let xyz = |t: &Trajectory, i: usize| -> Vec<f64> {
        t.poses.iter().map(|p| p.translation.vector[i]).collect()
    };
    let t0 = gt.stamps.first().copied().unwrap_or(0.0);
    let times = |t: &Trajectory| -> Vec<f64> { t.stamps.iter().map(|s| s - t0).collect() };
    let all = |i: usize| -> Vec<f64> {
        let mut v = xyz(gt, i);
        for (_, e) in ests {
            v.extend(xyz(e, i));
        }
        v
    };
    let errors = |e: &Trajectory| -> Vec<f64> {
        e.poses
            .iter()
            .zip(&gt.poses)
            .map(|(a, b)| (a.translation.vector - b.translation.vector).norm())
            .collect()
    };
    let labelled = |f: &dyn Fn(&Trajectory) -> Vec<(f64, f64)>, with_gt: bool| -> Vec<Line> {
        let mut lines = Vec::new();
        if with_gt {
            lines.push((f(gt), BLACK, "ground truth".to_string()));
        }
        for (k, (label, e)) in ests.iter().enumerate() {
            lines.push((f(e), COLOURS[k % COLOURS.len()], label.to_string()));
        }
        lines
    };
    let err_all: Vec<f64> = ests
        .iter()
        .flat_map(|(_, e)| errors(e))
        .chain([0.0])
        .collect();
    let panels = vec![
        (
            Panel {
                x_label: "W x (m)",
                y_label: "W y (m)",
                x: extent(all(0).into_iter()),
                y: extent(all(1).into_iter()),
            },
            labelled(&|t| xyz(t, 0).into_iter().zip(xyz(t, 1)).collect(), true),
        ),
        (
            Panel {
                x_label: "time (s)",
                y_label: "W z (m)",
                x: extent(times(gt).into_iter()),
                y: extent(all(2).into_iter()),
            },
            labelled(&|t| times(t).into_iter().zip(xyz(t, 2)).collect(), true),
        ),
        (
            Panel {
                x_label: "time (s)",
                y_label: "|position error| (m)",
                x: extent(times(gt).into_iter()),
                y: extent(err_all.into_iter()),
            },
            labelled(&|t| times(t).into_iter().zip(errors(t)).collect(), false),
        ),
    ];
    draw_panels(path, title, panels)
}

/// Draws each labelled estimate's per-frame roll, pitch and yaw errors (Table 7's, degrees)
/// against time, one panel per axis.
pub fn angle_errors_png(
    path: &Path,
    title: &str,
    gt: &Trajectory,
    ests: &[(&str, &Trajectory)],
) -> Result<TrajectoryPlot, PlotError> {
    let t0 = gt.stamps.first().copied().unwrap_or(0.0);
    let per: Vec<Vec<[f64; 3]>> = ests.iter().map(|(_, e)| rpy_errors_deg(e, gt)).collect();
    let times: Vec<f64> = gt.stamps.iter().skip(1).map(|s| s - t0).collect();
    let names = ["roll error (°)", "pitch error (°)", "yaw error (°)"];
    let panels = (0..3)
        .map(|axis| {
            let values = per.iter().flat_map(|p| p.iter().map(move |e| e[axis]));
            let lines = per
                .iter()
                .zip(ests)
                .enumerate()
                .map(|(k, (p, (label, _)))| {
                    (
                        times
                            .iter()
                            .copied()
                            .zip(p.iter().map(|e| e[axis]))
                            .collect(),
                        COLOURS[k % COLOURS.len()],
                        label.to_string(),
                    )
                })
                .collect();
            (
                Panel {
                    x_label: "time (s)",
                    y_label: names[axis],
                    x: extent(times.iter().copied()),
                    y: extent(values.chain([0.0])),
                },
                lines,
            )
        })
        .collect();
    draw_panels(path, title, panels)
}
