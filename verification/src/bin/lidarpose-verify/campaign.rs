//! `lidarpose-verify campaign`: a Monte Carlo of descents on terrains no dataset used.

use crate::args::RefineArgs;
use crate::{setup, Failure};
use clap::Args;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::progress::bar as progress_bar;
use lidarpose_verify::report;
use lidarpose_verify::run::rse_rows;
use std::path::{Path, PathBuf};

/// Options of `campaign`.
#[derive(Args)]
pub struct CampaignArgs {
    /// Scenario: `lunar-descent` or `drone-mockup`.
    #[arg(long)]
    scenario: Scenario,
    /// Runs.
    #[arg(long, default_value_t = 100)]
    runs: u64,
    /// Seed: run i flies terrain 1,000,000 + seed + i.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder: campaign_<scenario>_<seed>.json and .md.
    #[arg(long, default_value = "out/campaign")]
    out: PathBuf,
    /// Add the rows of the paper's range, slope and elevation modality where the scenario
    /// has it (issue #21: the lunar flash).
    #[arg(long)]
    rse: bool,
    #[command(flatten)]
    refine: RefineArgs,
}

/// Runs `campaign`.
pub fn run(models: &Path, args: CampaignArgs) -> Result<(), Failure> {
    let CampaignArgs {
        scenario,
        runs,
        seed,
        out,
        rse,
        refine,
    } = args;
    let sc = scenario;
    let mut rows = refine.rows(sc);
    if rse {
        rows.extend(refine.patched(rse_rows(sc)));
    }
    let progress = progress_bar(runs, &format!("{} campaign", sc.name()));
    let c = report::campaign(models, sc, &rows, seed, runs, &|| progress.inc(1)).map_err(setup)?;
    progress.finish_and_clear();
    println!("{}", report::campaign_markdown(&c));
    for path in report::write_campaign(&c, &out).map_err(setup)? {
        println!("wrote {}", path.display());
    }
    if c.requirements.iter().all(|r| r.pass) {
        Ok(())
    } else {
        Err(Failure::Check(
            "campaign: a requirement fails (see the table)".into(),
        ))
    }
}
