"""Benchmark of the spectral MLP: training time on ``gold`` and evaluation throughput at batch 1M.

    .venv/bin/python benchmarks/bench_mlp.py [--batch 1000000] [--repeats 3]

* Training: 30 epochs of the Section 4.2 network on ``gold`` (909 pairs x 31 wavelengths, Table 2
  training part), after a one-epoch warm-up that pays torch's one-time optimiser import; target <= 10 s.
* Throughput at one batch of N inputs (theta_i, theta_r, lambda): onnxruntime on the exported graph
  (the artifact path), torch eager (``no_grad``) and a numpy forward pass of the same weights, in the same
  run; target onnxruntime >= 2x torch eager. All three give the same f (checked).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def numpy_forward(network, ti: np.ndarray, tr: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The network's forward pass in numpy float32 (normalisation, tanh layers, s * exp)."""
    from brdfx.fitting.mlp import ANGLE_SCALE_DEG, WAVELENGTH_CENTER_NM, WAVELENGTH_SCALE_NM

    x = np.stack([ti / np.float32(ANGLE_SCALE_DEG), tr / np.float32(ANGLE_SCALE_DEG),
                  (lam - np.float32(WAVELENGTH_CENTER_NM)) / np.float32(WAVELENGTH_SCALE_NM)], axis=1)
    linear = [m for m in network.layers if hasattr(m, "weight")]
    for k, layer in enumerate(linear):
        x = x @ layer.weight.detach().numpy().T + layer.bias.detach().numpy()
        if k < len(linear) - 1:
            x = np.tanh(x)
    return np.float32(network.output_scale) * np.exp(x)


def best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import onnxruntime as ort
    import torch

    from brdfx.fitting.mlp import TrainingConfig, train_mlp
    from brdfx.materials.simulated import simulate

    m = simulate("gold")
    train_mlp(m, TrainingConfig(epochs=1))  # warm-up: torch's optimiser import and first-call costs
    t = time.perf_counter()
    trained = train_mlp(m, TrainingConfig())
    train_s = time.perf_counter() - t

    rng = np.random.default_rng(0)
    n = args.batch
    ti = rng.uniform(-60, 60, n).astype(np.float32)
    tr = rng.uniform(-60, 60, n).astype(np.float32)
    lam = rng.uniform(400, 700, n).astype(np.float32)
    session = ort.InferenceSession(trained.onnx_bytes(), providers=["CPUExecutionProvider"])
    feed = {"theta_i_deg": ti, "theta_r_deg": tr, "wavelength_nm": lam}
    session.run(None, feed)
    net = trained.network
    tensors = [torch.from_numpy(a) for a in (ti, tr, lam)]

    def torch_eager():
        with torch.no_grad():
            return net(*tensors).numpy()

    torch_eager()
    t_ort, f_ort = best_of(lambda: session.run(None, feed)[0], args.repeats)
    t_torch, f_torch = best_of(torch_eager, args.repeats)
    t_np, f_np = best_of(lambda: numpy_forward(net, ti, tr, lam), args.repeats)
    np.testing.assert_allclose(f_ort, f_torch, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(f_np, f_torch, rtol=1e-5, atol=1e-6)

    print(f"spectral MLP benchmark (torch threads {torch.get_num_threads()}, onnxruntime default threads; "
          f"machine shared with other jobs)")
    print(f"{'measure':44s} {'value':>12s} {'target':>12s} {'ratio':>8s}")
    print(f"{'train 30 epochs on gold (s)':44s} {train_s:12.2f} {'<= 10':>12s} {10.0 / train_s:7.2f}x")
    print(f"{'  of which the training loop (s)':44s} {trained.seconds:12.2f}")
    for label, sec in (("onnxruntime", t_ort), ("torch eager", t_torch), ("numpy", t_np)):
        print(f"{f'{label}: batch {n} (Mevals/s)':44s} {n / sec / 1e6:12.2f} "
              f"{'>= 2x torch' if label == 'onnxruntime' else '':>12s} {t_torch / sec:7.2f}x")
    print("ratio column: speed relative to torch eager (training: target / measured)")


if __name__ == "__main__":
    main()
