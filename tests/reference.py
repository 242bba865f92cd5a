"""Plain NumPy loop references, written for clarity, never for speed.

Each mirrors one library function with explicit loops over channels, bins, frames and
pairs, so a vectorisation or sign error in the JAX code shows up as a mismatch.
"""

import numpy as np


def irm(speech, noise):
    c, f, t = speech.shape
    out = np.zeros((c, f, t))
    for k in range(c):
        for i in range(f):
            for j in range(t):
                x, b = abs(speech[k, i, j]), abs(noise[k, i, j])
                out[k, i, j] = 0.0 if x + b == 0 else min(max(x / (x + b), 0.0), 1.0)
    return out


def masked_scms(stft, masks):
    c, f, t = stft.shape
    phi_xx = np.zeros((f, c, c), complex)
    phi_bb = np.zeros((f, c, c), complex)
    for i in range(f):
        for j in range(t):
            x = masks[:, i, j] * stft[:, i, j]
            b = (1 - masks[:, i, j]) * stft[:, i, j]
            phi_xx[i] += np.outer(x, x.conj())
            phi_bb[i] += np.outer(b, b.conj())
    return phi_xx, phi_bb


def online_scms(stft, mask, alpha):
    c, f, t = stft.shape
    phi_xx = np.zeros((f, c, c), complex)
    phi_bb = np.zeros((f, c, c), complex)
    out_xx, out_bb = [], []
    for j in range(t):
        for i in range(f):
            r = np.outer(stft[:, i, j], stft[:, i, j].conj())
            phi_xx[i] = (1 - alpha) * phi_xx[i] + alpha * mask[i, j] * r
            phi_bb[i] = (1 - alpha) * phi_bb[i] + alpha * (1 - mask[i, j]) * r
        out_xx.append(phi_xx.copy())
        out_bb.append(phi_bb.copy())
    return np.array(out_xx), np.array(out_bb)


def srp_power(cross, mic_positions, directions, freqs, c=343.0):
    """E(θ) = Σ_{u≠v} Σ_f Re[exp(-j2πf (r_u - r_v)·θ/c) φ̃_uv(f)] / (2 P F), φ̃ = φ/|φ|.

    `cross`: [F, C, C] cross-spectra (not necessarily Hermitian) on the bins `freqs`.
    """
    nf, nc, _ = cross.shape
    out = np.zeros(len(directions))
    for g, theta in enumerate(directions):
        total = 0.0
        for u in range(nc):
            for v in range(nc):
                if u == v:
                    continue
                tau = (mic_positions[u] - mic_positions[v]) @ theta / c
                for i in range(nf):
                    phi = cross[i, u, v]
                    phi = phi / abs(phi) if abs(phi) > 0 else 0.0
                    total += (np.exp(-2j * np.pi * freqs[i] * tau) * phi).real
        out[g] = total / (nc * (nc - 1) * nf)
    return out


def mvdr(phi_xx, phi_bb, ref, loading):
    f, c, _ = phi_xx.shape
    w = np.zeros((f, c), complex)
    for i in range(f):
        load = loading * np.trace(phi_bb[i]).real / c  # relative only: the loading means the same at any level
        num = np.linalg.solve(phi_bb[i] + load * np.eye(c), phi_xx[i])
        w[i] = num[:, ref] / np.trace(num)
    return w


def output_snr(w, phi_xx, phi_bb):
    s = sum((w[i].conj() @ phi_xx[i] @ w[i]).real for i in range(len(w)))
    n = sum((w[i].conj() @ phi_bb[i] @ w[i]).real for i in range(len(w)))
    return s / n


def output_sdr(w, phi_xx, phi_bb, ref):
    """Broadband target / (distortion + residual noise) of weights `w` against reference `ref`'s image."""
    target = distortion = noise = 0.0
    for i in range(len(w)):
        error = w[i].copy()
        error[ref] -= 1.0
        target += phi_xx[i, ref, ref].real
        distortion += (error.conj() @ phi_xx[i] @ error).real
        noise += (w[i].conj() @ phi_bb[i] @ w[i]).real
    return target / (distortion + noise)


def si_sdr(estimate, reference):
    estimate = estimate - estimate.mean()
    reference = reference - reference.mean()
    alpha = np.dot(estimate, reference) / np.dot(reference, reference)
    target = alpha * reference
    return 10 * np.log10(np.sum(target**2) / np.sum((target - estimate) ** 2))


def mvdr_distortion(phi_xx, phi_bb, ref, loading):
    """Per bin: target power, speech distortion (w - u)^H Φ_XX (w - u) and residual noise w^H Φ_BB w."""
    w = mvdr(phi_xx, phi_bb, ref, loading)
    target, distortion, noise = [], [], []
    for i in range(len(w)):
        e = w[i].copy()
        e[ref] -= 1.0
        target.append(phi_xx[i, ref, ref].real)
        distortion.append((e.conj() @ phi_xx[i] @ e).real)
        noise.append((w[i].conj() @ phi_bb[i] @ w[i]).real)
    return np.array(target), np.array(distortion), np.array(noise)


def _loaded(phi_bb, loading):
    c = phi_bb.shape[-1]
    return phi_bb + loading * np.trace(phi_bb).real / c * np.eye(c)


def gev_ban(phi_xx, phi_bb, ref, loading):
    """GEV-BAN weights [F, C]: SciPy's generalised eigensolver per bin, BAN, phase of wᴴ Φ_XX u_ref set to 0."""
    import scipy.linalg

    f, c, _ = phi_xx.shape
    w = np.zeros((f, c), complex)
    for i in range(f):
        metric = _loaded(phi_bb[i], loading)
        _, vectors = scipy.linalg.eigh(phi_xx[i], metric)  # ascending; B-orthonormal
        e = vectors[:, -1]
        ban = np.sqrt(np.sum(np.abs(metric @ e) ** 2) / c) / (e.conj() @ metric @ e).real
        cross = e.conj() @ phi_xx[i][:, ref]
        w[i] = e * ban * (cross / abs(cross) if abs(cross) > 0 else 1.0)
    return w


def mwf(phi_xx, phi_bb, ref, loading):
    """Multichannel Wiener filter [F, C]: argmin_w E|wᴴ y - x_ref|² = Φ_YY⁻¹ Φ_XX u_ref, per bin."""
    f, c, _ = phi_xx.shape
    return np.stack([np.linalg.solve(phi_xx[i] + _loaded(phi_bb[i], loading), phi_xx[i][:, ref]) for i in range(f)])


def gevd_music(phi_xx, phi_bb, steering, loading):
    """GEVD-MUSIC map [G] of one frame: SciPy's generalised eigenvectors per bin (B-orthonormal), the noise
    subspace all but the largest, P = dᴴB⁻¹d / Σ_noise |dᴴ e_m|², bins weighted by sqrt(λ_max).
    phi_* [F, C, C], steering [F, C, G]."""
    import scipy.linalg

    total, weight = 0.0, 0.0
    for i in range(phi_xx.shape[0]):
        metric = _loaded(phi_bb[i], loading)
        values, vectors = scipy.linalg.eigh(phi_xx[i], metric)
        d = steering[i]
        whitened_power = np.real(np.sum(d.conj() * np.linalg.solve(metric, d), axis=0))
        noise_power = np.sum(np.abs(vectors[:, :-1].conj().T @ d) ** 2, axis=0)
        band = np.sqrt(max(values[-1], 0.0))
        total = total + band * whitened_power / noise_power
        weight += band
    return total / weight
