"""Input validation: shape errors at trace time, value errors eagerly or under jit.

Shape and dtype problems raise `ValueError` while tracing, naming what arrived and what
was expected. Value problems (non-finite audio) raise `ValueError` on concrete arrays and,
inside `jax.jit`, an equinox runtime error carrying the same message.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


def _describe(x) -> str:
    return f"shape {tuple(jnp.shape(x))}, dtype {jnp.result_type(x)}"


def check_rank(x, rank: int, name: str, layout: str):
    """Raise `ValueError` unless `x` has `rank` axes; `layout` names them, e.g. ``"[C, F, T]"``."""
    if jnp.ndim(x) != rank:
        raise ValueError(f"`{name}` must be {layout} ({rank}-D); got {_describe(x)}.")
    return x


def check_axis(x, axis: int, size: int, name: str, layout: str, what: str):
    """Raise `ValueError` unless ``x.shape[axis] == size`` (`what` says where `size` came from)."""
    if jnp.shape(x)[axis] != size:
        raise ValueError(
            f"`{name}` must be {layout} with {size} along axis {axis} ({what}); got {_describe(x)}."
        )
    return x


def check_same_shape(a, b, name_a: str, name_b: str):
    """Raise `ValueError` unless `a` and `b` have the same shape."""
    if jnp.shape(a) != jnp.shape(b):
        raise ValueError(
            f"`{name_a}` and `{name_b}` must have the same shape; got {tuple(jnp.shape(a))} and "
            f"{tuple(jnp.shape(b))}."
        )


def check_floating(x, name: str):
    """Raise `ValueError` unless `x` is a real floating array."""
    if not jnp.issubdtype(jnp.result_type(x), jnp.floating):
        raise ValueError(f"`{name}` must be real floating point; got {_describe(x)}.")


def check_complex(x, name: str):
    """Raise `ValueError` unless `x` is a complex array."""
    if not jnp.issubdtype(jnp.result_type(x), jnp.complexfloating):
        raise ValueError(f"`{name}` must be complex (an STFT or SCM); got {_describe(x)}.")


def check_finite(x: jax.Array, name: str) -> jax.Array:
    """Return `x`, refusing NaN or Inf: `ValueError` eagerly, an equinox error under jit."""
    message = f"`{name}` contains NaN or Inf values; expected finite samples."
    if isinstance(x, jax.core.Tracer):
        return eqx.error_if(x, ~jnp.all(jnp.isfinite(x)), message)
    if not np.all(np.isfinite(np.asarray(x))):
        raise ValueError(message)
    return x
