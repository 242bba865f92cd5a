"""Test settings: strict rank and dtype promotion (as equinox/diffrax), float64 available."""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")
os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede the first `import mujoco`
# One XLA compilation cache for this checkout, shared by both xdist workers and every CLI subprocess (they
# inherit the environment): each program compiles once per run instead of once per process. A fresh clone
# starts it empty, as CI does; delete .cache/ to time a cold run.
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(os.path.dirname(__file__), "..", ".cache", "jax"))
# Every program, the small eager ones included: a CLI subprocess compiles hundreds of them (about 20 s of its
# start-up), which the cache turns into file reads.
os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

import jax
import numpy as np
import pytest

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_rank_promotion", "raise")
jax.config.update("jax_numpy_dtype_promotion", "strict")


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def random_stft(rng, c=4, f=33, t=20, dtype=np.complex128):
    return (rng.standard_normal((c, f, t)) + 1j * rng.standard_normal((c, f, t))).astype(dtype)


USER_TALKER_DOA = 60.0
OPTIMISE_SCENE = ["--talker", "0.75,1.3,0.85", "--noise=-1.9,-0.68,0.25,drill"]


@pytest.fixture(scope="session")
def recording(tmp_path_factory):
    """A 16-channel scene rendered once: talker at 60 deg, drill noise at 250 deg, the arm at Stat. 1.

    0 dB on sub-array A: at 10 dB mic 16 already reads ~11 dB SI-SDR, above what the MVDR reaches on this
    2.2 s, RT60 0.4 s clip even with oracle masks (~7.4 dB), so "enhancement improves" needs a noisy input.
    """
    import json

    import soundfile as sf
    from scipy.signal import resample_poly

    from armear_jax import arm, datasets
    from armear_jax import simulation as S

    speech = datasets.embedded_speech("test")[0].load()
    world = S.make_world(talker_doa=USER_TALKER_DOA, noise_doa=250.0, noise_kind="drill", snr_db=0.0, seed=0)
    mics = S.SimulatedMicrophones(world.scene, speech)
    rec = mics.record(arm.named_pose("stat_1"))
    root = tmp_path_factory.mktemp("user_data")
    audio = np.asarray(rec.audio, np.float32)
    sf.write(root / "in16.wav", audio.T, 16000, subtype="FLOAT")
    sf.write(root / "in48.wav", resample_poly(audio, 3, 1, axis=-1).astype(np.float32).T, 48000, subtype="FLOAT")
    sf.write(root / "stereo.wav", audio[:2].T, 16000, subtype="FLOAT")
    (root / "pose.json").write_text(json.dumps({"q_deg": [0, 15, 180, -130, 0, 55, 90]}))
    return root, audio, np.asarray(rec.speech, np.float32)


@pytest.fixture(scope="session")
def optimised_pose(tmp_path_factory):
    """One `armear optimise-pose` run on `OPTIMISE_SCENE` (its defaults: the expected-SDR search, here 2 starts x 4
    steps, then the rendered check of the paper's pose, the starts' ends and 2 neighbours; refined 2 steps on the
    rendered SI-SDR in a room of RT60 0.2 s, whose shorter RIRs halve the refinement's cost), shared by the
    optimiser's and the pose-file tests: its stdout, the pose file it wrote and that file's JSON."""
    import json
    import subprocess
    import sys

    out = tmp_path_factory.mktemp("optimised") / "pose.json"
    env = dict(os.environ, JAX_PLATFORMS="cpu", MUJOCO_GL="egl")
    run = subprocess.run([sys.executable, "-m", "armear_jax.cli", "optimise-pose", *OPTIMISE_SCENE, "--starts", "2",
                          "--steps", "4", "--select", "2", "--refine", "2", "--realisations", "1",
                          "--rt60", "0.2",
                          "--out", str(out)], capture_output=True, text=True, env=env, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    return run.stdout, out, json.loads(out.read_text())
