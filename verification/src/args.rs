//! Command-line pieces shared by the `lidarpose` and `lidarpose-verify` binaries: the
//! scenario argument and the progress bar.

use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};
use lidarpose_std::sim::Scenario;

/// A scenario on the command line.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum ScenarioArg {
    /// Powered lunar descent with the flash LiDAR.
    LunarDescent,
    /// Drone over the lunar mock-up with the VLP-16.
    DroneMockup,
}

impl From<ScenarioArg> for Scenario {
    fn from(s: ScenarioArg) -> Self {
        match s {
            ScenarioArg::LunarDescent => Scenario::LunarDescent,
            ScenarioArg::DroneMockup => Scenario::DroneMockup,
        }
    }
}

/// A progress bar of `len` steps named `what` (indicatif draws it only on a terminal).
pub fn progress_bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(&format!(
        "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta}}]"
    ));
    if let Ok(style) = style {
        bar.set_style(style);
    }
    bar
}
