//! `lidarpose render`: the README pictures of terrains and scans.

use clap::Args;
use lidarpose_std::sim::render;
use std::path::PathBuf;

/// Options of `lidarpose render`.
#[derive(Args)]
pub struct RenderArgs {
    /// Output folder.
    #[arg(long, default_value = "out/pictures")]
    out: PathBuf,
}

/// Runs `lidarpose render`.
pub fn render(args: RenderArgs) -> Result<(), String> {
    let paths = render::readme_pictures(&args.out).map_err(|e| e.to_string())?;
    for p in paths {
        println!("wrote {}", p.display());
    }
    Ok(())
}
