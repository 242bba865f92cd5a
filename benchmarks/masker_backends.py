"""Where do the cuDNN and scan LSTM backends disagree? One factor at a time, on the GPU.

    python -m benchmarks.masker_backends [--json PATH]

On an H100 the two backends agreed to 1.7e-5 with random weights on 4 x 50 frames of Gaussian input (default
matmul precision), and differed by up to 0.98 in the masks with the shipped weights on 4 and 256 x 375 frames of
the network's own features (``JAX_DEFAULT_MATMUL_PRECISION=highest``). This check starts from each of those two
cases and changes one factor at a time towards the other (weights, input, frames, batch, matmul precision), so the
factor that breaks the agreement is the one whose change flips the verdict. Every case compares three programs on
the same weights and input: the cuDNN backend (`jax.experimental.rnn.lstm`), our scan backend and JAX's own
reference `jax.experimental.rnn.lstm_ref`; where PyTorch is installed, also `torch.nn.LSTM` (cuDNN on a GPU) with
the same weights. Two more cases check the studies' sizes (16 and 256 x 375, the gate for ``backend="auto"``) and
the paper configuration (2 x BLSTM 1024, 64 x 188), with gradients. Prints one line per case, the max |difference|
of the LSTM outputs (``[B, T, dirs·H]``, values in (-1, 1)), and exits.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import rnn

from armear_jax import mask_net as M

BACKENDS = {True: ("cudnn", "scan"), False: ("scan",)}  # cuDNN only on a GPU; elsewhere the check of the check
AGREE = 1e-4  # the bar for "agree" on the LSTM outputs

# the case that agreed on the H100 and the case that did not
GOOD = dict(weights="random", inputs="gaussian", frames=50, batch=4, precision="default", hidden=256)
BAD = dict(weights="shipped", inputs="features", frames=375, batch=4, precision="highest", hidden=256)


def one_factor_cases() -> list[dict]:
    """The two corners and every single-factor step from each towards the other."""
    cases = [dict(GOOD, label="good corner"), dict(BAD, label="bad corner")]
    for start, other, name in ((GOOD, BAD, "good"), (BAD, GOOD, "bad")):
        for key in ("weights", "inputs", "frames", "batch", "precision"):
            cases.append(dict(start, **{key: other[key]}, label=f"{name} corner, {key}={other[key]}"))
    cases.append(dict(BAD, batch=16, precision="default", label="studies' size 16 x 375, default precision"))
    cases.append(dict(BAD, batch=256, precision="default", label="studies' size 256 x 375, default precision"))
    cases.append(dict(GOOD, weights="random x3", frames=375, label="random weights x3 (trained-like magnitude)"))
    cases.append(dict(GOOD, hidden=1024, batch=64, frames=188, grads=True, label="paper config 64 x 188, grads"))
    cases.append(dict(BAD, batch=16, grads=True, label="shipped 16 x 375, grads"))
    return cases


def _weights(kind: str, hidden: int):
    if kind == "shipped":
        config, variables = M.load_mask_net()
        assert config.hidden == hidden, (config.hidden, hidden)
        return config, variables
    config = M.MaskNetConfig(hidden=hidden)
    variables = M.init_mask_net(config, jax.random.PRNGKey(0))
    if kind == "random x3":
        variables = {**variables, "params": {**variables["params"], "lstm": 3.0 * variables["params"]["lstm"]}}
    return config, variables


def _inputs(kind: str, variables, batch: int, frames: int) -> jax.Array:
    """LSTM input ``[B, T, 257]``: standard normal, or the network's own (batch-normalised log|Y| of noise)."""
    keys = jax.random.split(jax.random.PRNGKey(1), 2)
    if kind == "gaussian":
        return jax.random.normal(keys[0], (batch, frames, 257), jnp.float32)
    spectrum = (jax.random.normal(keys[0], (batch, 257, frames))
                + 1j * jax.random.normal(keys[1], (batch, 257, frames))).astype(jnp.complex64)
    features = jnp.swapaxes(M.log_magnitude(M.normalise_level(spectrum)), 1, 2)
    norm = variables["params"]["norm"]
    stats = variables["batch_stats"]["norm"]
    return ((features - stats["mean"][None, None]) / jnp.sqrt(stats["var"][None, None] + 1e-5) * norm["scale"][None, None]
         + norm["bias"][None, None])


def _reference(weights, x, config):
    b, t, d = x.shape
    w_ih, w_hh, b_ih, b_hh = rnn.unpack_lstm_weights(weights, d, config.hidden, config.layers, config.bidirectional)
    zeros = jnp.zeros((config.layers * config.directions, b, config.hidden), jnp.float32)
    y, _, _ = rnn.lstm_ref(x, zeros, zeros, w_ih, w_hh, b_ih, b_hh, jnp.full((b,), t, jnp.int32), d, config.hidden,
                           config.layers, 0.0, config.bidirectional)
    return y


