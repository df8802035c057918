//! `lidarpose-verify golden`: every shipped model against its onnxruntime goldens.

use crate::{write_json, Failure};
use clap::Args;
use lidarpose_verify::golden::{self, ModelReport};
use std::path::{Path, PathBuf};

/// Options of `golden`.
#[derive(Args)]
pub struct GoldenArgs {
    /// Also write the reports as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Prints one row per model and output: the worst element and the verdict.
fn print_table(reports: &[ModelReport]) {
    println!("| model | frames | elements | output | worst |d| | worst excess over tolerance | at frame, index | tract | onnxruntime | result |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in reports {
        for w in &r.worst {
            println!(
                "| {} | {} | {} | {} | {:.3e} | {:.3e} | {}, {} | {} | {} | {} |",
                r.model,
                r.frames,
                r.elements,
                w.output,
                w.abs_diff,
                w.excess,
                w.frame,
                w.index,
                w.tract,
                w.golden,
                if w.excess <= 0.0 { "pass" } else { "FAIL" }
            );
        }
    }
}

/// Runs `golden`.
pub fn run(models: &Path, args: GoldenArgs) -> Result<(), Failure> {
    let reports = golden::check_all(models).map_err(|e| Failure::Check(format!("golden: {e}")))?;
    print_table(&reports);
    let failed: Vec<String> = reports
        .iter()
        .filter(|r| !r.pass())
        .map(|r| r.model.clone())
        .collect();
    if let Some(path) = args.json {
        write_json(&path, &reports)?;
    }
    if failed.is_empty() {
        println!(
            "golden: {} models pass (f32: 1e-5 abs + 1e-6 rel)",
            reports.len()
        );
        Ok(())
    } else {
        Err(Failure::Check(format!(
            "golden: FAIL: {}",
            failed.join(", ")
        )))
    }
}
