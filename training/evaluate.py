"""The masker's card figures in and out of domain, beside the oracle IRM (and optionally another masker).

    python -m training.evaluate                                   # the shipped small masker
    python -m training.evaluate --weights a.msgpack b.msgpack --json out.json

Conditions, `COUNT` single-channel 3 s mixtures each, SNR -5 to 10 dB, with the training's realistic capture
(talker tilt, room tone, self-noise, mic high-pass, a level over ±30 dB):

* ``validation``: the validation speaker, texts, noise seeds (every training family) and rooms (in domain);
* ``test voices``: the held-out test speakers (slt, awb) with the paper's six noises at test seeds;
* ``unseen family``: test speakers with "alarm", a noise family no training run sees;
* ``test babble``: test speakers in babble of test speakers (a training family, unseen talkers);
* ``unseen room``: test speakers and the six noises in `splits.EVALUATION_ROOMS["unseen"]` (11 x 9 x 4.5 m,
  RT60 1.3 s: bigger and more reverberant than any training room).

Reported per condition and masker: mask MSE to the IRM, SI-SDR of the mixture, of the masked mixture and of
the oracle-IRM-masked mixture against the reverberant speech image (mean and 95 % bootstrap interval).
"""

from __future__ import annotations

import argparse
import json
import sys
import zlib
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from armear_jax import datasets as D
from armear_jax import room as R
from armear_jax import splits
from armear_jax.mask_net import load_mask_net, predict_masks
from armear_jax.masks import ideal_ratio_mask
from armear_jax.metrics import si_sdr
from armear_jax.stft import SAMPLE_RATE, istft, stft
from training import data as TD

COUNT = 48
SEGMENT = 3 * SAMPLE_RATE
CONDITIONS = ("validation", "test voices", "unseen family", "test babble", "unseen room")


def _banks(condition: str) -> TD.Banks:
    if condition == "validation":
        speech = TD.load_speech(None, "validation")
        noise = TD.load_noise(None, "validation")
        rirs = TD.simulate_rirs(TD.rir_seed(0, "validation"), 32, (0.2, 1.0))
    else:
        speech = [u.load() for u in D.embedded_speech("test")]
        kinds = {"unseen family": ("alarm",), "test babble": ("babble",)}.get(condition, splits.PAPER_NOISES)
        noise = [R.evaluation_noise(kind, 6 * SAMPLE_RATE, index) for kind in kinds for index in range(4)]
        if condition == "unseen room":
            room = next(r for r in splits.EVALUATION_ROOMS if r.name == "unseen")
            rirs = TD.simulate_rirs(77, 0, rooms=TD.rooms_in(room.size, room.rt60, 16, 77),
                                    length=int(1.3 * SAMPLE_RATE))
        else:
            rirs = TD.simulate_rirs(TD.rir_seed(0, "validation"), 32, (0.2, 1.0))
    s, sl = TD._pad_rows(speech, SEGMENT)
    n, nl = TD._pad_rows(noise, SEGMENT)
    return TD.Banks(*(jnp.asarray(x) for x in (s, sl, n, nl)), jnp.asarray(rirs))


def _bootstrap(values, num: int = 2000) -> tuple[float, float, float]:
    values = np.asarray(values, float)
    rng = np.random.default_rng(0)
    means = values[rng.integers(0, len(values), (num, len(values)))].mean(axis=1)
    return float(values.mean()), float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def condition_key(condition: str) -> jax.Array:
    """The PRNG key of `condition`'s mixtures: a stable digest of its name (Python's `hash` of a string changes
    with every process, and with it the mixtures)."""
    return jax.random.PRNGKey(zlib.crc32(condition.encode()) % 2**31)


