"""`armear demo`: the paper's whole system once, in simulation, with figures and a report.

A 5 x 5 x 2.75 m room (RT60 0.4 s), a talker (a face poster on a loudspeaker, 1.5 m away, at a
random DoA) reading two shipped test sentences, one industrial noise loudspeaker, 0 dB SNR on
sub-array A. The arm records in Stat. 1, localises with the BLSTM masks, turns, finds the face
with MediaPipe in the simulated wrist camera, moves to the listening pose by IK and records
again; the MVDR (reference mic 16) output is transcribed by Whisper base.

The run is `armear run --backend sim`'s (`cli.session.run_simulated`, the same summary, report and audio)
plus the figures (`cli.figures`).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from armear_jax.cli.arguments import add_method_arguments
from armear_jax.room.industrial import NOISE_TYPES


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=int, default=0, help="random seed: talker and noise DoAs, noise type, sentences")
    parser.add_argument("--snr", type=float, default=0.0, help="SNR in dB on sub-array A (default 0)")
    parser.add_argument("--noise", choices=NOISE_TYPES, default=None, help="industrial noise type (default: by seed)")
    parser.add_argument("--talker-doa", type=float, default=None, help="talker azimuth in degrees (default: by seed)")
    parser.add_argument("--noise-doa", type=float, default=None, help="noise azimuth in degrees (default: by seed)")
    parser.add_argument("--talker-distance", type=float, default=1.5, help="talker distance from the base (m)")
    parser.add_argument("--masks", choices=("dnn", "oracle"), default="dnn",
                        help="the BLSTM masks (default, as deployed) or oracle IRMs (eq. 1)")
    add_method_arguments(parser)
    parser.add_argument("--realism", choices=("lab", "ideal"), default="lab",
                        help="simulated hardware: 'lab' (default: link scattering, mic mismatch, noise floors; "
                             "docs/realism.md) or 'ideal' (free-field point mics)")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper (faster)")
    parser.add_argument("--out", type=Path, default=Path("armear_out/demo"), help="output folder")


def run(args: argparse.Namespace) -> int:
    from armear_jax.cli.arguments import parse_reference
    from armear_jax.cli.figures import draw_figures
    from armear_jax.cli.session import SimulatedSetup, run_simulated
    from armear_jax.pipeline import PipelineConfig

    try:
        reference = parse_reference(args.reference)
    except ValueError as error:
        print(f"armear demo: {error}")
        return 2
    setup = SimulatedSetup(seed=args.seed, snr_db=args.snr, noise=args.noise, talker_doa=args.talker_doa,
                           noise_doa=args.noise_doa, talker_distance=args.talker_distance, realism=args.realism,
                           masks=args.masks, weights=args.weights, asr=not args.no_asr)
    config = PipelineConfig(reference=reference, localiser=args.localiser, beamformer=args.beamformer)
    return run_simulated("demo", setup, config, args.out, draw=draw_figures)
