//! `lidarpose`: the command line of lidarpose.
//!
//! * `lidarpose simulate`: one simulated sequence (KITTI folder, TUM poses, MCAP, and
//!   optionally the training tensors and pictures);
//! * `lidarpose dataset`: the training dataset (120 trajectories by default, split by
//!   terrain seed), in parallel;
//! * `lidarpose render`: the README pictures of terrains and scans.

mod demo;
mod replay;

use clap::{Args, Parser, Subcommand};
use lidarpose_core::{Normalization, ProjectionConfig};
use lidarpose_std::sim::dataset::{self, DatasetConfig};
use lidarpose_std::sim::sequence::{run_sequence, SequenceOutputs};
use lidarpose_std::sim::terrain::{load_heightmap, HeightmapScale};
use lidarpose_std::sim::{render, Scenario, Surface, Terrain};
use lidarpose_verify::args::ScenarioArg;
use std::path::PathBuf;
use std::process::ExitCode;

// The frame arena serves the engine's per-frame allocations, as in the C library.
#[global_allocator]
static ALLOCATOR: lidarpose_core::engine::arena::FrameArena<std::alloc::System> =
    lidarpose_core::engine::arena::FrameArena::new(std::alloc::System);

#[derive(Parser)]
#[command(
    name = "lidarpose",
    version,
    about = "LiDAR relative pose estimation for planetary landers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: a simulated lunar descent through the shipped flight model, with its
    /// metrics, latency, MCAP, TUM and plot (README).
    Demo(demo::DemoArgs),
    /// Recorded scans (MCAP, KITTI folder, cloud files) through the engine: poses, MCAP,
    /// metrics against ground truth.
    Replay(replay::ReplayArgs),
    /// Simulate one sequence.
    Simulate(SimulateArgs),
    /// Generate the training dataset.
    Dataset(DatasetArgs),
    /// Write the README pictures (terrains, one scan of each sensor).
    Render {
        /// Output folder.
        #[arg(long, default_value = "out/pictures")]
        out: PathBuf,
    },
}

#[derive(Args)]
struct SimulateArgs {
    /// Scenario.
    #[arg(long, value_enum, default_value = "lunar-descent")]
    scenario: ScenarioArg,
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
    /// Put the drone's mock-up inside a seeded flight arena (walls, crates, tripods).
    #[arg(long)]
    arena: bool,
    /// Also write the training tensors (the scenario's default projection, or the flags).
    #[arg(long)]
    tensors: bool,
    #[command(flatten)]
    projection: ProjectionArgs,
}

#[derive(Args)]
struct DatasetArgs {
    /// Output folder (sequences already in it are never overwritten: the run stops).
    #[arg(long, default_value = "out/dataset")]
    out: PathBuf,
    /// Trajectories in all, half per scenario.
    #[arg(long, default_value_t = 120)]
    trajectories: usize,
    /// Only this scenario's sequences (`lunar-descent` or `drone-mockup`), the same ones the
    /// full dataset holds.
    #[arg(long, value_enum)]
    scenario: Option<ScenarioArg>,
    /// Trajectories per terrain.
    #[arg(long, default_value_t = 3)]
    per_terrain: usize,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Also write the KITTI folders.
    #[arg(long)]
    kitti: bool,
    /// Also write the MCAP recordings.
    #[arg(long)]
    mcap: bool,
    /// Fly the drone's mock-up inside a seeded flight arena (walls, crates, tripods) instead
    /// of on the open floor.
    #[arg(long)]
    arena: bool,
    #[command(flatten)]
    projection: ProjectionArgs,
}

