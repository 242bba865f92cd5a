"""`armear enhance`: mask-based beamforming on a user's own 16-channel recording.

The paper's enhancement (BLSTM masks per channel, full-utterance speech and noise SCMs, Souden
MVDR with reference mic 16 or the best by estimated output SNR) of a recording made at the pose
``--pose``; ``--beamformer gev`` or ``mwf`` filters with GEV-BAN or the multichannel Wiener filter instead
(`armear_jax.beamforming`). Writes the single-channel output as float WAV at 16 kHz, optionally transcribed by
Whisper base. None of them needs geometry: the pose is checked and reported with the output.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from armear_jax.beamforming import BEAMFORMERS
from armear_jax.cli.arguments import POSE_HELP, load_layout_arg, parse_pose, parse_reference
from armear_jax.cli.recordings import load_recording, masks_for

PROG = "armear enhance"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", type=Path, metavar="IN.wav", help="the multichannel recording (any sample rate)")
    parser.add_argument("--pose", required=True, help=POSE_HELP)
    parser.add_argument("--out", type=Path, default=None,
                        help="output WAV (float, 16 kHz; default: IN_enhanced.wav next to the input)")
    parser.add_argument("--masks", choices=("dnn",), default="dnn",
                        help="the BLSTM masks (oracle masks need the clean speech, which only `armear demo` has)")
    parser.add_argument("--weights", type=Path, default=None, help="mask network weights (default: the shipped model)")
    parser.add_argument("--reference", default=None,
                        help="MVDR reference mic, 1-based, 'auto' (by estimated output SNR) or 'auto-sdr' "
                             "(by estimated SDR against each mic's image; measured better, "
                             "studies/reference_selection) (default: the layout's last mic, 16 as shipped)")
    parser.add_argument("--layout", type=Path, default=None, help="mic layout JSON (default: the shipped layout)")
    parser.add_argument("--beamformer", choices=tuple(BEAMFORMERS), default="mvdr",
                        help="mvdr (the paper's Souden MVDR), gev (GEV with blind analytic normalisation) or mwf "
                             "(multichannel Wiener filter) (default mvdr)")
    parser.add_argument("--transcribe", action="store_true", help="transcribe the output with Whisper base")


def run(args: argparse.Namespace) -> int:
    try:
        q = parse_pose(args.pose)
        layout = load_layout_arg(args.layout)
        reference = parse_reference(args.reference, layout.num_mics)
        audio = load_recording(args.input, layout.num_mics,
                               "the shipped layout" if args.layout is None else f"layout {args.layout}")
    except ValueError as error:
        print(f"{PROG}: {error}")
        return 2
    out = args.out if args.out is not None else args.input.with_name(args.input.stem + "_enhanced.wav")
    if out.resolve() == args.input.resolve():
        print(f"{PROG}: --out {out} is the input; expected another file.")
        return 2

    import soundfile as sf

    import armear_jax as aj
    from armear_jax import pipeline as P

    result = masks_for(args, audio, q, PROG)
    if isinstance(result, int):
        return result
    spectrum, masks = result
    enhanced, chosen = P.enhance(spectrum, masks, reference, audio.shape[-1], args.beamformer)
    enhanced = np.asarray(enhanced, np.float32)
    if not np.all(np.isfinite(enhanced)):
        print(f"{PROG}: the {args.beamformer.upper()} output is not finite (degenerate spatial covariances: are some channels copies of "
              "each other?); nothing written.")
        return 1
    out.parent.mkdir(parents=True, exist_ok=True)
    sf.write(out, enhanced, aj.SAMPLE_RATE, subtype="FLOAT")
    how = ("auto, by estimated output SNR" if reference == "auto" else "auto, by estimated SDR"
           if reference == "auto-sdr"
           else "default: the layout's last mic" if args.reference is None else "given")
    print(f"beamformer: {args.beamformer}; reference mic: {chosen + 1} ({how})")
    print(f"wrote {out} ({enhanced.size / aj.SAMPLE_RATE:.2f} s, float, {aj.SAMPLE_RATE} Hz)")
    if args.transcribe:
        from armear_jax.asr import Transcriber

        try:
            transcriber = Transcriber()
        except (FileNotFoundError, ImportError, ValueError) as error:
            print(f"{PROG}: cannot load Whisper: {error}")
            return 1
        print(f"transcript: {transcriber.transcribe(enhanced)}")
    return 0