def _torch(weights, x, config):
    """`torch.nn.LSTM` with the same flat weights (same gate order i, f, g, o), or None without PyTorch."""
    try:
        import torch
    except ImportError:
        return None
    d, h = x.shape[-1], config.hidden
    w_ih, w_hh, b_ih, b_hh = (jax.tree_util.tree_map(np.asarray, part) for part in
                              rnn.unpack_lstm_weights(weights, d, h, config.layers, config.bidirectional))
    device = "cuda" if torch.cuda.is_available() else "cpu"
    net = torch.nn.LSTM(d, h, config.layers, batch_first=True, bidirectional=config.bidirectional).to(device)
    with torch.no_grad():
        for layer in range(config.layers):
            for k in range(config.directions):
                i, suffix = layer * config.directions + k, "_reverse" if k else ""
                for name, part in (("weight_ih", w_ih), ("weight_hh", w_hh), ("bias_ih", b_ih), ("bias_hh", b_hh)):
                    getattr(net, f"{name}_l{layer}{suffix}").copy_(torch.from_numpy(np.array(part[i])))
        y, _ = net(torch.from_numpy(np.array(x)).to(device))
    return y.cpu().numpy()


def run_case(case: dict) -> dict:
    config, variables = _weights(case["weights"], case["hidden"])
    x = _inputs(case["inputs"], variables, case["batch"], case["frames"])
    weights = jnp.asarray(variables["params"]["lstm"])
    precision = None if case["precision"] == "default" else case["precision"]
    outputs, grads = {}, {}
    with jax.default_matmul_precision(precision):
        for name in BACKENDS[jax.default_backend() == "gpu"]:
            cfg = dataclasses.replace(config, backend=name)
            outputs[name] = np.asarray(jax.jit(lambda w, v, c=cfg: M.lstm_layers(w, v, c))(weights, x))
            if case.get("grads"):
                loss = lambda w, v, c=cfg: jnp.mean(M.lstm_layers(w, v, c) ** 2)  # noqa: E731
                grads[name] = np.asarray(jax.jit(jax.grad(loss))(weights, x))
        outputs["lstm_ref"] = np.asarray(_reference(weights, x, config))
    torch_y = _torch(weights, x, config)
    if torch_y is not None:
        outputs["torch"] = torch_y
    names = list(outputs)
    row = dict(case)
    row.update({f"{a} vs {b}": float(np.max(np.abs(outputs[a] - outputs[b])))
                for i, a in enumerate(names) for b in names[i + 1:]})
    if len(grads) == 2:
        scale = float(np.max(np.abs(grads["scan"])))
        row["grad cudnn vs scan (relative to max |grad|)"] = float(np.max(np.abs(grads["cudnn"] - grads["scan"]))) / scale
    row["weights max |w|"] = float(np.max(np.abs(weights)))
    row["input max |x|"] = float(np.max(np.abs(x)))
    return row


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", help="write the rows here")
    parser.add_argument("--only", type=int, nargs="*", help="case indices (default: all)")
    args = parser.parse_args(argv)
    print("jax", jax.__version__, jax.devices(), flush=True)
    if jax.default_backend() != "gpu":
        print("no GPU: the cuDNN backend cannot run here; comparing the scan with lstm_ref (and PyTorch) only")
    rows = []
    cases = one_factor_cases()
    for index, case in enumerate(cases):
        if args.only and index not in args.only:
            continue
        start = time.perf_counter()
        try:
            row = run_case(case)
        except Exception as error:  # one case failing (memory, an unsupported size) must not lose the others
            row = dict(case, error=f"{type(error).__name__}: {error}"[:300])
        row["seconds"] = round(time.perf_counter() - start, 1)
        rows.append(row)
        key = "cudnn vs scan" if "cudnn vs scan" in row else "scan vs lstm_ref"
        verdict = "" if "error" in row else (f"{key}: " + ("agree" if row[key] <= AGREE else "DISAGREE"))
        numbers = {k: (f"{v:.2e}" if isinstance(v, float) else v) for k, v in row.items()
                   if " vs " in k or k == "error"}
        print(f"[{index}] {case['label']}: {verdict} {numbers}", flush=True)
        if args.json:  # agreement, not speed: each row's max |difference| per pair of programs
            from benchmarks.record import provenance

            with open(args.json + ".tmp", "w") as f:
                json.dump({"benchmark": "masker_backends", **provenance(), "ratio": None, "agree_below": AGREE,
                           "rows": rows}, f, indent=1)
            os.replace(args.json + ".tmp", args.json)


if __name__ == "__main__":
    main()
