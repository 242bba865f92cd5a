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


def test_scan_lstm_matches_the_reference_and_pytorch_on_the_shipped_weights_at_the_studies_length():
    """The CPU half of the check on where the cuDNN and scan LSTM backends disagree: with the shipped weights, on the
    network's own features over the studies' 375 frames, the scan backend equals JAX's `lstm_ref` and PyTorch's
    `nn.LSTM` (two independent programs of the cuDNN equations). So the 0.98 disagreement seen on the GPU lies in
    the cuDNN path, not in the scan; `benchmarks/masker_backends.py` narrows it down there."""
    torch = pytest.importorskip("torch")
    config, variables = M.load_mask_net(backend="scan")
    rng = np.random.default_rng(3)
    spectrum = jnp.asarray(rng.standard_normal((4, 257, 375)) + 1j * rng.standard_normal((4, 257, 375)), jnp.complex64)
    features = jnp.swapaxes(M.log_magnitude(M.normalise_level(spectrum)), 1, 2)
    norm, stats = variables["params"]["norm"], variables["batch_stats"]["norm"]
    x = ((features - stats["mean"][None, None]) / jnp.sqrt(stats["var"][None, None] + 1e-5) * norm["scale"][None, None]
         + norm["bias"][None, None])
    weights = jnp.asarray(variables["params"]["lstm"])
    ours = np.asarray(jax.jit(M.lstm_layers, static_argnums=2)(weights, x, config))
    h = config.hidden
    w_ih, w_hh, b_ih, b_hh = rnn.unpack_lstm_weights(weights, 257, h, 2, True)
    zeros = jnp.zeros((4, 4, h), jnp.float32)
    ref, _, _ = rnn.lstm_ref(x, zeros, zeros, w_ih, w_hh, b_ih, b_hh, jnp.full((4,), 375, jnp.int32), 257, h, 2,
                             0.0, True)
    net = torch.nn.LSTM(257, h, 2, batch_first=True, bidirectional=True)
    with torch.no_grad():
        for layer in range(2):
            for k, suffix in enumerate(("", "_reverse")):
                for name, part in (("weight_ih", w_ih), ("weight_hh", w_hh), ("bias_ih", b_ih), ("bias_hh", b_hh)):
                    getattr(net, f"{name}_l{layer}{suffix}").copy_(torch.from_numpy(np.array(part[2 * layer + k])))
        theirs = net(torch.from_numpy(np.array(x)))[0].numpy()
    # Outputs lie in (-1, 1); three float32 programs summing in different orders drift apart through the
    # recurrence by about 1e-6 here. 1e-4 is the bar for "agree"; a swapped gate, a missing bias or an
    # unreversed backward direction moves the outputs by more than 0.1.
    np.testing.assert_allclose(ours, np.asarray(ref), atol=1e-4)
    np.testing.assert_allclose(ours, theirs, atol=1e-4)
    assert float(np.abs(ours).max()) > 0.5  # the trained network is driven, not idling near 0
