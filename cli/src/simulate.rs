//! `lidarpose simulate`: one simulated sequence (KITTI folder, TUM poses, MCAP, and
//! optionally the training tensors and pictures).

use crate::common::{check_room, ProjectionArgs};
use clap::Args;
use lidarpose_std::sim::scenario::{default_sensor, flight, terrain_in};
use lidarpose_std::sim::sequence::{run_sequence, SequenceOutputs};
use lidarpose_std::sim::terrain::{load_heightmap, HeightmapScale};
use lidarpose_std::sim::{Scenario, Surface, Terrain};
use lidarpose_verify::progress::bar;
use std::path::PathBuf;

/// Options of `lidarpose simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    /// Scenario: `lunar-descent` or `drone-mockup`.
    #[arg(long, default_value = "lunar-descent")]
    scenario: Scenario,
    /// Terrain seed.
    #[arg(long, default_value_t = 1)]
    terrain_seed: u64,
    /// Trajectory and noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output folder (must not hold a sequence already).
    #[arg(long, default_value = "out/sim")]
    out: PathBuf,
    /// Fly over a real heightmap (16-bit PNG or GeoTIFF) instead of a generated terrain;
    /// it is centred on the landing site.
    #[arg(long)]
    dem: Option<PathBuf>,
    /// Heightmap ground sample distance, metres per pixel.
    #[arg(long, default_value_t = 1.0)]
    dem_mpp: f64,
    /// Heightmap vertical scale, metres per sample unit.
    #[arg(long, default_value_t = 1.0)]
    dem_vscale: f64,
    /// Skip the MCAP recording.
    #[arg(long)]
    no_mcap: bool,
    /// Put the drone's mock-up inside a seeded flight room (walls, crates, tripods).
    #[arg(long, alias = "arena")]
    room: bool,
    /// Also write the training tensors (the scenario's default projection, or the flags).
    #[arg(long)]
    tensors: bool,
    #[command(flatten)]
    projection: ProjectionArgs,
}

/// A single-level terrain from a heightmap, centred on the landing site.
fn real_terrain(path: &std::path::Path, mpp: f64, vscale: f64) -> Result<Terrain, String> {
    eprintln!("loading {}", path.display());
    let unit = HeightmapScale {
        metres_per_pixel: mpp,
        vertical_scale: vscale,
        vertical_offset: 0.0,
        origin: [0.0; 2],
    };
    let probe = load_heightmap(path, unit).map_err(|e| e.to_string())?;
    let [x0, x1, y0, y1] = probe.bounds();
    let centred = HeightmapScale {
        origin: [-(x1 - x0) / 2.0, -(y1 - y0) / 2.0],
        ..unit
    };
    let dem = load_heightmap(path, centred).map_err(|e| e.to_string())?;
    Terrain::new(vec![Surface::new(dem)]).ok_or_else(|| "empty terrain".to_string())
}

/// Runs `lidarpose simulate`.
pub fn simulate(args: SimulateArgs) -> Result<(), String> {
    let scenario = args.scenario;
    let projection = args.projection.apply(scenario.profile().projection());
    projection
        .validate()
        .map_err(|e| format!("projection: {e}"))?;
    check_room(args.room, Some(scenario), args.dem.is_some())?;
    let terrain = match &args.dem {
        Some(path) => real_terrain(path, args.dem_mpp, args.dem_vscale)?,
        None => {
            eprintln!(
                "generating the {} terrain (seed {})",
                scenario.name(),
                args.terrain_seed
            );
            terrain_in(scenario, args.terrain_seed, args.room).ok_or("terrain generation failed")?
        }
    };
    let trajectory = flight(scenario, args.seed, &terrain);
    let outputs = SequenceOutputs {
        kitti: true,
        tum: true,
        mcap: !args.no_mcap,
        tensors: args.tensors.then_some(projection),
        align: args
            .tensors
            .then(|| {
                lidarpose_std::sim::dataset::projection_alignment(scenario.profile(), projection)
            })
            .flatten(),
    };
    let frames = (trajectory.duration() * default_sensor(scenario).rate_hz()) as u64;
    let pb = bar(frames, "simulate");
    let summary = run_sequence(
        &terrain,
        default_sensor(scenario),
        &trajectory,
        args.seed,
        &args.out,
        &outputs,
        |k, _| pb.set_position(k as u64),
    )
    .map_err(|e| e.to_string())?;
    pb.finish();
    println!(
        "{}",
        serde_json::to_string_pretty(&summary).unwrap_or_default()
    );
    println!("wrote {}", args.out.display());
    Ok(())
}
