"""Summary of the held-out pose study (`heldout.py`): rank agreement of the objectives with the rendered metric,
the expected-SDR pose's gains over the paper's pose with intervals, and what the winners exploit.

    python -m studies.pose_optimisation.heldout_summary studies/pose_optimisation/results/heldout-lab

Writes ``summary.md`` and three figures next to the CSVs; everything is recomputed from ``agreement.csv`` and
``gains.csv`` (the pose figures and the objective breakdown from the joint angles the rows recorded).
"""

from __future__ import annotations

import csv
import itertools
import sys
from pathlib import Path

import numpy as np
from scipy.stats import spearmanr

from armear_jax._blocks import write_atomic
from studies.provenance import stale_header, summary_target
from studies.stats import bootstrap_mean, bootstrap_ratio, format_interval

OBJECTIVES = {"expected_db": "expected SDR", "sdr_db": "SDR proxy (distortion-aware)",
              "sinr_db": "SINR proxy"}
NEAR = ("paper", "expected", *(f"perturbed_{k}" for k in range(1, 6)))  # the arm-near poses: the hard ranking
LABELS = {"expected": "expected-SDR pose", "selected": "selected pose"}
DISTANCE_BINS = ((0.0, 1.3, "within reach (< 1.3 m)"), (1.3, 2.0, "1.3-2 m"), (2.0, 9.0, "beyond reach (> 2 m)"))


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _by_scene(rows):
    scenes = {}
    for r in rows:
        scenes.setdefault(r["scene"], {})[r["pose"]] = r
    return scenes


def _draws(row) -> np.ndarray:
    return np.array(row["draws_db"].split(), float)


def _pairwise(predicted, reference) -> tuple[int, int]:
    agree = total = 0
    for i, j in itertools.combinations(range(len(reference)), 2):
        if reference[i] == reference[j]:
            continue
        total += 1
        agree += (predicted[i] - predicted[j]) * (reference[i] - reference[j]) > 0
    return agree, total


def agreement_table(scenes: dict, objectives: dict = OBJECTIVES, near: tuple = NEAR,
                    kinds: tuple = ("all ten poses", "the seven arm poses near the face")) -> tuple[str, dict]:
    """The rank-agreement table (markdown) and its numbers: each of `objectives` (column -> label) against the
    mean of the rendered draws, over all poses and over the `near` ones (the rows' `kinds`)."""
    numbers, lines = {}, []
    for poses_kind, names in zip(kinds, (None, near)):
        for column, label in objectives.items():
            rhos, agree, total = [], 0, 0
            for poses in scenes.values():
                chosen = [p for p in poses if names is None or p in names]
                if len(chosen) < 3:
                    continue
                reference = np.array([_draws(poses[p]).mean() for p in chosen])
                predicted = np.array([float(poses[p][column]) for p in chosen])
                rhos.append(spearmanr(predicted, reference)[0])
                a, t = _pairwise(predicted, reference)
                agree, total = agree + a, total + t
            rho = bootstrap_mean(rhos)
            numbers[(poses_kind, column)] = (rho, agree / max(total, 1), total)
            lines.append(f"| {poses_kind} | {label} | {format_interval(*rho, digits=2)} | "
                         f"{100 * agree / max(total, 1):.0f} % of {total} |")
    header = ("| poses | objective | Spearman with the rendered SI-SDR, mean over scenes [95 % CI] | pairwise "
              "agreement |\n|---|---|---|---|\n")
    return header + "\n".join(lines), numbers


