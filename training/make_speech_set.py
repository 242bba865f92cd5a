"""Regenerate or extend the embedded speech set with Debian's flite, festival and espeak-ng voices.

    apt-get install flite festival festvox-us-slt-hts festvox-kallpc16k festvox-kdlpc16k espeak-ng
    python -m training.make_speech_set                      # rebuild armear_jax/data/speech
    python -m training.make_speech_set --texts my.txt --out my_set --voices flite:rms festival:cmu_us_slt_arctic_hts

Texts come from `training.texts` (each in one split); each split's texts are spoken by that split's voices
(`armear_jax.splits.VOICES`: every test and validation voice speaks each of its texts, `--per-text` rotating
training voices each training text). Audio is resampled to 16 kHz, trimmed of leading and trailing silence,
scaled to an RMS of 0.05 and written as Ogg Vorbis (about 7 kB/s) with a ``transcripts.tsv``
(id, voice, kind, split, text). Lines of a `--texts` file are ``kind<TAB>split<TAB>text`` or just ``text``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from training.texts import corpus  # noqa: E402


def voices_for(split: str, index: int, per_text: int) -> list[str]:
    """The voices that speak text `index` of `split`: every test and validation voice (so per-voice WER
    compares like with like); `per_text` training voices, rotating."""
    from armear_jax.splits import VOICES

    pool = VOICES[split]
    if split != "train":
        return list(pool)
    return [pool[(index + j * 3) % len(pool)] for j in range(per_text)]


def synthesise(voice: str, text: str, sample_rate: int = 16000) -> np.ndarray:
    """Speak `text` with ``engine:voice`` (flite or festival): mono float32 at `sample_rate`."""
    engine, name = voice.split(":", 1)
    with tempfile.TemporaryDirectory() as tmp:
        wav = os.path.join(tmp, "out.wav")
        if engine == "flite":
            command, stdin = ["flite", "-voice", name, "-t", text, "-o", wav], None
        elif engine == "festival":
            command, stdin = ["text2wave", "-eval", f"(voice_{name})", "-o", wav], text
        elif engine == "espeak-ng":
            command, stdin = ["espeak-ng", "-v", name, "-s", "150", "-w", wav, text], None
        else:
            raise ValueError(f"voice {voice!r}: the engine must be 'flite', 'festival' or 'espeak-ng'.")
        if shutil.which(command[0]) is None:
            raise RuntimeError(f"`{command[0]}` is not installed (apt-get install flite festival ...).")
        subprocess.run(command, input=stdin, text=True, check=True, capture_output=True)
        audio, rate = sf.read(wav, dtype="float64")
    if audio.ndim > 1:
        audio = audio.mean(axis=1)
    if rate != sample_rate:
        g = np.gcd(rate, sample_rate)
        audio = resample_poly(audio, sample_rate // g, rate // g)
    return _trim(audio, sample_rate).astype(np.float32)


def _trim(audio: np.ndarray, sample_rate: int, pad_s: float = 0.1) -> np.ndarray:
    """Cut leading/trailing parts 40 dB below the peak (keeping `pad_s`), scale to RMS 0.05."""
    frame = int(0.01 * sample_rate)
    energy = np.convolve(audio**2, np.ones(frame) / frame, mode="same")
    active = np.flatnonzero(energy > energy.max() * 1e-4)
    pad = int(pad_s * sample_rate)
    audio = audio[max(active[0] - pad, 0): active[-1] + pad]
    return 0.05 * audio / np.sqrt(np.mean(audio**2))


def _read_texts(path: Path) -> list[tuple[str, str, str]]:
    rows = []
    for line in path.read_text().splitlines():
        if line.strip():
            parts = line.split("\t")
            rows.append(tuple(parts) if len(parts) == 3 else ("custom", "test", line.strip()))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "armear_jax/data/speech")
    parser.add_argument("--texts", type=Path, default=None, help="texts file (default: the built-in set)")
    parser.add_argument("--voices", nargs="+", default=None,
                        help="engine:voice, e.g. flite:rms (default: each split's voices of armear_jax.splits)")
    parser.add_argument("--per-text", type=int, default=2, help="training voices per text (default 2)")
    parser.add_argument("--append", action="store_true", help="add to an existing set instead of rebuilding")
    args = parser.parse_args(argv)
    texts = corpus() if args.texts is None else _read_texts(args.texts)
    args.out.mkdir(parents=True, exist_ok=True)
    index = args.out / "transcripts.tsv"
    rows = index.read_text().splitlines()[1:] if args.append and index.exists() else []
    if not args.append:
        for old in list(args.out.glob("utt*.flac")) + list(args.out.glob("utt*.ogg")):
            old.unlink()
    plan = [(kind, split, text, voice) for i, (kind, split, text) in enumerate(texts)
            for voice in (voices_for(split, i, args.per_text) if args.voices is None
                          else [args.voices[(i + j * 3) % len(args.voices)] for j in range(args.per_text)])]
    start = len(rows)
    for k, (kind, split, text, voice) in enumerate(plan):
        uid = f"utt{len(rows):04d}"
        audio = synthesise(voice, text)
        sf.write(args.out / f"{uid}.ogg", audio, 16000, format="OGG", subtype="VORBIS", compression_level=0.6)
        rows.append("\t".join([uid, voice, kind, split, text]))
        print(f"\r{k + 1}/{len(plan)} {uid} {voice:32s}", end="", file=sys.stderr)
    tmp = index.with_suffix(".tmp")
    tmp.write_text("id\tvoice\tkind\tsplit\ttext\n" + "\n".join(rows) + "\n")
    tmp.replace(index)
    print(f"\nwrote {len(rows) - start} utterances to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
