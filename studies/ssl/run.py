"""The paper's SSL experiment (its ER₁₅ table) in simulation.

The arm in Stat. 1; speech from the paper's 18 DoAs, noise from its 18 DoAs, six noise types, SNR -5 to
10 dB on sub-array A (the paper's rule); sub-arrays A and B localise with the whitened SRP-PHAT of online
SCMs (α = 0.1, icosphere of 2,562 directions, median azimuth over frames) from oracle or DNN masks.
Baselines on the same mixtures: plain SRP-PHAT (same grid and frames, no masks) and pyroomacoustics' SRP
(its 3-D grid of 2,562 points, the whole utterance). The speech and noise images are rendered once per
source position (order 6 + the diffuse tail, RT60 0.4 s) and mixed per case, so the grid costs
18 + 18 x 6 renders; the localisation runs `batch` mixtures at a time through one jitted, vmapped call
(the GPU runs the paper grid this way).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from armear_jax.room.industrial import NOISE_TYPES
from studies.evaluation_data import TEST_VOICES, voice_speech

FIELDS = ["speech_doa", "noise_doa", "noise", "snr_db", "masks", "truth_deg", "whitened_deg", "whitened_error_deg",
          "plain_deg", "plain_error_deg", "pra_deg", "pra_error_deg"]
NOISES = NOISE_TYPES  # the paper's six, in one place: armear_jax.room.industrial
GRIDS = {
    "quick": dict(speech=(0.0, 60.0, 120.0, 180.0, 240.0, 300.0), noise=(30.0, 150.0, 270.0),
                  kinds=("drill", "compressed_air", "mine_noise"), snrs=(-5.0, 0.0, 5.0, 10.0), pra_every=1),
    "paper": dict(speech=tuple(float(d) for d in range(0, 360, 20)), noise=tuple(float(d) for d in range(10, 360, 20)),
                  kinds=NOISES, snrs=(-5.0, 0.0, 5.0, 10.0), pra_every=7),  # 7: coprime with the 6 noise types
}
# The quick grid takes the three broadband noises: against the low-frequency ones (vacuum pump, engine) every
# method finds the talker at every SNR, so they show no trend (studies/ssl/README.md).
SECONDS = 3.0  # the paper's three-second segment
# SCAN_ONLY: the studies run the masker on the scan backend on every machine. The first GPU run of the paper grid
# (cuDNN backend, 1,024 sequences per call) gave DNN-mask azimuths that CPU reruns of the same mixtures do not
# reproduce (they matched plain SRP-PHAT, as if the masks were empty), while the oracle and plain rows agreed;
# gpu_run.sh compares the two backends: on jax 0.11.2 / H100 they differ by up to 0.98 at 4 and 256 sequences, so the
# library's "auto" now means the scan everywhere (armear_jax.mask_net).


def speech_voice(doa: float) -> int:
    """Which test voice talks from `doa`: the voices rotate over the paper's 20-degree DoA steps."""
    return int(round(doa / 20.0)) % len(TEST_VOICES)


def _error(estimate, truth):
    from armear_jax.grids import azimuth_error_deg

    return azimuth_error_deg(estimate, truth)


