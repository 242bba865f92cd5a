"""Benchmark a mask-network training step against the same network in PyTorch, same batch, same run.

    python -m benchmarks.bench_masker                      # paper config: 2 x BLSTM 1024, batch 64 x 188 frames
    python -m benchmarks.bench_masker --hidden 256 --batch 8 --frames 94   # a size this CPU can run

Network on both sides: batch norm over the 257 bins, two bidirectional LSTM layers, a dense
layer to 257 and a sigmoid; MSE to a random mask target; AdamW (lr 1e-3, weight decay 1e-4),
global-norm clipping at 1. Each variant runs in its own process, so peak memory is its own:
PyTorch (cuDNN LSTM on GPU), ours with the cuDNN backend (`jax.experimental.rnn`, GPU only),
ours with the scan backend in float32 and with bf16 matmuls. Prints frames/s, ms/step, peak
device memory, and the ratio to PyTorch.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from benchmarks.bench_core import timed

VARIANTS = ("torch", "jax-cudnn", "jax-scan", "jax-scan-bf16")


def run_torch(args) -> dict:
    import torch

    device = "cuda" if torch.cuda.is_available() else "cpu"
    torch.manual_seed(0)

    class Net(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.norm = torch.nn.BatchNorm1d(257)
            self.lstm = torch.nn.LSTM(257, args.hidden, 2, batch_first=True, bidirectional=True)
            self.out = torch.nn.Linear(2 * args.hidden, 257)

        def forward(self, x):
            x = self.norm(x.transpose(1, 2)).transpose(1, 2)
            return torch.sigmoid(self.out(self.lstm(x)[0]))

    net = Net().to(device)
    opt = torch.optim.AdamW(net.parameters(), lr=1e-3, weight_decay=1e-4)
    x = torch.randn(args.batch, args.frames, 257, device=device)
    y = torch.rand(args.batch, args.frames, 257, device=device)

    def step():
        opt.zero_grad(set_to_none=True)
        loss = torch.mean((net(x) - y) ** 2)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
        opt.step()
        if device == "cuda":
            torch.cuda.synchronize()

    if device == "cuda":
        torch.cuda.reset_peak_memory_stats()
    seconds = timed(step, args.repeats)[1]
    peak = torch.cuda.max_memory_allocated() if device == "cuda" else None
    return {"variant": "torch", "device": torch.cuda.get_device_name() if device == "cuda" else "cpu",
            "seconds": seconds, "peak_bytes": peak, "version": torch.__version__}


def run_jax(args, variant: str) -> dict:
    import jax
    import jax.numpy as jnp

    from armear_jax.mask_net import MaskNetConfig
    from training.configs import TrainConfig
    from training.data import Batch
    from training.train import create_train_state, train_step

    if variant == "jax-cudnn" and jax.default_backend() != "gpu":
        return {"variant": variant, "skipped": "cuDNN needs a GPU"}
    model = MaskNetConfig(hidden=args.hidden, backend="cudnn" if variant == "jax-cudnn" else "scan",
                          compute_dtype="bfloat16" if variant.endswith("bf16") else "float32")
    config = TrainConfig(name="bench", model=model, batch_size=args.batch, learning_rate=1e-3, warmup_steps=0,
                         weight_decay=1e-4, clip_norm=1.0)
    state = create_train_state(config)
    key = jax.random.PRNGKey(0)
    features = jax.random.normal(key, (args.batch, args.frames, 257))
    target = jax.random.uniform(jax.random.fold_in(key, 1), (args.batch, args.frames, 257))
    batch = Batch(features, target, jnp.exp(features), target * jnp.exp(features))
    step_fn = jax.jit(lambda s, b: train_step(s, b, config), donate_argnums=0)
    holder = {"state": state}

    def step():
        holder["state"], metrics = step_fn(holder["state"], batch)
        jax.block_until_ready(metrics["loss"])

    seconds = timed(step, args.repeats)[1]
    stats = jax.devices()[0].memory_stats() or {}
    return {"variant": variant, "device": jax.devices()[0].device_kind, "seconds": seconds,
            "peak_bytes": stats.get("peak_bytes_in_use"), "version": jax.__version__}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--hidden", type=int, default=1024)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--frames", type=int, default=188)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--variant", choices=VARIANTS, default=None, help="run one variant (internal)")
    parser.add_argument("--json", default=None, help="write all results here")
    args = parser.parse_args()
    if args.variant:
        result = run_torch(args) if args.variant == "torch" else run_jax(args, args.variant)
        print("RESULT " + json.dumps(result), flush=True)
        return
    from benchmarks.bench_core import machine

    results = []
    for variant in VARIANTS:
        command = [sys.executable, "-m", "benchmarks.bench_masker", "--variant", variant, "--hidden",
                   str(args.hidden), "--batch", str(args.batch), "--frames", str(args.frames), "--repeats",
                   str(args.repeats)]
        out = subprocess.run(command, capture_output=True, text=True, env=os.environ)
        line = next((x for x in out.stdout.splitlines() if x.startswith("RESULT ")), None)
        results.append(json.loads(line[7:]) if line else {"variant": variant, "error": out.stderr[-800:]})
        print(results[-1], flush=True)
    frames = args.batch * args.frames
    base = next((r["seconds"] for r in results if r["variant"] == "torch" and "seconds" in r), None)
    print(f"\n**Machine: {machine()}**; 2-layer BLSTM {args.hidden}, batch {args.batch} x {args.frames} frames x 257\n")
    print("| variant | ms/step | frames/s | peak memory | vs PyTorch |")
    print("|---|---|---|---|---|")
    for r in results:
        if "seconds" not in r:
            print(f"| {r['variant']} | {r.get('skipped') or 'failed'} | | | |")
            continue
        peak = f"{r['peak_bytes'] / 2**30:.2f} GiB" if r.get("peak_bytes") else "n/a"
        ratio = f"**{base / r['seconds']:.2f}x**" if base else ""
        print(f"| {r['variant']} ({r['device']}) | {r['seconds'] * 1e3:.1f} | {frames / r['seconds']:,.0f} | {peak} | {ratio} |")
    if args.json:
        from benchmarks.record import row, write_results

        measured = (f"one training step (forward, backward, clipping, AdamW), 2 x BLSTM {args.hidden}, batch "
                    f"{args.batch} x {args.frames} frames x 257 bins")
        torch_result = next((r for r in results if r["variant"] == "torch"), {})
        rows = []
        for r in results:
            rows.append(row(r["variant"], measured, r.get("seconds"), base, "PyTorch" if base else None,
                            table="masker", frames_per_step=frames, **{k: v for k, v in r.items() if k != "seconds"}))
        write_results(args.json, "masker", rows, config={k: v for k, v in vars(args).items() if k != "json"},
                      torch=torch_result.get("version"))


if __name__ == "__main__":
    main()
