"""Regenerate or extend the embedded speech set with Debian's flite and festival voices.

    apt-get install flite festival festvox-us-slt-hts festvox-kallpc16k festvox-kdlpc16k
    python -m training.make_speech_set                      # rebuild armear_jax/data/speech
    python -m training.make_speech_set --texts my.txt --out my_set --voices flite:rms festival:cmu_us_slt_arctic_hts

Each text is spoken by `--per-text` voices (rotating through `--voices`), resampled to 16 kHz,
trimmed of leading and trailing silence, scaled to an RMS of 0.05 and written as 16-bit
FLAC with a ``transcripts.tsv`` (id, voice, kind, split, text). Texts: Harvard sentences
(IEEE 1969, lists 1-4) and spoken commands to an industrial robot, the paper's use case.
Lines of a `--texts` file are ``kind<TAB>split<TAB>text`` or just ``text``.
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

HARVARD = [
    # list 1
    "The birch canoe slid on the smooth planks.", "Glue the sheet to the dark blue background.",
    "It's easy to tell the depth of a well.", "These days a chicken leg is a rare dish.",
    "Rice is often served in round bowls.", "The juice of lemons makes fine punch.",
    "The box was thrown beside the parked truck.", "The hogs were fed chopped corn and garbage.",
    "Four hours of steady work faced us.", "A large size in stockings is hard to sell.",
    # list 2
    "The boy was there when the sun rose.", "A rod is used to catch pink salmon.",
    "The source of the huge river is the clear spring.", "Kick the ball straight and follow through.",
    "Help the woman get back to her feet.", "A pot of tea helps to pass the evening.",
    "Smoky fires lack flame and heat.", "The soft cushion broke the man's fall.",
    "The salt breeze came across from the sea.", "The girl at the booth sold fifty bonds.",
    # list 3
    "The small pup gnawed a hole in the sock.", "The fish twisted and turned on the bent hook.",
    "Press the pants and sew a button on the vest.", "The swan dive was far short of perfect.",
    "The beauty of the view stunned the young boy.", "Two blue fish swam in the tank.",
    "Her purse was full of useless trash.", "The colt reared and threw the tall rider.",
    "It snowed, rained, and hailed the same morning.", "Read verse out loud for pleasure.",
    # list 4
    "Hoist the load to your left shoulder.", "Take the winding path to reach the lake.",
    "Note closely the size of the gas tank.", "Wipe the grease off his dirty face.",
    "Mend the coat before you go out.", "The wrist was badly strained and hung limp.",
    "The stray cat gave birth to kittens.", "The young girl gave no clear response.",
    "The meal was cooked before the bell rang.", "What joy there is in living.",
]

COMMANDS = [
    "Robot, stop the conveyor belt now.", "Move the gripper ten centimetres to the left.",
    "Pick up the red box and place it on the pallet.", "Open the gripper slowly.",
    "Return to the home position.", "Turn the arm toward me.", "Lower the tool by five millimetres.",
    "Start the welding sequence on station two.", "Pause the current task.", "Resume the inspection cycle.",
    "Hand me the torque wrench, please.", "Rotate the part by ninety degrees.",
    "Tighten the four bolts on the cover plate.", "Go to the charging station.",
    "Check the pressure on line three.", "Slow down, there is a person in the cell.",
    "Place the screws in the blue bin.", "Increase the speed to fifty percent.",
    "Move back and wait for my signal.", "Lift the panel and hold it steady.",
    "Scan the barcode on the next package.", "Close the safety door before you start.",
    "Drill two holes along the marked line.", "Report the status of the paint robot.",
    "Take the sample to the quality lab.", "Switch off the vacuum pump.", "Follow me to the loading dock.",
    "Sort the parts by size and colour.", "Clean the nozzle and run a test shot.", "Shut down the line for maintenance.",
]

VOICES = ["festival:cmu_us_slt_arctic_hts", "flite:rms", "flite:awb", "festival:kal_diphone", "flite:slt",
          "flite:kal16", "festival:ked_diphone"]


def default_texts() -> list[tuple[str, str, str]]:
    """(kind, split, text): Harvard lists 1-3 and commands 1-20 train, list 4 and commands 21-30 test."""
    harvard = [("harvard", "train" if i < 30 else "test", t) for i, t in enumerate(HARVARD)]
    commands = [("command", "train" if i < 20 else "test", t) for i, t in enumerate(COMMANDS)]
    return harvard + commands


def synthesise(voice: str, text: str, sample_rate: int = 16000) -> np.ndarray:
    """Speak `text` with ``engine:voice`` (flite or festival): mono float32 at `sample_rate`."""
    engine, name = voice.split(":", 1)
    with tempfile.TemporaryDirectory() as tmp:
        wav = os.path.join(tmp, "out.wav")
        if engine == "flite":
            command, stdin = ["flite", "-voice", name, "-t", text, "-o", wav], None
        elif engine == "festival":
            command, stdin = ["text2wave", "-eval", f"(voice_{name})", "-o", wav], text
        else:
            raise ValueError(f"voice {voice!r}: the engine must be 'flite' or 'festival'.")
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
    parser.add_argument("--voices", nargs="+", default=VOICES, help="engine:voice, e.g. flite:rms")
    parser.add_argument("--per-text", type=int, default=2, help="voices per text (default 2)")
    parser.add_argument("--append", action="store_true", help="add to an existing set instead of rebuilding")
    args = parser.parse_args(argv)
    texts = default_texts() if args.texts is None else _read_texts(args.texts)
    args.out.mkdir(parents=True, exist_ok=True)
    index = args.out / "transcripts.tsv"
    rows = index.read_text().splitlines()[1:] if args.append and index.exists() else []
    start = len(rows)
    for i, (kind, split, text) in enumerate(texts):
        for j in range(args.per_text):
            voice = args.voices[(i + j * 3) % len(args.voices)]
            uid = f"utt{len(rows):04d}"
            audio = synthesise(voice, text)
            sf.write(args.out / f"{uid}.flac", audio, 16000, subtype="PCM_16")
            rows.append("\t".join([uid, voice, kind, split, text]))
            print(f"\r{len(rows) - start}/{len(texts) * args.per_text} {uid} {voice:32s}", end="", file=sys.stderr)
    tmp = index.with_suffix(".tmp")
    tmp.write_text("id\tvoice\tkind\tsplit\ttext\n" + "\n".join(rows) + "\n")
    tmp.replace(index)
    print(f"\nwrote {len(rows) - start} utterances to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
