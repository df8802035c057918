//! The refinement's selectable back ends and deskew through the engine (issue #31): the
//! local map alone, the older scan then the map, and the older scan of a deskewed sweep, on
//! the first drone test-split descent. Each setting reaches the frame path (its estimates
//! differ from the older scan's), the map is filled by the engine's commit (the map-only
//! back end refines every frame after the second, which it cannot with an empty map), a
//! reset empties it (the same run again gives the same bits), and a refused scan adds
//! nothing to it (the run goes on as if the scan had not come).

use lidarpose_core::health::HEALTH_REFINED;
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::{BackEnd, RefineConfig};
use lidarpose_core::{Engine, EngineConfig, Estimate, RelativePose};
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::{Frame, Scenario};
use lidarpose_verify::run::split_descents;
use lidarpose_verify::shipped::models_dir;

const FRAMES: usize = 30;

fn engine(back_end: BackEnd, deskew: bool) -> Engine {
    let shipped = Sensor::Vlp16Drone.engine_config();
    let cfg = EngineConfig {
        refine: RefineConfig {
            back_end,
            deskew,
            ..shipped.refine
        },
        ..shipped
    };
    Engine::from_path(models_dir().join("flight_drone.onnx"), cfg).expect("the drone model loads")
}

fn frames() -> Vec<Frame> {
    let d = split_descents(Scenario::DroneMockup, Split::Test)[0]
        .descent()
        .expect("descent");
    d.iter().take(FRAMES).collect()
}

/// The engine's estimates over `frames`; with `refused_at`, a scan of NaN points is pushed
/// (and refused) before that frame.
fn run(engine: &mut Engine, frames: &[Frame], refused_at: Option<usize>) -> Vec<Estimate> {
    frames
        .iter()
        .enumerate()
        .map(|(k, f)| {
            if refused_at == Some(k) {
                let junk = vec![[f32::NAN; 3]; 500];
                assert!(engine.step(&junk, f.t_ns - 1).is_err());
            }
            engine.step(&f.xyz(), f.t_ns).expect("the engine steps")
        })
        .collect()
}

/// The mean translation error of the relative poses against the truth, metres.
fn mean_translation_error(frames: &[Frame], estimates: &[Estimate]) -> f64 {
    let errors: Vec<f64> = frames
        .windows(2)
        .zip(estimates.iter().skip(1))
        .map(|(w, e)| {
            let truth = RelativePose::between(&w[0].w_t_l, &w[1].w_t_l);
            f64::from((e.relative.translation - truth.translation).norm())
        })
        .collect();
    errors.iter().sum::<f64>() / errors.len() as f64
}

#[test]
fn every_back_end_and_deskew_run_through_the_engine() {
    let frames = frames();
    let pair = run(&mut engine(BackEnd::FrameToFrame, false), &frames, None);
    let settings = [
        ("map", BackEnd::LocalMap, false),
        ("both", BackEnd::Both, false),
        ("deskew", BackEnd::FrameToFrame, true),
    ];
    println!(
        "pair: mean translation error {:.4} m",
        mean_translation_error(&frames, &pair)
    );
    for (name, back_end, deskew) in settings {
        let mut e = engine(back_end, deskew);
        let got = run(&mut e, &frames, None);
        let refined = got
            .iter()
            .skip(2)
            .filter(|x| x.health.has(HEALTH_REFINED))
            .count();
        let error = mean_translation_error(&frames, &got);
        println!("{name}: {refined} of {} frames refined after the second, mean translation error {error:.4} m", FRAMES - 2);
        assert_eq!(refined, FRAMES - 2, "{name}: frames not refined");
        let differ = got
            .iter()
            .zip(&pair)
            .filter(|(a, b)| a.relative != b.relative)
            .count();
        assert!(
            differ >= FRAMES - 2,
            "{name}: only {differ} estimates differ from the pair's"
        );
        // A reset forgets the map and the sweep: the same run gives the same bits.
        e.reset();
        let again = run(&mut e, &frames, None);
        assert!(
            again
                .iter()
                .zip(&got)
                .all(|(a, b)| a.relative == b.relative && a.pose == b.pose),
            "{name}: the run after a reset differs"
        );
        // A refused scan commits nothing, to the map neither.
        let mut refusing = engine(back_end, deskew);
        let with_refusal = run(&mut refusing, &frames, Some(FRAMES / 2));
        assert!(
            with_refusal
                .iter()
                .zip(&got)
                .all(|(a, b)| a.relative == b.relative && a.pose == b.pose),
            "{name}: a refused scan changed the estimates after it"
        );
    }
}
