"""Test settings: strict rank and dtype promotion (as equinox/diffrax), float64 available."""

import os

os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=true")
os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; must precede the first `import mujoco`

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
