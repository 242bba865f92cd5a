"""Constants and helpers shared by the realism tests (tests/test_realism_*.py)."""

import jax

FS = 16000
P_REF = 20e-6


def key(seed=0):
    return jax.random.PRNGKey(seed)
