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
    # Two float32 programs: the gate pre-activations are 257-term dot products with Σ|w x| up to 36, so two
    # summation orders differ by up to about √257 · 6e-8 · 36 ≈ 3.5e-5 (the gates' slopes are <= 1; measured
    # 1.4e-7); the bound is 5e-5, while a missing bias, a transposed W_hh or swapped gates move it by > 0.2.
    np.testing.assert_allclose(ours, ref, atol=5e-5)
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
    # eval mode: channels interact only through the one level gain `normalise_level` applies to all of them
    features = jnp.swapaxes(M.log_magnitude(M.normalise_level(spectrum)), 1, 2)
    one = M.MaskNet(config).apply(variables, features[3:4])
    np.testing.assert_allclose(masks[3], jnp.swapaxes(one[0], 0, 1), atol=1e-5)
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


@pytest.fixture(scope="module")
def held_out_mixtures():
    """8 single-channel 3 s mixtures the shipped masker never saw: held-out test speakers and texts, test-split
    noise realisations (`room.evaluation_noise`), rooms from another RIR seed; SNR -5 to 5 dB."""
    from armear_jax import room as R
    from training import data as TD

    segment = 3 * 16000
    from armear_jax import datasets as D

    speech, speech_lengths = TD._pad_rows([u.load() for u in D.embedded_speech("test")], segment)
    noises = [R.evaluation_noise(kind, 6 * 16000, index) for kind in R.NOISE_TYPES for index in (0, 1)]
    noise, noise_lengths = TD._pad_rows(noises, segment)
    rirs = TD.simulate_rirs(seed=9_001, count=4)
    banks = TD.Banks(*(jnp.asarray(x) for x in (speech, speech_lengths, noise, noise_lengths)), jnp.asarray(rirs))
    keys = jax.random.split(jax.random.PRNGKey(5), 8)
    augment = TD.Augment(snr_db=(-5.0, 5.0), gain_db=(0.0, 0.0))  # with room tone and self-noise, as recorded
    return jax.vmap(lambda k: TD.mixture(banks, k, segment, augment, 1.0))(keys)  # 2 x [8, N]


def test_shipped_masks_beat_a_constant_mask_on_held_out_mixtures(held_out_mixtures):
    """The shipped `small` masker against the constant mask 0.5 (whose masked output is the mixture): at least
    4 dB more SI-SDR on average and half the constant mask's MSE to the IRM (a masker that ignores its input
    gains 0 dB; the card's figures per condition are in docs/masker_card.md)."""
    from armear_jax import istft, si_sdr, stft
    from armear_jax.masks import ideal_ratio_mask

    x, b = held_out_mixtures
    config, variables = M.load_mask_net()
    spec_x, spec_b = stft(x), stft(b)
    spec_y = spec_x + spec_b
    masks = jax.jit(M.predict_masks, static_argnums=0)(config, variables, spec_y)  # the 8 mixtures as 8 channels
    irm = ideal_ratio_mask(spec_x, spec_b)
    gain = jax.vmap(si_sdr)(istft(masks.astype(spec_y.dtype) * spec_y, x.shape[-1]), x) - jax.vmap(si_sdr)(x + b, x)
    assert float(jnp.mean(gain)) > 4.0, np.asarray(gain)
    assert float(jnp.mean((masks - irm) ** 2)) < 0.5 * float(jnp.mean((0.5 - irm) ** 2))


def test_shipped_masks_do_not_depend_on_the_input_level(held_out_mixtures):
    """A card's gain is the user's choice: masks for the recording scaled by 1e-4 ... 1e4 agree within 1e-4
    (float32 rounding of the gain moves log|Y| by about 1e-7; through two BLSTM layers the masks move by about
    2e-7 here; without the level normalisation they move by up to 0.02 at a gain of 1: the bound is 1e-4)."""
    from armear_jax import stft

    x, b = held_out_mixtures
    config, variables = M.load_mask_net()
    spec_y = stft(x[:2] + b[:2])
    predict = jax.jit(M.predict_masks, static_argnums=0)
    base = predict(config, variables, spec_y)
    for gain in (1e-4, 1e-2, 1e2, 1e4):
        scaled = predict(config, variables, spec_y * jnp.complex64(gain))
        assert float(jnp.max(jnp.abs(scaled - base))) < 1e-4, gain