class Images:
    """Speech and noise images at the Stat. 1 mics, rendered once per source position and kind."""

    def __init__(self, seed: int = 0, realism=None):
        import jax.numpy as jnp

        from armear_jax import arm as A
        from armear_jax import datasets as D
        from armear_jax import room as R

        self.model = A.build_arm()
        self.q = A.named_pose("stat_1")
        self.mics = A.mic_positions(self.model, jnp.asarray(self.q, jnp.float32))  # nominal: what SSL steers with
        self.device = R.ArmDevice(tuple(map(float, self.q)))
        self.realism = R.IDEAL if realism is None else realism
        self.n = int(SECONDS * 16000)
        # Three held-out test voices, rotating over the speech DoAs (studies.evaluation_data).
        self.speech = [R.dry_speech(voice_speech(k, SECONDS)[0], self.realism) for k in range(len(TEST_VOICES))]
        self.seed = seed
        self._cache: dict = {}
        self.R = R

    def _render(self, position, signal, key):
        import jax
        import jax.numpy as jnp

        R = self.R
        scene = R.Scene(R.Talker(tuple(position)), ())
        room = scene.room()
        axis = jnp.asarray(scene.talker.facing(), jnp.float32)
        length = int(np.ceil((0.05 + scene.rt60) * 16000))
        mics, patterns = R.device_geometry(self.device, realism=self.realism)  # as built: true positions, links
        image = R.render_images(room, jnp.asarray(position, jnp.float32), mics, jnp.asarray(signal, jnp.float32),
                                jax.random.PRNGKey(key), length, scene.order, scene.tail,
                                source_pattern=R.LOUDSPEAKER, source_axis=axis, **patterns)
        return np.asarray(image)

    def record(self, speech: np.ndarray, noise: np.ndarray, case_key: int) -> tuple[np.ndarray, np.ndarray]:
        """What the 16 mics record of a mixture's images (`room.record`: floors, mic errors, converter), with the
        arm's own noise when the realism has it (one realisation: the arm holds Stat. 1 throughout)."""
        import jax

        if self.realism.ego_noise:
            if "ego" not in self._cache:
                room = self.R.Scene(self.R.Talker((1.0, 0.0, 0.0)), ()).room()
                self._cache["ego"] = self.R.ego_noise_image(room, self.device, self.realism, jax.random.PRNGKey(7),
                                                            self.n, int(np.ceil(0.45 * 16000)))
            noise = noise + self._cache["ego"]
        return self.R.record(self.device, speech, noise, jax.random.PRNGKey(case_key), self.realism)

    def speech_image(self, doa: float) -> np.ndarray:
        key = ("speech", doa)
        if key not in self._cache:
            position = self.R.position_from_doa(doa, 1.5, 0.85 - 0.05)
            self._cache[key] = self._render(position, self.speech[speech_voice(doa)], int(doa) + 1)
        return self._cache[key]

    def noise_image(self, doa: float, kind: str) -> np.ndarray:
        key = ("noise", doa, kind)
        if key not in self._cache:
            position = self.R.position_from_doa(doa, 2.0, 0.25)
            signal = self.R.dry_noise(self.R.evaluation_noise(kind, self.n, self.seed), self.realism)
            self._cache[key] = self._render(position, signal, 1000 + int(doa) * 7 + NOISES.index(kind))
        return self._cache[key]


class Localiser:
    """Batched SSL on sub-arrays A+B: whitened (masks) and plain SRP-PHAT medians, pyroomacoustics' SRP."""

    def __init__(self, mics, masker, localiser: str = "whitened-srp-phat"):
        import jax
        import jax.numpy as jnp

        import armear_jax as aj

        self.grid = aj.icosphere(4)
        self.weights = aj.srp_weights(mics[:8], self.grid)
        self.masker = masker
        def one(spectrum, masks, weights, grid):  # steering as arguments, not constants XLA would fold
            whitened = aj.localisation_map(spectrum, aj.pool_masks(masks), weights, 0.1, localiser)
            plain = aj.srp_phat_map(spectrum, weights)
            return (aj.median_azimuth(aj.frame_azimuths(whitened, grid)),
                    aj.median_azimuth(aj.frame_azimuths(plain, grid)))

        self._batch = jax.jit(jax.vmap(one, in_axes=(0, 0, None, None)))
        self._stft = jax.jit(jax.vmap(aj.stft))
        self._irm = jax.jit(jax.vmap(aj.ideal_ratio_mask))
        self.mics = np.asarray(mics[:8], np.float64)
        self.jnp = jnp

    def __call__(self, speech: np.ndarray, noise: np.ndarray, masks: str, with_pra: np.ndarray):
        """Azimuths (deg) for a batch: speech, noise ``[B, 8, N]`` -> (whitened [B], plain [B], pra [B]);
        pyroomacoustics' SRP runs only where `with_pra` ``[B]`` is true (nan elsewhere), in worker processes."""
        jnp = self.jnp
        spectrum = self._stft(jnp.asarray(speech + noise))
        pending = {}
        if with_pra.any():
            host = np.asarray(spectrum)
            pending = {i: self._pool().submit(_pra_azimuth, self.mics, host[i]) for i in np.flatnonzero(with_pra)}
        if masks == "oracle":
            m = self._irm(self._stft(jnp.asarray(speech)), self._stft(jnp.asarray(noise)))
        else:
            b, c = spectrum.shape[:2]
            m = self.masker(spectrum.reshape(b * c, *spectrum.shape[2:])).reshape(spectrum.shape)
        whitened, plain = self._batch(spectrum, m, self.weights, self.grid)
        pra = np.full(len(speech), np.nan)
        for i, future in pending.items():
            pra[i] = future.result()
        return np.rad2deg(np.asarray(whitened)) % 360, np.rad2deg(np.asarray(plain)) % 360, pra

    def _pool(self):
        if not hasattr(self, "_executor"):  # spawned, not forked: the parent runs JAX threads
            import multiprocessing
            import os
            from concurrent.futures import ProcessPoolExecutor

            workers = max(1, min(16, (os.cpu_count() or 2) - 1))
            self._executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        return self._executor

    def close(self) -> None:
        if hasattr(self, "_executor"):
            self._executor.shutdown()
            del self._executor