def evaluate(weights: list[str | None], count: int = COUNT) -> dict:
    """``{condition: {"mixture"|"oracle"|<masker>: {"si_sdr_db": (mean, lo, hi), "mask_mse": ...}}}``; each
    masker after the first also gets ``"si_sdr_gain_vs_first_db"``, the mean per-mixture difference to the first
    masker on the same mixtures (a paired interval, far narrower than the two intervals' overlap suggests)."""
    maskers = {}
    for w in weights:  # "label=path" names a masker in the tables; a bare path names itself
        label, _, path = (w or "shipped").rpartition("=") if "=" in (w or "") else (w or "shipped", "", w)
        maskers[label] = load_mask_net(path or None)
    augment = TD.Augment(snr_db=(-5.0, 10.0))
    out = {}
    for condition in CONDITIONS:
        banks = _banks(condition)
        keys = jax.random.split(condition_key(condition), count)
        x, b = jax.jit(jax.vmap(lambda k: TD.mixture(banks, k, SEGMENT, augment, 1.0)))(keys)  # [M, N]
        spec_x, spec_b = stft(x), stft(b)  # the M mixtures as channels: [M, F, T]
        spec_y = spec_x + spec_b
        irm = ideal_ratio_mask(spec_x, spec_b)
        score = jax.jit(lambda m: jax.vmap(si_sdr)(istft(m.astype(spec_y.dtype) * spec_y, SEGMENT), x))
        rows = {"mixture": {"si_sdr_db": _bootstrap(jax.vmap(si_sdr)(x + b, x))},
                "oracle": {"si_sdr_db": _bootstrap(score(irm)), "mask_mse": (0.0,) * 3}}
        first = None
        for name, (config, variables) in maskers.items():
            one = jax.jit(lambda y, c=config, v=variables: predict_masks(c, v, y[None])[0])  # each mixture alone
            masks = jnp.stack([one(y) for y in spec_y])  # [M, F, T]
            scores = np.asarray(score(masks))
            rows[name] = {"si_sdr_db": _bootstrap(scores),
                          "mask_mse": _bootstrap(jnp.mean((masks - irm) ** 2, axis=(1, 2)))}
            if first is None:
                first = scores
            else:
                rows[name]["si_sdr_gain_vs_first_db"] = _bootstrap(scores - first)
        out[condition] = rows
        print(f"{condition}: " + ", ".join(f"{k} {v['si_sdr_db'][0]:.2f} dB" for k, v in rows.items()),
              file=sys.stderr, flush=True)
    return out


def markdown(results: dict) -> str:
    """One table: a row per condition, SI-SDR (dB) [95 % CI] and mask MSE per masker, the oracle and the mixture."""
    names = [k for k in next(iter(results.values())) if k not in ("mixture", "oracle")]
    head = "| condition | mixture | " + " | ".join(f"{n} SI-SDR | {n} mask MSE" for n in names) + " | oracle IRM |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    cell = lambda v, d=2: f"{v[0]:.{d}f} [{v[1]:.{d}f}, {v[2]:.{d}f}]"  # noqa: E731
    for condition, rows in results.items():
        parts = [cell(rows["mixture"]["si_sdr_db"])]
        for n in names:
            parts += [cell(rows[n]["si_sdr_db"]), cell(rows[n]["mask_mse"], 4)]
        parts.append(cell(rows["oracle"]["si_sdr_db"]))
        lines.append(f"| {condition} | " + " | ".join(parts) + " |")
    gains = [n for n in names if "si_sdr_gain_vs_first_db" in next(iter(results.values()))[n]]
    if gains:
        lines += ["", f"SI-SDR gain over {names[0]} on the same mixtures (dB, paired):", "",
                  "| condition | " + " | ".join(gains) + " |", "|---|" + "---|" * len(gains)]
        lines += [f"| {c} | " + " | ".join(cell(rows[n]["si_sdr_gain_vs_first_db"]) for n in gains) + " |"
                  for c, rows in results.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--weights", nargs="*", default=[None],
                        help="mask_net .msgpack files, each optionally LABEL=PATH (default: the shipped one)")
    parser.add_argument("--count", type=int, default=COUNT, help=f"mixtures per condition (default {COUNT})")
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument("--markdown", type=Path, default=None, help="write the table here (atomically)")
    args = parser.parse_args(argv)
    results = evaluate(args.weights, args.count)
    print(markdown(results))
    if args.markdown is not None:
        tmp = args.markdown.with_suffix(".tmp")
        tmp.write_text(f"{len(CONDITIONS)} conditions x {args.count} mixtures; SI-SDR (dB) and mask MSE, mean "
                       f"[95 % bootstrap interval]; `python -m training.evaluate --count {args.count}`.\n\n"
                       + markdown(results) + "\n")
        tmp.replace(args.markdown)
    if args.json is not None:
        tmp = args.json.with_suffix(".tmp")
        tmp.write_text(json.dumps(results, indent=2))
        tmp.replace(args.json)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
