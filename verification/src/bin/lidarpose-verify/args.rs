//! Command-line pieces the subcommands share: the scenario and split arguments, the
//! refinement overrides and the progress bar.

use clap::{Args, ValueEnum};
use lidarpose_core::refine::{BackEnd, RefineConfig, Refinement};
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::run::{shipped_rows, RowKind, RowSpec};

/// A dataset split on the command line.
#[derive(Copy, Clone, ValueEnum)]
pub enum SplitArg {
    /// Terrains never seen in training nor used for choices.
    Test,
    /// The validation split.
    Val,
}

impl From<SplitArg> for Split {
    fn from(s: SplitArg) -> Self {
        match s {
            SplitArg::Test => Split::Test,
            SplitArg::Val => Split::Val,
        }
    }
}

/// Overrides of the shipped refinement settings (for choosing them on the validation split).
#[derive(Args, Clone, Copy)]
pub struct RefineArgs {
    /// Gauss–Newton iterations.
    #[arg(long)]
    refine_iterations: Option<u8>,
    /// Subsampling stride over the grid cells.
    #[arg(long)]
    refine_stride: Option<u16>,
    /// Huber's k, cell footprints.
    #[arg(long)]
    refine_huber: Option<f32>,
    /// Match gate, cell footprints.
    #[arg(long)]
    refine_max_distance: Option<f32>,
    /// Deskew the spinning sweeps before the refinement (`true`/`false`; rows seeded by a
    /// network only).
    #[arg(long)]
    refine_deskew: Option<bool>,
    /// Gauss–Newton steps keep only directions of normalized eigenvalue at least this.
    #[arg(long)]
    refine_remap: Option<f32>,
    /// What the newer scan registers against: `pair`, `map` or `both` (issue #19).
    #[arg(long)]
    refine_back_end: Option<BackEnd>,
    /// The local map's voxel side, metres.
    #[arg(long)]
    map_voxel: Option<f32>,
    /// The local map's table slots (a power of two).
    #[arg(long)]
    map_slots: Option<u32>,
    /// Points per voxel of the local map.
    #[arg(long)]
    map_points: Option<u8>,
    /// Frames unseen after which a voxel of the local map is evicted.
    #[arg(long)]
    map_age: Option<u32>,
    /// Range from the sensor beyond which a voxel is evicted, metres.
    #[arg(long)]
    map_range: Option<f32>,
    /// Gauss–Newton iterations against the local map.
    #[arg(long)]
    map_iterations: Option<u8>,
    /// Every n-th grid cell is added to the local map.
    #[arg(long)]
    map_insert_stride: Option<u16>,
}

impl RefineArgs {
    /// `r` with the overrides applied.
    fn patch(&self, mut r: RefineConfig) -> RefineConfig {
        if let Refinement::Projective { iterations, stride } = &mut r.mode {
            *iterations = self.refine_iterations.unwrap_or(*iterations);
            *stride = self.refine_stride.unwrap_or(*stride);
        }
        r.huber = self.refine_huber.unwrap_or(r.huber);
        r.max_distance = self.refine_max_distance.unwrap_or(r.max_distance);
        r.back_end = self.refine_back_end.unwrap_or(r.back_end);
        r.remap_eigenvalue = self.refine_remap.unwrap_or(r.remap_eigenvalue);
        let m = &mut r.map;
        m.voxel_m = self.map_voxel.unwrap_or(m.voxel_m);
        m.slots = self.map_slots.unwrap_or(m.slots);
        m.points_per_voxel = self.map_points.unwrap_or(m.points_per_voxel);
        m.max_age_frames = self.map_age.unwrap_or(m.max_age_frames);
        m.max_range_m = self.map_range.unwrap_or(m.max_range_m);
        m.iterations = self.map_iterations.unwrap_or(m.iterations);
        m.insert_stride = self.map_insert_stride.unwrap_or(m.insert_stride);
        r
    }

    /// The scenario's rows with the overrides applied.
    pub fn rows(&self, sc: Scenario) -> Vec<RowSpec> {
        self.patched(shipped_rows(sc))
    }

    /// `rows` with the overrides applied.
    pub fn patched(&self, rows: Vec<RowSpec>) -> Vec<RowSpec> {
        rows.into_iter()
            .map(|mut row| {
                row.kind = match row.kind {
                    RowKind::Network(r) => RowKind::Network(r.map(|r| {
                        let mut r = self.patch(r);
                        r.deskew = self.refine_deskew.unwrap_or(r.deskew);
                        r
                    })),
                    RowKind::Geometric(r) => RowKind::Geometric(self.patch(r)),
                };
                row
            })
            .collect()
    }
}