def reliability(scenes: dict) -> dict:
    """How stable the reference is: split-half Spearman of the means of draws 0-3 and 4-7 (Spearman-Brown for
    all eight), and one draw against the mean of the other seven (what one rendered draw achieves)."""
    halves, single = [], []
    for poses in scenes.values():
        draws = np.stack([_draws(r) for r in poses.values()])  # [P, R]
        r = draws.shape[1]
        halves.append(spearmanr(draws[:, : r // 2].mean(1), draws[:, r // 2:].mean(1))[0])
        single.append(np.mean([spearmanr(draws[:, k], np.delete(draws, k, 1).mean(1))[0] for k in range(r)]))
    half = float(np.mean(halves))
    return {"split_half": half, "spearman_brown": 2 * half / (1 + half), "single_draw": float(np.mean(single)),
            "draws": int(draws.shape[1]), "draw_std_db": float(np.mean([np.std(_draws(r), ddof=1) for p in
                                                                        scenes.values() for r in p.values()]))}


def gains_table(rows: list[dict], device: str = "expected") -> tuple[str, dict]:
    """Mean SI-SDR and WER of the paper's pose and `device`, and the paired gains with 95 % intervals."""
    index = {(r["scene"], float(r["snr_db"]), r["device"], r["masks"]): r for r in rows}
    snrs = sorted({float(r["snr_db"]) for r in rows})
    scenes = sorted({r["scene"] for r in rows})
    lines, numbers = [], {}
    for masks in ("oracle", "dnn"):
        cells = []
        for snr in snrs:
            pairs = [(float(index[(s, snr, device, masks)]["si_sdr_db"]), float(index[(s, snr, "paper", masks)]["si_sdr_db"]))
                     for s in scenes if (s, snr, device, masks) in index and (s, snr, "paper", masks) in index]
            if not pairs:
                cells.append("-")
                continue
            gain = bootstrap_mean([a - b for a, b in pairs])
            numbers[("si_sdr", masks, snr)] = gain
            cells.append(f"{np.mean([b for _, b in pairs]):.2f} → {np.mean([a for a, _ in pairs]):.2f}: "
                         f"{format_interval(*gain, digits=2, signed=True)}")
        lines.append(f"| SI-SDR, {masks} masks (dB) | " + " | ".join(cells) + " |")
    cells = []
    for snr in snrs:
        keys = [s for s in scenes if (s, snr, device, "dnn") in index and (s, snr, "paper", "dnn") in index
                and index[(s, snr, device, "dnn")]["wer"] != ""]
        if not keys:
            cells.append("-")
            continue
        words = np.array([float(index[(s, snr, "paper", "dnn")]["words"]) for s in keys])
        ours = np.array([float(index[(s, snr, device, "dnn")]["wer"]) for s in keys]) * words
        paper = np.array([float(index[(s, snr, "paper", "dnn")]["wer"]) for s in keys]) * words
        difference = bootstrap_ratio(ours - paper, words)
        numbers[("wer", "dnn", snr)] = difference
        cells.append(f"{100 * paper.sum() / words.sum():.1f} → {100 * ours.sum() / words.sum():.1f}: "
                     f"{format_interval(*(100 * v for v in difference), digits=1, signed=True)}")
    lines.append("| WER, DNN masks (points) | " + " | ".join(cells) + " |")
    header = ("| measure | " + " | ".join(f"{s:g} dB" for s in snrs) + " |\n|---|" + "---|" * len(snrs) + "\n")
    return header + "\n".join(lines), numbers


def by_distance(rows: list[dict], device: str = "expected") -> str:
    index = {(r["scene"], float(r["snr_db"]), r["device"], r["masks"]): r for r in rows}
    lines = []
    for lo, hi, label in DISTANCE_BINS:
        for masks in ("oracle", "dnn"):
            gains = [float(r["si_sdr_db"]) - float(index[(r["scene"], float(r["snr_db"]), "paper", masks)]["si_sdr_db"])
                     for r in rows if r["device"] == device and r["masks"] == masks and lo <= float(r["distance"]) < hi
                     and (r["scene"], float(r["snr_db"]), "paper", masks) in index]
            scenes = len({r["scene"] for r in rows if lo <= float(r["distance"]) < hi})
            if gains:
                lines.append(f"| {label} | {masks} | {scenes} | "
                             f"{format_interval(*bootstrap_mean(gains), digits=2, signed=True)} |")
    return ("| talker distance | masks | scenes | SI-SDR gain over the paper's pose, all SNRs (dB) [95 % CI] |\n"
            "|---|---|---|---|\n" + "\n".join(lines))


def _features(model, scene_row, q) -> dict:
    """What a pose does: mic 16 to the mouth, the array's aperture, sub-array D's facing, the noise's distance."""
    import jax.numpy as jnp

    from armear_jax import arm as A

    frames = A.forward_kinematics(model, jnp.asarray(q, jnp.float32))
    mics = np.asarray(frames.mic_positions, float)
    face = np.array(scene_row["face"], float)
    mouth = face - np.array([0.0, 0.0, 0.1])
    ref = mics[15]
    d_centre = mics[12:16].mean(0)
    normal = np.cross(mics[13] - mics[12], mics[14] - mics[12])
    facing = abs(float(np.dot(normal, mouth - d_centre))) / (np.linalg.norm(normal) * np.linalg.norm(mouth - d_centre))
    noises = np.array(scene_row["noises"], float).reshape(-1, 3)
    return {"ref_to_mouth_m": float(np.linalg.norm(ref - mouth)),
            "aperture_m": float(np.max(np.linalg.norm(mics[:, None] - mics[None], axis=-1))),
            "d_facing_cos": facing,
            "ref_to_noise_m": float(np.min(np.linalg.norm(noises - ref, axis=-1)))}


def _scene_row(agreement_row) -> dict:
    from studies.pose_optimisation.scenes import development_scenes, heldout_scenes

    index = int(agreement_row["scene"][1:])
    make = development_scenes if agreement_row["scene"].startswith("d") else heldout_scenes
    scene = make(index + 1)[index]
    return {"face": scene.face, "noises": [p for _, p, _ in scene.noises], "scene": scene}


def exploits(scenes: dict, device: str = "expected") -> str:
    """Mean features of the paper's pose and `device` (the expected-SDR pose) over the scenes, and their paired
    difference."""
    from armear_jax import arm as A

    model = A.build_arm()
    table = {}
    for poses in scenes.values():
        if device not in poses or "paper" not in poses:
            continue
        info = _scene_row(poses["paper"])
        for name in ("paper", device):
            q = np.deg2rad(np.array(poses[name]["q_deg"].split(), float))
            for key, value in _features(model, info, q).items():
                table.setdefault((name, key), []).append(value)
    labels = {"ref_to_mouth_m": "mic 16 to the mouth (m)", "aperture_m": "the array's aperture (m)",
              "d_facing_cos": "sub-array D's normal toward the mouth (|cos|)",
              "ref_to_noise_m": "mic 16 to the nearest noise loudspeaker (m)"}
    lines = []
    for key, label in labels.items():
        paper, ours = np.array(table[("paper", key)]), np.array(table[(device, key)])
        lines.append(f"| {label} | {paper.mean():.2f} | {ours.mean():.2f} | "
                     f"{format_interval(*bootstrap_mean(ours - paper), digits=2, signed=True)} |")
    return (f"| feature | paper's pose | {LABELS[device]} | difference [95 % CI] |\n|---|---|---|---|\n"
            + "\n".join(lines))


def breakdown(scenes: dict, out: Path, device: str = "expected", figure: str = "poses_by_scene_type.png") -> str:
    """Per-pose breakdown of the objective in one scene of each distance class: target, distortion and residual
    noise powers (dB re the target) for the paper's pose and `device` (the expected-SDR pose); and the pose
    figure, `out` / `figure`."""
    import jax.numpy as jnp
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O
    from armear_jax.beamforming import predicted_distortion
    from armear_jax.room.realism import LAB
    from armear_jax.room.scenes import arm_scatterers

    model = A.build_arm()
    chosen = {}
    for name, poses in scenes.items():
        if device not in poses:
            continue
        distance = float(poses["paper"]["distance"])
        for lo, hi, label in DISTANCE_BINS:
            if lo <= distance < hi and label not in chosen:
                chosen[label] = poses
    fig, axes = plt.subplots(2, len(chosen), figsize=(5 * len(chosen), 9), squeeze=False)
    lines = []
    for column, (label, poses) in enumerate(chosen.items()):
        info = _scene_row(poses["paper"])
        scene = info["scene"]
        world = scene.world(float(poses["paper"]["snr_db"]))
        pose_scene = O.pose_scene(world.scene, directivity=True, realism=LAB, order=O.EXPECTED_ORDER,
                                  freqs=O.EXPECTED_BINS)
        for name, colour in (("paper", "tab:orange"), (device, "tab:blue")):
            q = np.deg2rad(np.array(poses[name]["q_deg"].split(), float))
            frames = A.forward_kinematics(model, jnp.asarray(q, jnp.float32))
            links = arm_scatterers(model, frames, dtype=jnp.float32)
            target, distortion, noise = (float(np.sum(np.asarray(x))) for x in predicted_distortion(
                *O.expected_scms(pose_scene, frames.mic_positions, links), pose_scene.reference))
            rendered = _draws(poses[name]).mean()
            lines.append(f"| {scene.name}, {label} | {name} | {10 * np.log10(distortion / target):.1f} | "
                         f"{10 * np.log10(noise / target):.1f} | {float(poses[name]['expected_db']):.2f} | "
                         f"{rendered:.2f} |")
            mics = np.asarray(frames.mic_positions)
            starts, ends = np.asarray(frames.capsule_start), np.asarray(frames.capsule_end)  # the links
            for row, (i, j, axis_label) in enumerate(((0, 1, "y (m)"), (0, 2, "z (m)"))):
                ax = axes[row, column]
                ax.scatter(mics[:, i], mics[:, j], s=14, color=colour, label=f"{name} ({rendered:.1f} dB rendered)")
                ax.scatter(mics[15, i], mics[15, j], s=60, marker="*", color=colour)
                for a, b in zip(starts, ends):
                    ax.plot([a[i], b[i]], [a[j], b[j]], color=colour, lw=2, alpha=0.5)
                ax.set(xlabel="x (m)", ylabel=axis_label)
        for row, (i, j) in enumerate(((0, 1), (0, 2))):
            ax = axes[row, column]
            ax.scatter([scene.face[i]], [scene.face[j]], marker="o", s=120, color="k", label="face")
            for _, p, _ in scene.noises:
                ax.scatter([p[i]], [p[j]], marker="s", s=80, color="tab:red", label="noise")
            ax.set_aspect("equal", adjustable="datalim")
        axes[0, column].set_title(f"{scene.name}: {label}, RT60 {scene.rt60:.2f} s")
        axes[0, column].legend(fontsize=7)
    fig.suptitle(f"paper's pose (orange), {LABELS[device]} (blue), * mic 16\nplan view (top), side view (bottom)")
    fig.tight_layout()
    fig.savefig(out / figure, dpi=100)
    plt.close(fig)
    return ("| scene | pose | distortion (dB re target) | residual noise (dB re target) | expected SDR (dB) | "
            "rendered SI-SDR, mean of draws (dB) |\n|---|---|---|---|---|---|\n" + "\n".join(lines))


def gain_points(gains: list[dict], device: str, masks: str) -> list[tuple[float, float]]:
    """``(talker distance, SI-SDR gain of `device` over the paper's pose)`` for every (scene, SNR) row."""
    index = {(r["scene"], r["snr_db"], r["device"], r["masks"]): r for r in gains}
    return [(float(r["distance"]), float(r["si_sdr_db"]) - float(index[(r["scene"], r["snr_db"], "paper", masks)]
                                                                 ["si_sdr_db"]))
            for r in gains if r["device"] == device and r["masks"] == masks]


def _figures(scenes: dict, gains: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for ax, (column, label) in zip(axes, OBJECTIVES.items()):
        for poses in scenes.values():
            reference = np.array([_draws(r).mean() for r in poses.values()])
            predicted = np.array([float(r[column]) for r in poses.values()])
            ax.scatter(predicted - predicted.mean(), reference - reference.mean(), s=8, alpha=0.6)
        ax.set(xlabel=f"{label}, centred per scene (dB)", ylabel="rendered SI-SDR, mean of draws, centred (dB)")
    fig.suptitle("held-out scenes: each objective against the rendered metric (one colour per scene)")
    fig.tight_layout()
    fig.savefig(out / "objective_vs_rendered.png", dpi=100)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for masks, marker in (("oracle", "o"), ("dnn", "^")):
        points = gain_points(gains, "expected", masks)
        if points:
            ax.scatter(*zip(*points), marker=marker, alpha=0.6, label=f"{masks} masks")
    ax.axhline(0, color="k", lw=0.8)
    ax.axhline(2, color="k", lw=0.8, ls="--", label="the issue's 2 dB")
    ax.set(xlabel="talker distance from the base (m)", ylabel="SI-SDR gain over the paper's pose (dB)",
           title="expected-SDR pose against the paper's, held-out scenes, every SNR")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "gain_vs_distance.png", dpi=100)
    plt.close(fig)


def summarise(out) -> str:
    out = Path(out)
    target, reason = summary_target(out / "agreement.csv", out, "pose_heldout")
    scenes = _by_scene(_rows(out / "agreement.csv"))
    gains = _rows(out / "gains.csv") if (out / "gains.csv").exists() else []
    table, _ = agreement_table(scenes)
    stable = reliability(scenes)
    times = [float(r["expected_ms"]) for p in scenes.values() for r in p.values()]
    parts = [stale_header(reason) if reason else "",
             f"### Held-out pose study: {len(scenes)} scenes ({out.name})", "",
             "#### Rank agreement with the rendered oracle-mask SI-SDR", "", table, "",
             f"Reference: the mean over {stable['draws']} late-reverberation draws per pose (one draw scatters by "
             f"{stable['draw_std_db']:.2f} dB, SD); its split-half Spearman is {stable['split_half']:.2f} (4 draws "
             f"against the other 4), {stable['spearman_brown']:.2f} for all {stable['draws']} by Spearman-Brown. "
             f"One draw against the mean of the other seven: Spearman {stable['single_draw']:.2f}. Expected SDR: "
             f"{np.mean(times):.1f} ms per pose scored (a batch of ten, jitted, this CPU).", ""]
    if gains:
        g_table, _ = gains_table(gains)
        parts += ["#### Expected-SDR pose against the paper's IK pose", "",
                  "Paper's pose → expected-SDR pose: gain [95 % bootstrap CI over scenes].", "", g_table, "",
                  by_distance(gains), "", "![gain against distance](gain_vs_distance.png)", ""]
    parts += ["#### What the expected-SDR pose exploits", "", exploits(scenes), "",
              breakdown(scenes, target), "", "![poses by scene type](poses_by_scene_type.png)", "",
              "![objectives against rendered](objective_vs_rendered.png)", ""]
    _figures(scenes, gains, target)
    text = "\n".join(parts).lstrip("\n")
    write_atomic(target / "summary.md", text)
    return text


if __name__ == "__main__":
    print(summarise(sys.argv[1]))
