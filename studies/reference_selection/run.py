"""Reference-mic selection on the pose study's optimised poses (the paper's future work).

For each wide-grid geometry of ``studies/pose_optimisation`` (its recorded SINR-gradient pose, `q_deg`; nothing is
re-optimised) and each SNR: the DNN-mask MVDR with every one of the 16 mics as reference, its SI-SDR against that
mic's speech image, and the picks of `select_reference` by estimated output SNR ("snr", Erdogan et al. 2016) and by
estimated SDR against each reference's image ("sdr"). One CSV row per (geometry, SNR): resumable, like every study.
`--realism` (`studies.folders`) sets the simulated hardware of the renders at those poses (the poses themselves
are the pose study's, as recorded).
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from studies.store import ResultStore
from studies.pose_optimisation import run as pose_study
from studies.pose_optimisation.summary import load

FIELDS = ["geometry", "snr_db", "distance", "noise", "seconds", "pick_snr", "pick_sdr", "best",
          "si_sdr_by_reference_db"]
POSES = Path(pose_study.__file__).parent / "results" / "wide" / "results.csv"
DEVICE = "optim"  # the pose study's SINR-gradient pose, whose reference rows this run can be checked against


def results_dir(realism: str) -> Path:
    """``results`` under `ideal` (the folder the README cites), ``results-lab`` under `lab`."""
    here = Path(__file__).parent
    return here / ("results" if realism == "ideal" else f"results-{realism}")


def run(out: Path, poses: Path = POSES, limit: int | None = None, realism: str = "lab") -> Path:
    """Measure every geometry of the pose study's wide grid (or the first `limit`) under the `realism` preset into
    ``out/results.csv``."""
    import jax
    import jax.numpy as jnp

    import armear_jax as aj
    from armear_jax import pipeline as P
    from armear_jax import room as R
    from armear_jax import simulation as S
    from studies.folders import claim

    preset = claim(out, realism)
    recorded = load(poses)
    store = ResultStore(out / "results.csv", FIELDS, key_size=2)
    study = pose_study.Study(asr=False)

    @jax.jit
    def picks(spectrum, masks):  # [2]: the estimated-SNR and estimated-SDR picks from one pair of SCMs
        phi_xx, phi_bb = aj.masked_scms(spectrum, masks)
        return jnp.stack([aj.select_reference(phi_xx, phi_bb, criterion=c) for c in ("snr", "sdr")])

    geometries = pose_study.geometries("wide")[:limit]
    snrs = pose_study.GRIDS["wide"]["snrs"]
    started = time.perf_counter()
    for k, g in enumerate(geometries, 1):
        chosen = pose_study.recorded_poses(recorded, g.name)
        if chosen is None or all(store.done(g.name, s) for s in snrs):
            continue
        world = S.make_world(g.talker_doa, g.noise_doa, g.noise, 0.0, seed=g.index, talker_distance=g.distance,
                             face_height=g.face_height)
        speech, _ = study.speech(g)
        device = {DEVICE: R.ArmDevice(tuple(chosen[DEVICE]))}

        def render(snr):  # same seeds at every SNR: the same sources, room and (under `lab`) unit
            scene = dataclasses.replace(world.scene, snr_db=snr)
            return R.render(scene, device, speech, reference=DEVICE, realism=preset)[DEVICE]

        # ideal: the noise image scales with the SNR, so one render at 0 dB serves every SNR; otherwise the
        # floors and the arm's noise keep their physical levels and the converter comes last: one render per SNR
        at_0db = render(0.0) if preset.ideal else None
        rows = []
        for snr in snrs:
            image = render(snr) if at_0db is None else at_0db
            noise = image.noise if at_0db is None else at_0db.noise * np.float32(10 ** (-snr / 20))
            mixture = image.speech + noise
            spectrum = aj.stft(jnp.asarray(mixture))
            masks = study.masker(P.Recording(mixture, np.zeros(7), image.speech, noise), spectrum)
            scores = [float(aj.si_sdr(P.enhance(spectrum, masks, r, mixture.shape[-1])[0], image.speech[r]))
                      for r in range(mixture.shape[0])]
            pick_snr, pick_sdr = (int(v) for v in picks(spectrum, masks))
            rows.append(dict(geometry=g.name, snr_db=snr, distance=g.distance, noise=g.noise,
                             seconds=len(speech) / aj.SAMPLE_RATE, pick_snr=pick_snr + 1, pick_sdr=pick_sdr + 1,
                             best=int(np.argmax(scores)) + 1,
                             si_sdr_by_reference_db=" ".join(f"{v:.4f}" for v in scores)))
        store.add_many(rows)
        elapsed = time.perf_counter() - started
        print(f"[{k}/{len(geometries)}] {g.name}: elapsed {elapsed / 60:.1f} min", flush=True)
    return out / "results.csv"
