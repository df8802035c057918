//! PNG plots (plotters) of estimates against ground truth: the path seen from above (plan
//! view, equal scales on both axes), the altitude against time and the position error
//! against time; and the per-frame roll, pitch and yaw errors of Table 7 against time.
//!
//! Poses are `W_T_L` with W = L(0), the first scan's sensor frame, which a descent sees tilted
//! (the flash LiDAR's boresight, W's z, points down). The path panels are drawn in the
//! landing-site frame instead (z up, its origin on the ground at the site,
//! [`crate::run::site_frame`]): estimate and ground truth both go through the same
//! `Site_T_W`, so x–y is the plan view and z the altitude above the site.
//!
//! Text is drawn with the first TrueType font found in the usual system places (DejaVu,
//! Liberation, FreeFont: Debian's `fonts-dejavu-core`). Without one the plot is still made,
//! without text, and [`TrajectoryPlot::text`] says so.

use crate::accuracy::{rpy_errors_deg, PoseTrack};
use nalgebra::Isometry3;
use plotters::coord::Shift;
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

/// One panel: axis labels and ranges, and whether a metre is as long on both axes.
struct Panel {
    x_label: &'static str,
    y_label: &'static str,
    x: (f64, f64),
    y: (f64, f64),
    equal: bool,
}

/// Chart margin and label areas, pixels.
const MARGIN: u32 = 12;
const X_LABEL_AREA: u32 = 40;
const Y_LABEL_AREA: u32 = 60;

/// `x` and `y` widened about their centres so that one unit takes as many pixels on both
/// axes of a `w` × `h` plotting area.
fn equal_scales(x: (f64, f64), y: (f64, f64), w: u32, h: u32) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(w.max(1)), f64::from(h.max(1)));
    let per_pixel = ((x.1 - x.0) / w).max((y.1 - y.0) / h);
    let widen = |(lo, hi): (f64, f64), pixels: f64| {
        let (mid, half) = (0.5 * (lo + hi), 0.5 * per_pixel * pixels);
        (mid - half, mid + half)
    };
    (widen(x, w), widen(y, h))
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

/// The corner whose quarter of the `x` × `y` ranges holds the fewest points of `series`
/// (the first of upper right, upper left, lower right, lower left on ties): where the legend
/// hides least of a plan view.
fn emptiest_corner(series: &[Line], x: (f64, f64), y: (f64, f64)) -> SeriesLabelPosition {
    let (mid_x, mid_y) = (0.5 * (x.0 + x.1), 0.5 * (y.0 + y.1));
    let mut counts = [0usize; 4];
    for &(px, py) in series.iter().flat_map(|(points, _, _)| points) {
        counts[usize::from(px < mid_x) + 2 * usize::from(py < mid_y)] += 1;
    }
    let corners = [
        SeriesLabelPosition::UpperRight,
        SeriesLabelPosition::UpperLeft,
        SeriesLabelPosition::LowerRight,
        SeriesLabelPosition::LowerLeft,
    ];
    let best = (0..4).min_by_key(|&i| counts[i]).unwrap_or(0);
    corners[best].clone()
}