_PRA_DOA = {}


def _pra_azimuth(mics: np.ndarray, spectrum: np.ndarray) -> float:
    """pyroomacoustics' SRP azimuth (deg) of one spectrum ``[C, F, T]`` on its 2,562-point sphere (worker side)."""
    import pyroomacoustics as pra

    if "srp" not in _PRA_DOA:
        _PRA_DOA["srp"] = pra.doa.algorithms["SRP"](mics.T, 16000, 512, c=343.0, num_src=1, dim=3, n_grid=2562)
    _PRA_DOA["srp"].locate_sources(spectrum, freq_bins=np.arange(1, 257))
    return float(np.rad2deg(_PRA_DOA["srp"].azimuth_recon[0])) % 360


def cases(grid: str, snrs=None):
    g = GRIDS[grid]
    for snr in g["snrs"] if snrs is None else [s for s in g["snrs"] if s in snrs]:
        for s in g["speech"]:
            for d in g["noise"]:
                for kind in g["kinds"]:
                    yield s, d, kind, snr


def run(grid: str, out: Path, batch: int = 16, masks=("oracle", "dnn"), realism: str = "lab", snrs=None,
        localiser: str = "whitened-srp-phat", limit: int | None = None) -> Path:
    """Run (or resume) the grid under the `realism` preset (only its `snrs`, if given); one CSV row per mixture
    and mask kind; `limit`: only the first mixtures. The masked method is the named `localiser` (`armear_jax.LOCALISERS`; the paper's whitened
    SRP-PHAT by default): its estimates fill the ``whitened_*`` columns, and ``methods.json`` names it."""
    import jax
    from functools import partial

    from armear_jax import mask_net
    from armear_jax.room.scenes import noise_gain
    from studies.folders import claim, claim_methods
    from studies.store import ResultStore

    preset = claim(out, realism)
    claim_methods(out, {"localiser": localiser}, {"localiser": "whitened-srp-phat"})
    store = ResultStore(out / "results.csv", FIELDS, key_size=5)
    images = Images(realism=preset)
    config, variables = mask_net.load_mask_net(backend="scan")  # see SCAN_ONLY
    predict = jax.jit(partial(mask_net.predict_masks, config))
    localise = Localiser(images.mics, lambda spectrum: predict(variables, spectrum), localiser)
    every = GRIDS[grid]["pra_every"]
    rank = {c: i for i, c in enumerate(cases(grid))}  # pyroomacoustics on every `every`-th case of the grid
    todo = [(c, m) for c in list(cases(grid, snrs))[:limit] for m in masks if not store.done(*c, m)]
    total, start = len(todo), time.perf_counter()
    chosen = len(list(cases(grid, snrs))[:limit]) * len(masks)
    print(f"{total} mixtures x masks to do ({chosen - total} done earlier)", flush=True)
    try:
        for k in range(0, total, batch):
            chunk = todo[k:k + batch]
            for kind in masks:
                part = [(c, m) for c, m in chunk if m == kind]
                if not part:
                    continue
                speech, noise, use_pra = [], [], []
                for (s, d, noise_kind, snr), _ in part:
                    use_pra.append(kind == "oracle" and rank[(s, d, noise_kind, snr)] % every == 0)
                    x = images.speech_image(s)
                    b = images.noise_image(d, noise_kind)
                    gain = noise_gain(x[:4], b[:4], snr)
                    x, b = images.record(x, gain * b, rank[(s, d, noise_kind, snr)])  # the same per mask kind
                    speech.append(x[:8])
                    noise.append(b[:8])
                w, p, r = localise(np.stack(speech), np.stack(noise), kind, np.array(use_pra))
                for i, ((s, d, noise_kind, snr), _) in enumerate(part):
                    truth = s % 360
                    store.add(dict(speech_doa=s, noise_doa=d, noise=noise_kind, snr_db=snr, masks=kind, truth_deg=truth,
                                   whitened_deg=w[i], whitened_error_deg=_error(w[i], truth), plain_deg=p[i],
                                   plain_error_deg=_error(p[i], truth), pra_deg=r[i] if use_pra[i] else "",
                                   pra_error_deg=_error(r[i], truth) if use_pra[i] else ""))
            done = min(k + batch, total)
            elapsed = time.perf_counter() - start
            print(f"[{done}/{total}] {elapsed / 60:.1f} min, ETA {elapsed / done * (total - done) / 60:.1f} min", flush=True)
    finally:
        localise.close()
    return store.path
