"""The mask network: LSTM against jax.experimental.rnn's reference, streaming, masks, saving and loading."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.experimental import rnn

from armear_jax import mask_net as M


@pytest.mark.parametrize("bidirectional", [True, False])
def test_scan_lstm_matches_the_reference_implementation(bidirectional):
    config = M.MaskNetConfig(hidden=12, bidirectional=bidirectional, backend="scan")
    weights = M.init_mask_net(config, jax.random.PRNGKey(0))["params"]["lstm"]
    x = jax.random.normal(jax.random.PRNGKey(1), (3, 17, 257), jnp.float32)
    ours = M.lstm_layers(weights, x, config)
    w_ih, w_hh, b_ih, b_hh = rnn.unpack_lstm_weights(weights, 257, 12, 2, bidirectional)
    zeros = jnp.zeros((2 * config.directions, 3, 12), jnp.float32)
    ref, _, _ = rnn.lstm_ref(x, zeros, zeros, w_ih, w_hh, b_ih, b_hh, jnp.full((3,), 17, jnp.int32), 257, 12, 2,
                             0.0, bidirectional)
    assert ours.shape == (3, 17, 12 * config.directions)
    np.testing.assert_allclose(ours, ref, atol=2e-6)
    bf16 = M.lstm_layers(weights, x, M.MaskNetConfig(hidden=12, bidirectional=bidirectional,
                                                     compute_dtype="bfloat16"))
    np.testing.assert_allclose(bf16, ref, atol=3e-2)


def test_masks_shapes_range_and_channels_as_one_batch():
    config = M.MaskNetConfig(hidden=8)
    variables = M.init_mask_net(config, jax.random.PRNGKey(0))
    rng = np.random.default_rng(0)
    spectrum = jnp.asarray(rng.standard_normal((16, 257, 30)) + 1j * rng.standard_normal((16, 257, 30)),
                           jnp.complex64)
    masks = jax.jit(M.predict_masks, static_argnums=0)(config, variables, spectrum)
    assert masks.shape == (16, 257, 30) and masks.dtype == jnp.float32
    assert float(masks.min()) > 0.0 and float(masks.max()) < 1.0
    one = M.predict_masks(config, variables, spectrum[3:4])
    np.testing.assert_allclose(masks[3], one[0], atol=1e-5)  # eval mode: channels do not interact
    silent = M.predict_masks(config, variables, jnp.zeros((2, 257, 5), jnp.complex64))
    assert np.all(np.isfinite(silent))
    with pytest.raises(ValueError, match=r"\[C, F, T\]"):
        M.predict_masks(config, variables, spectrum[0])
    with pytest.raises(ValueError, match="257 along axis 2"):
        M.MaskNet(config).apply(variables, jnp.zeros((1, 4, 129)))
    with pytest.raises(ValueError, match="backend"):
        M.MaskNetConfig(backend="cuda")


def test_causal_streaming_equals_the_full_pass():
    config = M.MaskNetConfig(hidden=10, bidirectional=False)
    variables = M.init_mask_net(config, jax.random.PRNGKey(2))
    x = jax.random.normal(jax.random.PRNGKey(3), (4, 25, 257), jnp.float32)
    full = M.MaskNet(config).apply(variables, x)
    state = M.stream_init(config, 4)
    update = jax.jit(M.stream_update, static_argnums=0)
    frames = []
    for t in range(25):
        state, mask = update(config, variables, state, x[:, t])
        frames.append(mask)
    np.testing.assert_allclose(jnp.stack(frames, 1), full, atol=1e-5)
    with pytest.raises(ValueError, match="causal"):
        M.stream_init(M.MaskNetConfig(), 1)


def test_gradients_are_finite_on_silence():
    config = M.MaskNetConfig(hidden=8)
    variables = M.init_mask_net(config, jax.random.PRNGKey(0))

    def loss(params):
        spectrum = jnp.zeros((2, 257, 6), jnp.complex64)
        features = jnp.swapaxes(M.log_magnitude(spectrum), 1, 2)
        masks, _ = M.MaskNet(config).apply({**variables, "params": params}, features, train=True,
                                           mutable=["batch_stats"])
        return jnp.mean(masks**2)

    grads = jax.grad(loss)(variables["params"])
    assert all(np.all(np.isfinite(g)) for g in jax.tree_util.tree_leaves(grads))


def test_save_and_load_round_trip_and_the_shipped_weights(tmp_path):
    config = M.MaskNetConfig(hidden=8, bidirectional=False)
    variables = M.init_mask_net(config, jax.random.PRNGKey(5))
    M.save_mask_net(tmp_path / "net.msgpack", config, variables, {"note": "test"})
    loaded_config, loaded = M.load_mask_net(tmp_path / "net.msgpack")
    assert loaded_config.hidden == 8 and not loaded_config.bidirectional
    for a, b in zip(jax.tree_util.tree_leaves(variables), jax.tree_util.tree_leaves(loaded)):
        np.testing.assert_array_equal(a, b)
    with pytest.raises(FileNotFoundError, match="armear train"):
        M.load_mask_net(tmp_path / "missing.msgpack")
    config, shipped = M.load_mask_net()  # the default: the shipped `small` weights
    assert config.hidden == 256 and config.bidirectional
    size = sum(np.asarray(x).nbytes for x in jax.tree_util.tree_leaves(shipped))
    assert size < 20 * 2**20
