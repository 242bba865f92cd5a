"""armear_jax."""
