//! The progress bar of every long job (campaigns, reports, the demo, datasets, replays): one
//! style for the `lidarpose` and `lidarpose-verify` binaries.

use indicatif::{ProgressBar, ProgressStyle};

/// A progress bar of `len` steps named `what` (indicatif draws it only on a terminal).
pub fn bar(len: u64, what: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(&format!(
        "{what} {{bar:40}} {{pos}}/{{len}} [{{elapsed_precise}} < {{eta}}]"
    ));
    if let Ok(style) = style {
        bar.set_style(style);
    }
    bar
}