/// Overrides of the training projection (all of them, or none: the scenario defaults).
#[derive(Args)]
struct ProjectionArgs {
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
    fn apply(&self, base: ProjectionConfig) -> ProjectionConfig {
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

    fn any(&self) -> bool {
        self.plane_h.is_some()
            || self.plane_w.is_some()
            || self.depth_cells.is_some()
            || self.qf.is_some()
            || self.range_scaled.is_some()
            || self.centre.is_some()
    }
}

pub(crate) use lidarpose_verify::args::progress_bar as bar;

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

/// `--arena` applies to the drone-mockup scenario's generated mock-up only: asked for with
/// `--dem` or for lunar-descent alone it is refused rather than silently ignored. With no
/// scenario (a dataset of both) it applies to the drone sequences.
fn check_arena(arena: bool, scenario: Option<Scenario>, dem: bool) -> Result<(), String> {
    if arena && (dem || scenario == Some(Scenario::LunarDescent)) {
        return Err(
            "--arena puts the drone-mockup scenario's generated mock-up in a room; it does not \
             apply to --dem or to lunar-descent"
                .into(),
        );
    }
    Ok(())
}

fn simulate(args: SimulateArgs) -> Result<(), String> {
    let scenario: Scenario = args.scenario.into();
    let projection = args.projection.apply(dataset::default_projection(scenario));
    projection
        .validate()
        .map_err(|e| format!("projection: {e}"))?;
    check_arena(args.arena, Some(scenario), args.dem.is_some())?;
    let terrain = match &args.dem {
        Some(path) => real_terrain(path, args.dem_mpp, args.dem_vscale)?,
        None => {
            eprintln!(
                "generating the {} terrain (seed {})",
                scenario.name(),
                args.terrain_seed
            );
            dataset::terrain_in(scenario, args.terrain_seed, args.arena)
                .ok_or("terrain generation failed")?
        }
    };
    let trajectory = dataset::flight(scenario, args.seed, &terrain);
    let outputs = SequenceOutputs {
        kitti: true,
        tum: true,
        mcap: !args.no_mcap,
        tensors: args.tensors.then_some(projection),
    };
    let frames = (trajectory.duration() * dataset::default_sensor(scenario).rate_hz()) as u64;
    let pb = bar(frames, "simulate");
    let summary = run_sequence(
        &terrain,
        dataset::default_sensor(scenario),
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

fn make_dataset(args: DatasetArgs) -> Result<(), String> {
    if let Some(jobs) = args.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build_global()
            .map_err(|e| e.to_string())?;
    }
    check_arena(args.arena, args.scenario.map(Scenario::from), false)?;
    let cfg = DatasetConfig {
        trajectories: args.trajectories,
        per_terrain: args.per_terrain,
        seed: args.seed,
        only: args.scenario.map(Scenario::from),
        arena: args.arena,
        ..DatasetConfig::default()
    };
    let outputs = SequenceOutputs {
        kitti: args.kitti,
        tum: true,
        mcap: args.mcap,
        tensors: Some(ProjectionConfig::default()),
    };
    // Overrides apply on top of the default of the drone scenario if given.
    let projection = args.projection.any().then(|| {
        args.projection
            .apply(dataset::default_projection(Scenario::DroneMockup))
    });
    if let Some(p) = projection {
        p.validate().map_err(|e| format!("projection: {e}"))?;
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let pb = bar(cfg.trajectories as u64, "dataset");
    let started = std::time::Instant::now();
    let index = dataset::run_dataset(&cfg, &args.out, &outputs, projection, |done, _| {
        pb.set_position(done as u64)
    })
    .map_err(|e| e.to_string())?;
    pb.finish();
    let pairs: usize = index.iter().map(|e| e.summary.pairs).sum();
    println!(
        "{} sequences, {pairs} training pairs in {:.1} s; index at {}",
        index.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("index.json").display()
    );
    Ok(())
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Demo(args) => demo::demo(args),
        Command::Replay(args) => replay::replay(args),
        Command::Simulate(args) => simulate(args),
        Command::Dataset(args) => make_dataset(args),
        Command::Render { out } => render::readme_pictures(&out)
            .map(|paths| paths.iter().for_each(|p| println!("wrote {}", p.display())))
            .map_err(|e| e.to_string()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lidarpose: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{check_arena, parse_centre, Scenario};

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
    fn the_arena_is_refused_where_it_would_be_ignored() {
        let drone = Some(Scenario::DroneMockup);
        let lunar = Some(Scenario::LunarDescent);
        assert_eq!(check_arena(true, drone, false), Ok(()));
        assert_eq!(check_arena(true, None, false), Ok(()));
        assert_eq!(check_arena(false, lunar, true), Ok(()));
        for (scenario, dem) in [(lunar, false), (drone, true), (None, true)] {
            let err = check_arena(true, scenario, dem).expect_err("refused");
            assert!(err.contains("--arena"), "{err}");
        }
    }
}
