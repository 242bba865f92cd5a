"""The `armear` command line: an edge of the toolkit (I/O, plotting, progress).

Subcommands are imported lazily so `armear --help` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import os

# name -> (module, help); each module defines `add_arguments(parser)` and `run(args) -> int`.
SUBCOMMANDS = {
    "demo": ("armear_jax.cli.demo", "localise and enhance a synthetic 16-channel scene; write figures and a report"),
    "show-pose": ("armear_jax.cli.show_pose", "render the arm at a pose with its microphones numbered"),
    "look": ("armear_jax.cli.look", "find the talker's face with the simulated wrist camera; print its 3-D position"),
    "fetch-models": ("armear_jax.cli.fetch_models", "put the official face-detection models into the local cache (set-up)"),
    "train": ("training.main", "train the BLSTM mask network (configs paper, small, causal, tiny); resumable"),
    "optimise-pose": ("armear_jax.cli.optimise_pose", "the pose maximising the predicted MVDR SINR for a talker and noises (safe); write a pose file"),
    "score-pose": ("armear_jax.cli.score_pose", "predicted MVDR SINR of a pose file beside the paper's pose and Stat. 1-3"),
    "deploy": ("hardware.cli.deploy", "plan, check and draw a move of the real Gen3 to a pose file; move only with --execute"),
    "record": ("hardware.cli.record", "record the 16 mics from the 16SoundsUSB (16 kHz WAV + JSON sidecar with the pose)"),
    "calibrate": ("hardware.cli.calibrate", "play a chirp, record, write per-mic gain (dB) and delay (samples) as JSON"),
    "enhance": ("armear_jax.cli.enhance", "MVDR-enhance your own 16-channel recording made at a given pose; write a WAV"),
    "localize": ("armear_jax.cli.localize", "localise the talker in your own 16-channel recording made at a given pose"),
    "listen": ("hardware.cli.listen", "stream a 16-channel WAV or the live 16SoundsUSB: causal masks, tracked azimuth, enhanced WAV, per-frame JSON lines"),
    "run": ("hardware.cli.run", "run the paper's pipeline with the simulated (default) or real backends"),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="armear", description="Robot audition with a reconfigurable microphone array.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        sub_parser.set_defaults(_module=module_name)
        importlib.import_module(module_name).add_arguments(sub_parser)
    return parser


COMPILATION_CACHE = os.path.join(os.path.expanduser("~"), ".cache", "armear_jax", "jax-compilation")


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")  # before anything imports MuJoCo: headless rendering
    # XLA's compiled programs persist between runs (the second `armear demo` skips most compilation); JAX keys
    # each entry on the program, its version and flags. Set JAX_COMPILATION_CACHE_DIR to move it, "" to disable.
    import jax

    if "JAX_COMPILATION_CACHE_DIR" not in os.environ:
        jax.config.update("jax_compilation_cache_dir", COMPILATION_CACHE)
    if "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS" not in os.environ:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # eager ops too: ~20 s a run
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    return importlib.import_module(args._module).run(args)