/// Draws one panel into `area`, with labels and legend when `text`.
fn draw_panel(
    area: &DrawingArea<BitMapBackend<'_>, Shift>,
    spec: &Panel,
    series: Vec<Line>,
    text: bool,
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let mut builder = ChartBuilder::on(area);
    builder.margin(MARGIN);
    let labels = if text {
        builder
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        (Y_LABEL_AREA, X_LABEL_AREA)
    } else {
        (0, 0)
    };
    let (x, y) = if spec.equal {
        let (w, h) = area.dim_in_pixel();
        let plot = |side: u32, label: u32| side.saturating_sub(2 * MARGIN + label);
        equal_scales(spec.x, spec.y, plot(w, labels.0), plot(h, labels.1))
    } else {
        (spec.x, spec.y)
    };
    let mut chart = builder
        .build_cartesian_2d(x.0..x.1, y.0..y.1)
        .map_err(|e| err(&e))?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc(spec.x_label).y_desc(spec.y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw().map_err(|e| err(&e))?;
    let corner = spec.equal.then(|| emptiest_corner(&series, x, y));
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
        let mut legend = chart.configure_series_labels();
        if let Some(corner) = corner {
            legend.position(corner);
        }
        legend
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    Ok(())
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
        draw_panel(area, &spec, series, text).map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(TrajectoryPlot { text })
}

/// Draws `est` (red) against `gt` (black) into a 1500 × 500 PNG at `path`, in the
/// landing-site frame `site_t_w` (`Site_T_W`).
pub fn trajectory_png(
    path: &Path,
    title: &str,
    est: &PoseTrack,
    gt: &PoseTrack,
    site_t_w: &Isometry3<f64>,
) -> Result<TrajectoryPlot, PlotError> {
    trajectories_png(path, title, gt, &[("estimate", est)], site_t_w)
}

/// Draws each labelled estimate (red, blue, green, magenta) against `gt` (black): plan
/// view, altitude above the site against time, position error against time, positions
/// taken to the landing-site frame by `site_t_w` (`Site_T_W`). Estimates and ground truth
/// are associated already (the same frames).
pub fn trajectories_png(
    path: &Path,
    title: &str,
    gt: &PoseTrack,
    ests: &[(&str, &PoseTrack)],
    site_t_w: &Isometry3<f64>,
) -> Result<TrajectoryPlot, PlotError> {
    let xyz = |t: &PoseTrack, i: usize| -> Vec<f64> {
        t.poses
            .iter()
            .map(|p| (site_t_w * p).translation.vector[i])
            .collect()
    };
    let t0 = gt.stamps.first().copied().unwrap_or(0.0);
    let times = |t: &PoseTrack| -> Vec<f64> { t.stamps.iter().map(|s| s - t0).collect() };
    let all = |i: usize| -> Vec<f64> {
        let mut v = xyz(gt, i);
        for (_, e) in ests {
            v.extend(xyz(e, i));
        }
        v
    };
    let errors = |e: &PoseTrack| -> Vec<f64> {
        e.poses
            .iter()
            .zip(&gt.poses)
            .map(|(a, b)| (a.translation.vector - b.translation.vector).norm())
            .collect()
    };
    let labelled = |f: &dyn Fn(&PoseTrack) -> Vec<(f64, f64)>, with_gt: bool| -> Vec<Line> {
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
                x_label: "site frame x (m)",
                y_label: "site frame y (m)",
                x: extent(all(0).into_iter()),
                y: extent(all(1).into_iter()),
                equal: true,
            },
            labelled(&|t| xyz(t, 0).into_iter().zip(xyz(t, 1)).collect(), true),
        ),
        (
            Panel {
                x_label: "time (s)",
                y_label: "altitude above the site (m)",
                x: extent(times(gt).into_iter()),
                y: extent(all(2).into_iter()),
                equal: false,
            },
            labelled(&|t| times(t).into_iter().zip(xyz(t, 2)).collect(), true),
        ),
        (
            Panel {
                x_label: "time (s)",
                y_label: "|position error| (m)",
                x: extent(times(gt).into_iter()),
                y: extent(err_all.into_iter()),
                equal: false,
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
    gt: &PoseTrack,
    ests: &[(&str, &PoseTrack)],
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
                    equal: false,
                },
                lines,
            )
        })
        .collect();
    draw_panels(path, title, panels)
}

#[cfg(test)]
mod tests {
    use super::equal_scales;

    #[test]
    fn equal_scales_give_a_metre_the_same_pixels_on_both_axes() {
        // 100 m by 4 m into 400 × 200 pixels: 0.25 m per pixel on both, the centres kept.
        let (x, y) = equal_scales((0.0, 100.0), (-2.0, 2.0), 400, 200);
        assert_eq!(x, (0.0, 100.0));
        assert_eq!(y, (-25.0, 25.0));
        let (x, y) = equal_scales((10.0, 12.0), (0.0, 100.0), 400, 200);
        assert_eq!(((x.1 - x.0) / 400.0, (y.1 - y.0) / 200.0), (0.5, 0.5));
        assert_eq!(0.5 * (x.0 + x.1), 11.0);
    }
}
