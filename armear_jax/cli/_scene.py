"""Scene arguments shared by `armear optimise-pose` and `armear score-pose`: the talker's face, noise
sources, SNR and room, turned into a `simulation.World` and a `PoseScene`."""

from __future__ import annotations

import argparse

from armear_jax.room.industrial import NOISE_TYPES

NOISE_KINDS = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial


def _numbers(text: str, count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"expected {what}; got {text!r}")
    return values


def _position(text: str) -> tuple[float, float, float]:
    return _numbers(text, 3, "x,y,z in metres (base frame)")


def _noise(text: str):
    *coordinates, kind = text.split(",") if text.count(",") == 3 else (*text.split(","), "drill")
    if kind not in NOISE_KINDS:
        raise argparse.ArgumentTypeError(f"noise kind {kind!r} is not one of {', '.join(NOISE_KINDS)}")
    return _position(",".join(coordinates)), kind


def add_scene_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--talker", type=_position, required=True, help="the talker's face centre x,y,z (m, base frame)")
    parser.add_argument("--noise", type=_noise, action="append", default=None, metavar="X,Y,Z[,KIND]",
                        help=f"a noise loudspeaker (repeatable; KIND one of {', '.join(NOISE_KINDS)}, default drill)")
    parser.add_argument("--snr", type=float, default=0.0, help="SNR on sub-array A in dB (default 0)")
    parser.add_argument("--room", type=lambda t: _numbers(t, 3, "L,W,H in metres"), default=(5.0, 5.0, 2.75),
                        help="room size L,W,H (m; the base at the centre on a 0.75 m table; default 5,5,2.75)")
    parser.add_argument("--rt60", type=float, default=0.4, help="reverberation time (s, default 0.4)")
    parser.add_argument("--realism", choices=("ideal", "lab"), default="ideal",
                        help="what the objectives model (docs/realism.md): 'ideal' (default) or 'lab' (the links' "
                             "scattering, loudspeakers, floors; about 160x slower per gradient on a CPU)")


def scene_from_arguments(args):
    """``(world, pose_scene, model, environment)``; `environment.talker` is the face."""
    import dataclasses

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O
    from armear_jax.room.scenes import NoiseSource
    from armear_jax.simulation import world_from_positions

    noises = [NoiseSource(kind, position, seed=k) for k, (position, kind) in enumerate(args.noise or [])]
    if not noises:
        raise ValueError("give at least one --noise x,y,z[,kind]; the score is an SINR against the noise.")
    world = world_from_positions(args.talker, noises, args.snr, rt60=args.rt60, size=args.room)
    environment = dataclasses.replace(world.environment, talker=world.face)
    from armear_jax.room.realism import realism_preset

    realism = realism_preset(getattr(args, "realism", "ideal"))
    return world, O.pose_scene(world.scene, realism=realism), A.build_arm(), environment


def expected_scene(world, args):
    """The `PoseScene` of the expected-SDR objective for `world`: the renderer's order, the whole band, the
    sources' directivities, the realism of `args`."""
    from armear_jax import pose_optimisation as O
    from armear_jax.room.realism import realism_preset

    return O.pose_scene(world.scene, directivity=True, realism=realism_preset(getattr(args, "realism", "ideal")),
                        order=O.EXPECTED_ORDER, freqs=O.EXPECTED_BINS)


def paper_pose(model, face, environment):
    """The paper's heuristic listening pose (IK from the face-detection view) or None, with its plan."""
    import numpy as np

    from armear_jax import arm as A

    look = A.named_pose("face_detection").copy()
    look[0] = -np.arctan2(face[1], face[0])
    plan = A.listening_pose(model, np.asarray(face), look, environment)
    return plan
