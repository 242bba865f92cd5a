"""The synthetic examples the docstrings are built on."""


def test_example_scms_are_a_rank_one_speech_and_a_full_rank_noise_scm():
    """Kills: a speech SCM that is not d d^H, a noise SCM that is not Hermitian positive definite (the doctests
    built on them would then show the MVDR on an ill-posed problem)."""
    import numpy as np

    from armear_jax.synthetic import example_scms

    d, phi_xx, phi_bb = (np.asarray(a) for a in example_scms(9, 4, 8))
    assert d.shape == (9, 4) and phi_xx.shape == phi_bb.shape == (9, 4, 4)
    np.testing.assert_allclose(np.abs(d), 1.0, rtol=1e-12)
    np.testing.assert_allclose(phi_xx, d[:, :, None] * np.conj(d[:, None, :]), rtol=1e-12)
    np.testing.assert_allclose(phi_bb, np.conj(np.swapaxes(phi_bb, 1, 2)), atol=1e-12)
    assert np.linalg.eigvalsh(phi_bb).min() > 0 and np.linalg.matrix_rank(phi_xx[0]) == 1
