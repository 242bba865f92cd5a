"""Speech, noise and RIR collections: the embedded speech set and loaders for a user's folders.

The embedded set (``armear_jax/data/speech``: 925 utterances, 420 texts by 15 flite, festival and
espeak-ng voices of 6 speakers, 16 kHz Ogg Vorbis; train / validation / test by `armear_jax.splits`) ships
with the package; `training.make_speech_set`
regenerates or extends it. Loaders read the layouts of LibriSpeech, the DNS Challenge,
OpenSLR 28 (RIRS_NOISES) and a plain folder of wavs with a transcript file. Nothing is
downloaded: every loader takes a local folder.
"""

from __future__ import annotations

import dataclasses
import re
from importlib import resources
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy.signal import resample_poly

from armear_jax.stft import SAMPLE_RATE

__all__ = [
    "Utterance",
    "RirEntry",
    "embedded_speech",
    "load_audio",
    "librispeech",
    "dns_challenge",
    "slr28_rirs",
    "wav_folder",
]

_AUDIO = (".wav", ".flac", ".ogg")


@dataclasses.dataclass(frozen=True)
class Utterance:
    """One speech file and what is said in it (`text` is "" when unknown)."""

    id: str
    path: Path
    text: str = ""
    voice: str = ""
    kind: str = ""
    split: str = ""

    def load(self, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
        return load_audio(self.path, sample_rate)


@dataclasses.dataclass(frozen=True)
class RirEntry:
    """One measured or simulated RIR file of OpenSLR 28."""

    id: str
    room: str
    path: Path
    kind: str  # "real" or "simulated"

    def load(self, sample_rate: int = SAMPLE_RATE) -> np.ndarray:
        """``[C, L]`` float32 (multichannel recordings keep their channels)."""
        return load_audio(self.path, sample_rate, mono=False)


def load_audio(path, sample_rate: int = SAMPLE_RATE, mono: bool = True) -> np.ndarray:
    """Read an audio file as float32 at `sample_rate`: ``[N]`` (mono: channel mean) or ``[C, N]``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"audio file {path} does not exist.")
    audio, rate = sf.read(path, dtype="float32", always_2d=True)  # [N, C]
    audio = audio.T
    if rate != sample_rate:
        g = np.gcd(int(rate), int(sample_rate))
        audio = resample_poly(audio, sample_rate // g, rate // g, axis=-1).astype(np.float32)
    return audio.mean(axis=0) if mono else audio


def embedded_speech(split: str | None = None) -> list[Utterance]:
    """The shipped utterances, optionally of one split (``"train"``, ``"validation"`` or ``"test"``).

    Splits follow `armear_jax.splits`: whole speakers are held out and every text is spoken in one split only.
    """
    if split is not None and split not in ("train", "validation", "test"):
        raise ValueError(f"`split` must be 'train', 'validation', 'test' or None; got {split!r}.")
    root = Path(str(resources.files("armear_jax") / "data" / "speech"))
    lines = (root / "transcripts.tsv").read_text().splitlines()
    items = []
    for line in lines[1:]:
        uid, voice, kind, part, text = line.split("\t")
        if split is None or part == split:
            items.append(Utterance(uid, root / f"{uid}.ogg", text, voice, kind, part))
    return items


def _require_dir(root, what: str) -> Path:
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"{what} folder {root} does not exist.")
    return root


def librispeech(root) -> list[Utterance]:
    """LibriSpeech layout: ``root/<speaker>/<chapter>/<speaker>-<chapter>-<n>.flac`` with
    ``<speaker>-<chapter>.trans.txt`` (``<id> <TEXT>`` per line). `root` is e.g. ``LibriSpeech/test-clean``."""
    root = _require_dir(root, "LibriSpeech")
    items = []
    for trans in sorted(root.glob("*/*/*.trans.txt")):
        for line in trans.read_text().splitlines():
            if line.strip():
                uid, text = line.split(" ", 1)
                items.append(Utterance(uid, trans.parent / f"{uid}.flac", text.strip(), trans.parts[-3], "librispeech"))
    if not items:
        raise ValueError(f"no LibriSpeech transcripts (*/*/*.trans.txt) under {root}.")
    return items


def dns_challenge(root) -> tuple[list[Utterance], list[Path]]:
    """DNS Challenge layout: clean speech and noise folders (``clean``/``noise`` or
    ``clean_fullband``/``noise_fullband``, at any depth under `root`). Returns (speech, noise files)."""
    root = _require_dir(root, "DNS Challenge")
    clean_dirs = [d for d in root.rglob("*") if d.is_dir() and re.fullmatch(r"clean(_fullband)?", d.name)]
    noise_dirs = [d for d in root.rglob("*") if d.is_dir() and re.fullmatch(r"noise(_fullband)?", d.name)]
    if not clean_dirs or not noise_dirs:
        raise ValueError(f"expected `clean` and `noise` folders under {root}; found clean={len(clean_dirs)}, "
                         f"noise={len(noise_dirs)}.")
    speech = [Utterance(p.stem, p, kind="dns") for d in clean_dirs for p in sorted(d.rglob("*")) if p.suffix in _AUDIO]
    noise = [p for d in noise_dirs for p in sorted(d.rglob("*")) if p.suffix in _AUDIO]
    return speech, noise


def slr28_rirs(root, kind: str = "all") -> list[RirEntry]:
    """OpenSLR 28 RIRs from the ``rir_list`` files of ``RIRS_NOISES`` (`root` is that folder or its parent).

    `kind`: ``"real"`` (real_rirs_isotropic_noises), ``"simulated"`` (simulated_rirs/*room) or ``"all"``.
    Lines read ``--rir-id <id> --room-id <room> RIRS_NOISES/<path>.wav``.
    """
    if kind not in ("real", "simulated", "all"):
        raise ValueError(f"`kind` must be 'real', 'simulated' or 'all'; got {kind!r}.")
    root = _require_dir(root, "SLR28")
    base = root if (root / "RIRS_NOISES").is_dir() else root.parent
    if not (base / "RIRS_NOISES").is_dir():
        raise ValueError(f"no RIRS_NOISES folder at or under {root}.")
    lists = {"real": sorted((base / "RIRS_NOISES/real_rirs_isotropic_noises").glob("rir_list")),
             "simulated": sorted((base / "RIRS_NOISES/simulated_rirs").glob("*/rir_list"))}
    entries = []
    for k in (("real", "simulated") if kind == "all" else (kind,)):
        for listing in lists[k]:
            for line in listing.read_text().splitlines():
                fields = line.split()
                if len(fields) >= 5 and fields[0] == "--rir-id":
                    entries.append(RirEntry(fields[1], fields[3], base / fields[4], k))
    if not entries:
        raise ValueError(f"no rir_list entries of kind {kind!r} under {base / 'RIRS_NOISES'}.")
    return entries


def wav_folder(root, transcripts: str = "transcripts.txt") -> list[Utterance]:
    """A folder of audio files with a transcript file of ``<file stem><tab or space><text>`` lines
    (files without a line get ``text=""``; a missing transcript file means no texts)."""
    root = _require_dir(root, "speech")
    texts = {}
    if (root / transcripts).is_file():
        for line in (root / transcripts).read_text().splitlines():
            if line.strip():
                name, _, text = line.replace("\t", " ", 1).partition(" ")
                texts[Path(name).stem] = text.strip()
    files = [p for p in sorted(root.rglob("*")) if p.suffix.lower() in _AUDIO]
    if not files:
        raise ValueError(f"no audio files ({', '.join(_AUDIO)}) under {root}.")
    return [Utterance(p.stem, p, texts.get(p.stem, ""), kind="folder") for p in files]
