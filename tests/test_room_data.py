"""Industrial noises, the embedded speech set, folder loaders, and scene rendering with the paper's SNR rule."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import soundfile as sf
from scipy.signal import hilbert

from armear_jax import datasets as D
from armear_jax import room as R
from armear_jax.arm import named_pose
from armear_jax.room.industrial import _mean_power_spectrum

FS = 16000

# (centroid Hz range, flatness range) per type, measured on 5 s at seeds 0-2
SPECTRA = {
    "vacuum_pump": ((150, 400), (0.0, 0.02)),
    "drill": ((1800, 3200), (0.2, 0.7)),
    "engine": ((250, 600), (0.0, 0.05)),
    "electric_noise": ((450, 1400), (0.0, 0.05)),
    "compressed_air": ((4500, 6500), (0.05, 0.4)),
    "mine_noise": ((300, 900), (0.05, 0.35)),
}


def _envelope_peak(x, lo=10.0, hi=80.0):
    e = np.abs(hilbert(x))
    spectrum = np.abs(np.fft.rfft(e - e.mean()))
    f = np.fft.rfftfreq(len(e), 1 / FS)
    band = (f > lo) & (f < hi)
    return f[band][np.argmax(spectrum[band])]


def _frame_modulation(x):
    rms = np.sqrt(np.mean(x[: len(x) // 320 * 320].reshape(-1, 320) ** 2, axis=1))
    return rms.std() / rms.mean()


@pytest.mark.parametrize("kind", R.NOISE_TYPES)
def test_industrial_noise_is_deterministic_and_true_to_its_name(kind):
    x = R.industrial_noise(kind, 5 * FS, seed=0)
    assert x.dtype == np.float32 and x.shape == (5 * FS,) and np.sqrt(np.mean(x**2)) == pytest.approx(1.0, rel=1e-3)
    np.testing.assert_array_equal(x, R.industrial_noise(kind, 5 * FS, seed=0))
    assert not np.allclose(x, R.industrial_noise(kind, 5 * FS, seed=1))
    (c_lo, c_hi), (f_lo, f_hi) = SPECTRA[kind]
    for seed in range(3):
        y = R.industrial_noise(kind, 5 * FS, seed=seed)
        assert c_lo < R.spectral_centroid(y) < c_hi
        assert f_lo <= R.spectral_flatness(y) < f_hi


def test_industrial_noise_temporal_character_and_distinctness():
    noises = {k: R.industrial_noise(k, 5 * FS, seed=0) for k in R.NOISE_TYPES}
    assert 24.0 < _envelope_peak(noises["vacuum_pump"]) < 26.5  # shaft-rate pulsation
    assert 34.0 < _envelope_peak(noises["drill"]) < 46.0  # hammer blows
    assert _frame_modulation(noises["compressed_air"]) > 0.4  # valve bursts
    assert _frame_modulation(noises["electric_noise"]) < 0.1  # steady hum
    assert _frame_modulation(noises["mine_noise"]) > 0.2  # rock impacts
    spectra = {}
    for k, x in noises.items():
        f, p = _mean_power_spectrum(x, FS)
        spectra[k] = 10 * np.log10(p / p.sum() + 1e-12)
    kinds = list(spectra)
    for i, a in enumerate(kinds):
        for b in kinds[i + 1:]:
            assert np.sqrt(np.mean((spectra[a] - spectra[b]) ** 2)) > 5.0, (a, b)  # log-spectral distance, dB
    with pytest.raises(ValueError, match="kind"):
        R.industrial_noise("jackhammer", 100)


def test_every_embedded_utterance_loads_with_its_transcript():
    from armear_jax import splits

    items = D.embedded_speech()
    assert len(items) >= 900 and {u.voice for u in items} == {v for vs in splits.VOICES.values() for v in vs}
    parts = {split: D.embedded_speech(split) for split in splits.SPLITS}
    assert sum(len(p) for p in parts.values()) == len(items)
    texts = {split: {u.text for u in p} for split, p in parts.items()}
    assert not texts["train"] & texts["test"] and not texts["train"] & texts["validation"]
    assert not texts["validation"] & texts["test"]
    total = 0.0
    for u in items:
        audio = u.load()
        assert audio.dtype == np.float32 and audio.ndim == 1 and 0.5 * FS < len(audio) < 8 * FS
        # Vorbis moves the RMS of the 0.05-RMS source by a few per cent at most
        assert np.all(np.isfinite(audio)) and np.sqrt(np.mean(audio**2)) == pytest.approx(0.05, rel=0.05)
        assert len(u.text.split()) >= 3 and u.kind in ("harvard", "everyday", "command")
        total += len(audio) / FS
    assert total > 2000.0
    with pytest.raises(ValueError, match="split"):
        D.embedded_speech("dev")


def _tone(path, seconds=0.5, rate=FS, channels=1):
    x = 0.1 * np.sin(2 * np.pi * 440 * np.arange(int(seconds * rate)) / rate)
    sf.write(path, np.tile(x[:, None], (1, channels)) if channels > 1 else x, rate)


def test_folder_loaders(tmp_path):
    libri = tmp_path / "LibriSpeech/test-clean/84/121123"
    libri.mkdir(parents=True)
    _tone(libri / "84-121123-0000.flac")
    (libri / "84-121123.trans.txt").write_text("84-121123-0000 GO DO YOU HEAR\n")
    (u,) = D.librispeech(tmp_path / "LibriSpeech/test-clean")
    assert u.text == "GO DO YOU HEAR" and u.voice == "84" and u.load().shape == (FS // 2,)

    for d in ("datasets/clean", "datasets/noise"):
        (tmp_path / "dns" / d).mkdir(parents=True)
    _tone(tmp_path / "dns/datasets/clean/clean_fileid_0.wav", rate=48000)
    _tone(tmp_path / "dns/datasets/noise/noise_fileid_0.wav")
    speech, noise = D.dns_challenge(tmp_path / "dns")
    assert len(speech) == 1 and len(noise) == 1 and speech[0].load().shape == (FS // 2,)  # resampled 48 -> 16 kHz

    real = tmp_path / "RIRS_NOISES/real_rirs_isotropic_noises"
    sim = tmp_path / "RIRS_NOISES/simulated_rirs/smallroom/Room001"
    real.mkdir(parents=True)
    sim.mkdir(parents=True)
    _tone(real / "RVB2014_type1_rir_largeroom1_near_angla.wav", channels=8)
    _tone(sim / "Room001-00001.wav")
    (real / "rir_list").write_text("--rir-id large1 --room-id largeroom1 "
                                   "RIRS_NOISES/real_rirs_isotropic_noises/RVB2014_type1_rir_largeroom1_near_angla.wav\n")
    (sim.parent / "rir_list").write_text("--rir-id small-001 --room-id small-Room001 "
                                         "RIRS_NOISES/simulated_rirs/smallroom/Room001/Room001-00001.wav\n")
    rirs = D.slr28_rirs(tmp_path / "RIRS_NOISES")
    assert [(r.id, r.kind) for r in rirs] == [("large1", "real"), ("small-001", "simulated")]
    assert rirs[0].load().shape == (8, FS // 2) and len(D.slr28_rirs(tmp_path, "simulated")) == 1

    plain = tmp_path / "plain"
    plain.mkdir()
    _tone(plain / "a.wav")
    _tone(plain / "b.wav")
    (plain / "transcripts.txt").write_text("a.wav\tstop the arm\n")
    items = D.wav_folder(plain)
    assert [(u.id, u.text) for u in items] == [("a", "stop the arm"), ("b", "")]
    with pytest.raises(FileNotFoundError, match="does not exist"):
        D.librispeech(tmp_path / "missing")
    with pytest.raises(ValueError, match="no LibriSpeech transcripts"):
        D.librispeech(plain)


@functools.lru_cache(maxsize=1)
def _speech():
    return D.embedded_speech("test")[0].load()[: 2 * FS]


def _devices(scene):
    q = tuple(float(v) for v in named_pose("stat_1"))
    return {"optim": R.ArmDevice(q), "square": R.square_array(),
            "shotgun": R.ShotgunMic((0.45, 0.2, 0.45), scene.talker.position)}


def test_paper_mixing_rule_one_gain_for_every_device():
    case = R.TestCase(45.0, 130.0, "drill", 5.0, 0)
    scene = R.case_scene(case, rt60=0.3, order=3)
    out = R.render(scene, _devices(scene), _speech())
    gains = {r.gain for r in out.values()}
    assert len(gains) == 1  # the same noise gain serves every device
    a = out["optim"]
    snr_a = 10 * np.log10(np.sum(a.speech[:4].astype(np.float64) ** 2) / np.sum(a.noise[:4].astype(np.float64) ** 2))
    assert abs(snr_a - 5.0) < 0.1
    for r in out.values():
        np.testing.assert_allclose(r.mixture, r.speech + r.noise, atol=1e-6)
        assert np.all(np.isfinite(r.mixture))
    assert out["square"].mixture.shape == (16, 2 * FS) and out["shotgun"].mixture.shape == (1, 2 * FS)
    again = R.render(scene, _devices(scene), _speech())
    np.testing.assert_array_equal(again["optim"].mixture, a.mixture)  # reproducible from the seeds
    other = R.render(dataclasses.replace(scene, seed=1), _devices(scene), _speech())
    assert not np.allclose(other["optim"].noise, a.noise)


def test_diffuse_noise_source_and_bad_scenes():
    talker = R.Talker((1.2, 0.5, 0.45))
    scene = R.Scene(talker, (R.NoiseSource("engine"),), rt60=0.3, order=2, snr_db=0.0)
    out = R.render(scene, {"square": R.square_array()}, _speech())["square"]
    snr = 10 * np.log10(np.sum(out.speech[:4] ** 2) / np.sum(out.noise[:4] ** 2))
    assert abs(snr) < 0.1
    with pytest.raises(ValueError, match=r"`mics` \[C, 3\]: entries \[0\] lie outside the room"):
        R.render(scene, {"far": R.FixedArray(((3.0, 0.0, 0.3),) + tuple((0.0, 0.1 * i, 0.3) for i in range(1, 4)))},
                 _speech())
    with pytest.raises(ValueError, match="from mic 0"):
        R.render(scene, {"on": R.FixedArray(((1.2, 0.5, 0.45),) + tuple((0.0, 0.1 * i, 0.3) for i in range(1, 4)))},
                 _speech())
    with pytest.raises(ValueError, match="rt60.*positive"):
        R.render(R.Scene(talker, (), rt60=-0.1), {"square": R.square_array()}, _speech())
    with pytest.raises(ValueError, match="sub-array A"):
        R.render(scene, {"shotgun": R.ShotgunMic((0.45, 0.2, 0.45), talker.position)}, _speech())
    with pytest.raises(ValueError, match="kind"):
        R.NoiseSource("hairdryer")


def test_batched_rendering_with_vmap_matches_one_by_one():
    room = R.shoebox((5.0, 5.0, 2.75), rt60=0.3)
    mics = jnp.asarray(R.square_array().positions[:4], jnp.float32)
    sources = jnp.asarray([R.position_from_doa(a, 1.5, 0.45) for a in (0.0, 90.0, 200.0)], jnp.float32)
    signals = jnp.asarray(np.stack([R.industrial_noise("drill", 4000, s) for s in range(3)]))
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    one = functools.partial(R.render_images, rir_length=2000, order=2, tail=True)
    batched = jax.jit(jax.vmap(one, in_axes=(None, 0, None, 0, 0)))(room, sources, mics, signals, keys)
    # Two float32 programs round each image's delay (d·fs/c samples) differently, by about d · 47 · 6e-8; with
    # the image's 1/d gain that is 2.8e-6 per image whatever d, times the drill's slope (up to ~4 per sample at
    # RMS 1): up to ~1e-5 per image, ~6e-5 over the 25 images at random signs (measured 1e-6 to 2e-5 at a 4.4
    # peak, as XLA fuses). The bound is 5e-5 of the peak; a source, signal or tail key crossed between batch
    # entries moves samples by O(1).
    for i in range(3):
        single = np.asarray(one(room, sources[i], mics, signals[i], keys[i]))
        np.testing.assert_allclose(batched[i], single, atol=5e-5 * np.abs(single).max())


def test_paper_grids():
    assert sum(1 for _ in R.ssl_grid(snrs=(0.0,))) == 1944
    assert sum(1 for _ in R.enhancement_grid(snrs=(0.0,))) == 1728
    overall = list(R.overall_grid())
    assert len(overall) == 6 * 4 * 6 * 4 and {(c.speech_doa, c.noise_doa) for c in overall} == set(
        map(lambda p: (float(p[0]), float(p[1])), R.experiments.OVERALL_DOA_PAIRS))
    scene = R.case_scene(R.TestCase(90.0, 270.0, "engine", -5.0, 2))
    np.testing.assert_allclose(scene.talker.position, (0.0, 1.5, 0.85), atol=1e-12)
    assert scene.noises[0].kind == "engine" and scene.snr_db == -5.0


def test_low_frequency_noise_leaves_a_float32_mvdr_that_roundoff_cannot_move():
    """The study geometry where the unfiltered image method (no RIR high-pass) put 58 % of mic 16's energy in the
    0-31 Hz bin at -5 dB (a vacuum pump 2 m away): there a -120 dB white perturbation of the input moved the
    oracle-mask MVDR's SI-SDR by up to 7 dB. High-passed, the bin holds a quarter as much and the SI-SDR stays."""
    import armear_jax as aj
    from armear_jax import pipeline as P
    from armear_jax import simulation as S

    world = S.make_world(135.0, 265.0, "vacuum_pump", -5.0, seed=18, talker_distance=2.0, face_height=0.65)
    r = R.render(world.scene, {"stat_1": R.ArmDevice(tuple(float(v) for v in named_pose("stat_1")))},
                 D.embedded_speech("test")[0].load()[: 3 * FS])["stat_1"]
    spectrum = np.asarray(aj.stft(jnp.asarray(r.mixture)))[aj.REFERENCE_MIC]
    assert np.sum(np.abs(spectrum[0]) ** 2) < 0.25 * np.sum(np.abs(spectrum) ** 2)
    masks = P.oracle_masker(P.Recording(r.mixture, np.zeros(7), r.speech, r.noise), aj.stft(jnp.asarray(r.mixture)))
    rng = np.random.default_rng(0)
    scores = []
    for k in range(3):
        mixture = r.mixture + (k > 0) * 1e-6 * r.mixture.std() * rng.standard_normal(r.mixture.shape)
        out, _ = P.enhance(aj.stft(jnp.asarray(mixture, jnp.float32)), masks, aj.REFERENCE_MIC, mixture.shape[-1])
        scores.append(float(aj.si_sdr(out, r.speech[aj.REFERENCE_MIC])))
    assert np.ptp(scores) < 0.3, scores
