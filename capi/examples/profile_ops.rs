//! Where the network's time goes (issue #18): the plan the engine runs (the ONNX model read,
//! typed and optimized by tract as `lidarpose-core`'s engine does), run `runs` times, each
//! node timed. Prints the plan's ops by total time, then by op kind. The inputs are zeros,
//! or raw little-endian f32 files given in the model's input order (`--input FILE`, as
//! `verification/scripts/ort_compare.py` writes them).
//!
//!     cargo run --release -p lidarpose-capi --example profile_ops -- models/flight.onnx [runs]
//!
//! With `--bench`, no per-node timing: the plain `run` is timed and one JSON line
//! `{"min_ms": …, "median_ms": …, "runs": …}` printed (the tract side of `ort_compare.py`).

use std::collections::BTreeMap;
use std::time::Instant;

use tract_onnx::prelude::*;

fn main() -> TractResult<()> {
    let mut positional = Vec::new();
    let mut files = Vec::new();
    let mut bench = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--bench" => bench = true,
            "--input" => files.push(args.next().ok_or_else(|| TractError::msg("--input FILE"))?),
            _ => positional.push(a),
        }
    }
    let path = positional
        .first()
        .cloned()
        .unwrap_or_else(|| "models/flight.onnx".into());
    let runs: usize = positional
        .get(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    let model = tract_onnx::onnx()
        .model_for_path(&path)?
        .into_typed()?
        .into_optimized()?;
    let plan = TypedSimplePlan::new(model)?;
    let inputs: TVec<TValue> = plan
        .model()
        .input_outlets()?
        .iter()
        .enumerate()
        .map(|(ix, o)| {
            let fact = plan.model().outlet_fact(*o)?;
            let shape: Vec<usize> = fact
                .shape
                .as_concrete()
                .map(|s| s.to_vec())
                .unwrap_or_default();
            match files.get(ix) {
                None => Ok(Tensor::zero::<f32>(&shape)?.into_tvalue()),
                Some(f) => {
                    let bytes = std::fs::read(f)?;
                    let v: Vec<f32> = bytes
                        .chunks_exact(4)
                        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .collect();
                    Ok(Tensor::from_shape(&shape, &v)?.into_tvalue())
                }
            }
        })
        .collect::<TractResult<_>>()?;
    let mut state = TypedSimpleState::new(&plan)?;
    if bench {
        let mut times = Vec::with_capacity(runs);
        for run in 0..runs + 10 {
            let start = Instant::now();
            state.run(inputs.clone())?;
            if run >= 10 {
                times.push(start.elapsed().as_secs_f64() * 1e3);
            }
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{{\"min_ms\": {:.5}, \"median_ms\": {:.5}, \"runs\": {runs}}}",
            times[0],
            times[times.len() / 2]
        );
        return Ok(());
    }
    let mut per_node: BTreeMap<usize, f64> = BTreeMap::new();
    let mut whole = Vec::with_capacity(runs);
    for run in 0..runs + 10 {
        let start = Instant::now();
        let mut times: Vec<(usize, f64)> = Vec::new();
        state.run_plan_with_eval(inputs.clone(), |ctx, op_state, node, input| {
            let t = Instant::now();
            let out = tract_onnx::tract_core::plan::eval(ctx, op_state, node, input);
            times.push((node.id, t.elapsed().as_secs_f64()));
            out
        })?;
        if run >= 10 {
            whole.push(start.elapsed().as_secs_f64());
            for (id, t) in times {
                *per_node.entry(id).or_default() += t;
            }
        }
    }
    whole.sort_by(f64::total_cmp);
    let ms = |s: f64| s * 1e3;
    let total: f64 = per_node.values().sum::<f64>() / runs as f64;
    println!(
        "{path}: {} nodes, {runs} runs; run min {:.3} ms, median {:.3} ms; sum of ops {:.3} ms",
        plan.model().nodes().len(),
        ms(whole[0]),
        ms(whole[whole.len() / 2]),
        ms(total)
    );
    let mut nodes: Vec<(usize, f64)> = per_node
        .iter()
        .map(|(k, v)| (*k, v / runs as f64))
        .collect();
    nodes.sort_by(|a, b| b.1.total_cmp(&a.1));
    println!("| node | op | ms | share |\n|---|---|---|---|");
    for (id, t) in nodes.iter().take(25) {
        let node = plan.model().node(*id);
        println!(
            "| {} | {} | {:.4} | {:.1} % |",
            node.name,
            node.op().name(),
            ms(*t),
            100.0 * t / total
        );
    }
    let mut kinds: BTreeMap<String, (usize, f64)> = BTreeMap::new();
    for (id, t) in &nodes {
        let e = kinds
            .entry(plan.model().node(*id).op().name().to_string())
            .or_default();
        e.0 += 1;
        e.1 += t;
    }
    let mut kinds: Vec<_> = kinds.into_iter().collect();
    kinds.sort_by(|a, b| b.1 .1.total_cmp(&a.1 .1));
    println!("\n| op kind | nodes | ms | share |\n|---|---|---|---|");
    for (kind, (n, t)) in kinds {
        println!(
            "| {kind} | {n} | {:.4} | {:.1} % |",
            ms(t),
            100.0 * t / total
        );
    }
    Ok(())
}
