//! Per-op wall time of a model in tract (development aid).
use std::collections::BTreeMap;
use std::time::Instant;
use tract_onnx::prelude::*;
fn main() -> TractResult<()> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or("models/flight.onnx".into());
    let model = tract_onnx::onnx().model_for_path(&path)?.into_optimized()?;
    let plan = TypedSimplePlan::new(model)?;
    let mut state = TypedSimpleState::new(&plan)?;
    let inputs: Vec<Tensor> = plan
        .model()
        .input_outlets()?
        .iter()
        .map(|o| {
            let f = plan.model().outlet_fact(*o).unwrap();
            let shape: Vec<usize> = f.shape.as_concrete().unwrap().to_vec();
            Tensor::zero::<f32>(&shape).unwrap()
        })
        .collect();
    let mut times: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for it in 0..60 {
        let inp: TVec<TValue> = inputs.iter().map(|t| t.clone().into_tvalue()).collect();
        state.run_plan_with_eval(inp, |ctx, st, node, input| {
            let t0 = Instant::now();
            let r = tract_onnx::tract_core::plan::eval(ctx, st, node, input);
            if it >= 10 {
                let key = format!("{}", node.op().name());
                let e = times.entry(key).or_insert((0.0, 0));
                e.0 += t0.elapsed().as_secs_f64() * 1e3 / 50.0;
                e.1 += 1;
            }
            r
        })?;
    }
    let mut v: Vec<_> = times.into_iter().collect();
    v.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    let total: f64 = v.iter().map(|x| x.1 .0).sum();
    println!("total {total:.3} ms");
    for (k, (ms, n)) in v.iter().take(25) {
        println!("{ms:8.3} ms  {:5} nodes  {k}", n / 50);
    }
    Ok(())
}
