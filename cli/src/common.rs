//! What the subcommands share: the scenario argument, the projection overrides, the `--room`
//! check and where the shipped models are (the progress bar is `lidarpose_verify::progress`).

use clap::Args;
use lidarpose_core::{Normalization, ProjectionConfig};
use lidarpose_std::sim::Scenario;
use std::path::PathBuf;

/// A shipped model file (a name under models/), from the build's source tree, or
/// `models/` under the working directory.
pub fn shipped_model(name: &str) -> PathBuf {
    let built = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name);
    if built.exists() {
        built
    } else {
        PathBuf::from("models").join(name)
    }
}

/// Overrides of the training projection (all of them, or none: the scenario defaults).
#[derive(Args)]
pub struct ProjectionArgs {
    /// Plane height H.
    #[arg(long)]
    plane_h: Option<usize>,
    /// Plane width W.
    #[arg(long)]
    plane_w: Option<usize>,
    /// Depth cells D.
    #[arg(long)]
    depth_cells: Option<usize>,
    /// Quantization q_f.
    #[arg(long)]
    qf: Option<f32>,
    /// Normalization: metric, or range-scaled with this hysteresis.
    #[arg(long)]
    range_scaled: Option<f32>,
    /// Window centre, "x,y,z" (metres, or units of the range scale).
    #[arg(long, value_parser = parse_centre, allow_hyphen_values = true)]
    centre: Option<[f32; 3]>,
}

/// Parses a window centre written "x,y,z".
fn parse_centre(text: &str) -> Result<[f32; 3], String> {
    let values = text
        .split(',')
        .map(|v| v.trim().parse::<f32>())
        .collect::<Result<Vec<f32>, _>>()
        .map_err(|e| format!("\"{text}\": {e}"))?;
    match values[..] {
        [x, y, z] if values.iter().all(|v| v.is_finite()) => Ok([x, y, z]),
        _ => Err(format!(
            "\"{text}\": a centre is three finite numbers, \"x,y,z\""
        )),
    }
}

impl ProjectionArgs {
    pub fn apply(&self, base: ProjectionConfig) -> ProjectionConfig {
        let mut cfg = base;
        if let Some(h) = self.plane_h {
            cfg.plane_h = h;
        }
        if let Some(w) = self.plane_w {
            cfg.plane_w = w;
        }
        if let Some(d) = self.depth_cells {
            cfg.depth_cells = d;
        }
        if let Some(q) = self.qf {
            cfg.q_f = q;
        }
        if let Some(h) = self.range_scaled {
            cfg.normalization = Normalization::RangeScaled { hysteresis: h };
        }
        if let Some(c) = self.centre {
            cfg.centre = c;
        }
        cfg
    }

    pub fn any(&self) -> bool {
        self.plane_h.is_some()
            || self.plane_w.is_some()
            || self.depth_cells.is_some()
            || self.qf.is_some()
            || self.range_scaled.is_some()
            || self.centre.is_some()
    }
}

/// `--room` applies to the drone-mockup scenario's generated mock-up only: asked for with
/// `--dem` or for lunar-descent alone it is refused rather than silently ignored. With no
/// scenario (a dataset of both) it applies to the drone sequences.
pub fn check_room(room: bool, scenario: Option<Scenario>, dem: bool) -> Result<(), String> {
    if room && (dem || scenario == Some(Scenario::LunarDescent)) {
        return Err(
            "--room puts the drone-mockup scenario's generated mock-up in a room; it does not \
             apply to --dem or to lunar-descent"
                .into(),
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{check_room, parse_centre, Scenario};

    #[test]
    fn a_centre_is_three_comma_separated_numbers() {
        assert_eq!(parse_centre("1.4,0,0"), Ok([1.4, 0.0, 0.0]));
        assert_eq!(parse_centre("-1, 2.5 ,-0.25"), Ok([-1.0, 2.5, -0.25]));
        for bad in ["1,2", "1,2,3,4", "1,x,3", "", "1,NaN,3", "inf,0,0"] {
            let err = parse_centre(bad).expect_err(bad);
            assert!(err.contains(bad), "{bad}: {err}");
        }
    }

    #[test]
    fn the_room_is_refused_where_it_would_be_ignored() {
        let drone = Some(Scenario::DroneMockup);
        let lunar = Some(Scenario::LunarDescent);
        assert_eq!(check_room(true, drone, false), Ok(()));
        assert_eq!(check_room(true, None, false), Ok(()));
        assert_eq!(check_room(false, lunar, true), Ok(()));
        for (scenario, dem) in [(lunar, false), (drone, true), (None, true)] {
            let err = check_room(true, scenario, dem).expect_err("refused");
            assert!(err.contains("--room"), "{err}");
        }
    }
}
