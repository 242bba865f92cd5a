"""The selected-pose study: does `search_pose` (the expected-SDR search, then choosing among the candidates by a
rendered check, `armear optimise-pose`'s default) beat the paper's IK pose on *fresh* held-out scenes?

The scenes are `heldout_scenes` from index `FIRST_SCENE` on: drawn like the held-out study's, never run by it
or by anything that shaped the selection (which was designed after the held-out study's scenes h000-h021 had
been seen, so those count as its development scenes). Per scene (agreement SNR cycling -5, 0, 5, 10 dB):

1. poses: the paper's, the expected-SDR optimum ("expected", the search's best), the selected pose
   ("selected"), Stat. 1-3 and five random safe perturbations of the paper's pose drawn apart from the
   selection's candidates (the held-out study's seed); each pose's score on the selection's objective
   (`selection_objective`: validation speech, a noise realisation the scene does not play, its own tail draws);
2. the reference, as the held-out study's: the rendered oracle-mask SI-SDR at mic 16 over `DRAWS` tail draws of
   3 s of a test sentence, with the scene's own noise realisations;
3. the gains: the paper's, the expected-SDR and the selected pose through `room.render` under the realism
   preset at -5, 0, 5, 10 dB (two test sentences), oracle- and DNN-mask MVDR, SI-SDR and Whisper base WER.

Two resumable CSVs in the held-out study's schema (`heldout.py`), plus ``selection_db`` and the candidates'
provenance: ``agreement.csv`` and ``gains.csv``.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from studies.pose_optimisation.heldout import (
    AGREEMENT_FIELDS,
    AGREEMENT_SNRS,
    GAIN_FIELDS,
    GAIN_SNRS,
    HeldoutStudy,
    _paper_pose,
    _perturbed,
)
from studies.pose_optimisation.scenes import heldout_scenes

FIRST_SCENE = 24
SELECTED_FIELDS = [*AGREEMENT_FIELDS, "selection_db", "candidates", "chosen_from"]
DEVICES = ("paper", "expected", "selected")


def poses(study: HeldoutStudy, scene, world, expected_scene, objective) -> tuple[dict, dict]:
    """The scene's poses (module docstring) and what the search did: ``{"candidates", "chosen_from"}``."""
    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O

    environment = dataclasses.replace(world.environment, talker=world.face)
    paper = _paper_pose(study.model, world, environment)
    if paper.q is None:
        raise RuntimeError(f"no paper pose: {paper.reason}")
    chosen, search = O.search_pose(study.model, expected_scene, objective, environment, paper.q[None],
                                   seed=scene.index)
    if chosen.q is None or search.q is None:
        raise RuntimeError("no searched pose passed the safety checks")
    out = {"paper": paper.q, "expected": search.q, "selected": chosen.q,
           **{f"stat_{k}": A.named_pose(f"stat_{k}") for k in (1, 2, 3)}}
    for k, q in enumerate(_perturbed(study.model, paper.q, environment, 1000 + scene.index)):
        out[f"perturbed_{k + 1}"] = q
    return out, {"candidates": len(chosen.candidates), "chosen_from": chosen.labels[chosen.index]}


def run(out: Path, count: int = 44, realism: str = "lab", asr: bool = True, start: int = FIRST_SCENE) -> Path:
    """Run (or resume) held-out scenes `start` .. `count` - 1 into `out`; returns `out`."""
    from armear_jax import pose_optimisation as O
    from studies.folders import claim
    from studies.store import ResultStore

    if start < FIRST_SCENE:
        raise ValueError(f"scenes before {FIRST_SCENE} shaped the selection; got start={start}.")
    preset = claim(out, realism)
    agreement = ResultStore(out / "agreement.csv", SELECTED_FIELDS, key_size=2)
    gain_store = ResultStore(out / "gains.csv", GAIN_FIELDS, key_size=4)
    study, began = HeldoutStudy(preset, asr), time.perf_counter()
    scenes = heldout_scenes(count)[start:]
    for k, scene in enumerate(scenes):
        if agreement.done(scene.name, "paper") and gain_store.done(scene.name, GAIN_SNRS[-1], DEVICES[-1], "dnn"):
            continue
        t = time.perf_counter()
        snr = AGREEMENT_SNRS[scene.index % len(AGREEMENT_SNRS)]
        world = scene.world(snr)
        base = dict(scene=scene.name, split=scene.split, distance=round(scene.distance, 3), rt60=round(scene.rt60, 3))
        try:
            if agreement.done(scene.name, "paper"):  # resume at the poses recorded
                found = {r["pose"]: np.deg2rad(np.array(r["q_deg"].split(), float))
                         for r in agreement.rows() if r["scene"] == scene.name}
            else:
                expected_scene = O.pose_scene(world.scene, directivity=True, realism=preset, order=O.EXPECTED_ORDER,
                                              freqs=O.EXPECTED_BINS)
                objective = O.selection_objective(world.scene, expected_scene, seed=scene.index)
                found, search = poses(study, scene, world, expected_scene, objective)
                environment = dataclasses.replace(world.environment, talker=world.face)
                selection = O.select_pose(study.model, np.stack(list(found.values())), objective, environment).scores
                rows = study.agreement(scene, world, found, expected_scene)
                extra = dict(base, snr_db=snr, size=" ".join(f"{v:.2f}" for v in scene.size), **search,
                             noises=";".join(f"{kind}@{' '.join(f'{v:.2f}' for v in p)}" for kind, p, _ in scene.noises))
                agreement.add_many([dict(extra, selection_db=float(s), **row) for s, row in zip(selection, rows)])
            gain_store.add_many([dict(base, **row) for row in study.gains(scene, world, found, DEVICES)])
        except RuntimeError as error:
            print(f"[{k + 1}/{len(scenes)}] {scene.name}: skipped ({error})", flush=True)
            continue
        print(f"[{k + 1}/{len(scenes)}] {scene.name} ({scene.distance:.2f} m, RT60 {scene.rt60:.2f} s): "
              f"{time.perf_counter() - t:.0f} s (elapsed {(time.perf_counter() - began) / 60:.1f} min)", flush=True)
    return out


def main() -> None:
    """``python -m studies.pose_optimisation.selected [--count N] [--start K] [--realism lab] [--out DIR] [--no-asr]``
    (default out: ``results/selected-lab``); spans run side by side into one folder concatenate."""
    import argparse
    import os

    from studies import folders

    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="python -m studies.pose_optimisation.selected", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--count", type=int, default=44, help="run scenes up to this index (default 44)")
    parser.add_argument("--start", type=int, default=FIRST_SCENE, help=f"first scene (default {FIRST_SCENE})")
    folders.add_argument(parser)
    parser.add_argument("--out", type=Path, default=None, help="default results/selected-REALISM")
    parser.add_argument("--no-asr", action="store_true", help="skip Whisper (no WER)")
    args = parser.parse_args()
    out = args.out or folders.results_dir(Path(__file__).parent, "selected", args.realism)
    run(out, args.count, args.realism, asr=not args.no_asr, start=args.start)


if __name__ == "__main__":
    main()
