"""onnxruntime's latency on the same model and the same pair images as the engine bench
(capi/benches/engine_latency.rs writes them and calls this): one intra-op thread, sequential
execution, the LSTM state carried between frames, as the engine runs it.

    python ort_latency.py MODEL PAIRS.f32 ROWS COLS FRAMES
"""
import sys
import time

import numpy as np
import onnxruntime as ort


def main():
    model, pairs, rows, cols, frames = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
    images = np.fromfile(pairs, dtype="<f4").reshape(-1, 1, 1, rows, cols)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    opts.inter_op_num_threads = 1
    opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    sess = ort.InferenceSession(model, opts, providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()]
    state = {i.name: np.zeros(i.shape, dtype=np.float32) for i in sess.get_inputs() if i.name != "image"}
    times = []
    warm = 20
    for k in range(warm + frames):
        feeds = {"image": images[k % len(images)], **state}
        t0 = time.perf_counter()
        out = sess.run(None, feeds)
        dt = (time.perf_counter() - t0) * 1e3
        if len(names) == 3:
            state = {"h0": out[1], "c0": out[2]}
        if k >= warm:
            times.append(dt)
    t = np.sort(np.array(times))
    p50, p99 = np.percentile(t, 50), np.percentile(t, 99)
    print(f"{'onnxruntime ' + ort.__version__:<22} min {t[0]:7.3f}  p50 {p50:7.3f}  p99 {p99:7.3f}  "
          f"max {t[-1]:7.3f}  p99/p50 {p99 / p50:5.3f}   (ms, {len(t)} frames, inference only, 1 thread)")


if __name__ == "__main__":
    main()
