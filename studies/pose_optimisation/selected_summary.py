"""Summary of the selected-pose study (`selected.py`): how the selection's rendered check and the closed-form
objectives rank the fresh held-out scenes' poses, and the gains of the selected and the expected-SDR pose over
the paper's, with intervals.

    python -m studies.pose_optimisation.selected_summary studies/pose_optimisation/results/selected-lab

Writes ``summary.md``, ``selected_gain_vs_distance.png`` and ``selected_poses_by_scene_type.png`` next to the
CSVs, recomputed from them (the pose features and figure from the joint angles the rows recorded).
"""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

from armear_jax._blocks import write_atomic
from studies.pose_optimisation.heldout_summary import (
    _by_scene,
    _draws,
    _rows,
    agreement_table,
    breakdown,
    by_distance,
    exploits,
    gain_points,
    gains_table,
    reliability,
)
from studies.provenance import stale_header, summary_target
from studies.stats import bootstrap_mean, format_interval

OBJECTIVES = {"selection_db": "the selection's rendered check (4 draws, 1.5 s of validation speech)",
              "expected_db": "expected SDR", "sdr_db": "SDR proxy", "sinr_db": "SINR proxy"}
NEAR = ("paper", "expected", "selected", *(f"perturbed_{k}" for k in range(1, 6)))


def reference_gains(scenes: dict) -> str:
    """The selected and the expected-SDR pose against the paper's on the agreement reference itself (8 draws of
    the test sentence at the scene's SNR): a second, independent look at the gain."""
    lines = []
    for device in ("selected", "expected"):
        gains = [_draws(p[device]).mean() - _draws(p["paper"]).mean() for p in scenes.values()]
        lines.append(f"| {device} | {format_interval(*bootstrap_mean(gains), digits=2, signed=True)} |")
    return ("| pose | gain over the paper's pose on the agreement reference (dB) [95 % CI] |\n|---|---|\n"
            + "\n".join(lines))


def _figure(gains: list[dict], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharey=True)
    for ax, masks in zip(axes, ("oracle", "dnn")):
        for device, marker in (("selected", "o"), ("expected", "x")):
            points = gain_points(gains, device, masks)
            if points:
                ax.scatter(*zip(*points), marker=marker, alpha=0.6, label=f"{device} pose")
        ax.axhline(0, color="k", lw=0.8)
        ax.axhline(2, color="k", lw=0.8, ls="--", label="the issue's 2 dB")
        ax.set(xlabel="talker distance from the base (m)", title=f"{masks} masks, every SNR")
        ax.legend(fontsize=8)
    axes[0].set_ylabel("SI-SDR gain over the paper's pose (dB)")
    fig.suptitle("fresh held-out scenes: the selected and the expected-SDR pose against the paper's")
    fig.tight_layout()
    fig.savefig(out / "selected_gain_vs_distance.png", dpi=100)
    plt.close(fig)


def summarise(out) -> str:
    out = Path(out)
    target, reason = summary_target(out / "agreement.csv", out, "pose_selected")
    scenes = _by_scene(_rows(out / "agreement.csv"))
    gains = _rows(out / "gains.csv") if (out / "gains.csv").exists() else []
    done = {r["scene"] for r in gains if r["device"] == "selected"}
    scenes = {name: poses for name, poses in scenes.items() if name in done}  # both parts complete
    gains = [r for r in gains if r["scene"] in done]
    table, _ = agreement_table(scenes, OBJECTIVES, NEAR, ("all eleven poses", "the eight arm poses near the face"))
    stable = reliability(scenes)
    sources = Counter(next(iter(p.values()))["chosen_from"] for p in scenes.values())
    candidates = [int(next(iter(p.values()))["candidates"]) for p in scenes.values()]
    parts = [stale_header(reason) if reason else "",
             f"### Selected-pose study: {len(scenes)} fresh held-out scenes ({out.name})", "",
             f"The search (`search_pose`) chose among {min(candidates)}-{max(candidates)} candidates per scene; the "
             "winner was " + ", ".join(f"{k} pose in {v}" for k, v in sorted(sources.items())) + " scenes "
             "(given: the paper's pose itself; start: a search start's end; perturbed: a random safe neighbour).", "",
             "#### Rank agreement with the rendered oracle-mask SI-SDR", "", table, "",
             f"Reference: the mean over {stable['draws']} draws of the late reverberation per pose, 3 s of a test "
             f"sentence with the scene's own noise; split-half Spearman {stable['split_half']:.2f}, "
             f"{stable['spearman_brown']:.2f} for all {stable['draws']} (Spearman-Brown); one draw against the other "
             f"seven {stable['single_draw']:.2f}. The selection's check shares no speech, noise realisation or draw "
             "with it. Its score of the selected pose is biased upwards (it is the maximum of noisy scores).", "",
             reference_gains(scenes), ""]
    if gains:
        for device, label in (("selected", "the selected pose"), ("expected", "the expected-SDR pose")):
            g_table, _ = gains_table(gains, device)
            parts += [f"#### {label[0].upper()}{label[1:]} against the paper's IK pose", "",
                      f"Paper's pose → {label}: gain [95 % bootstrap CI over scenes], `room.render` under the "
                      "realism preset, two test sentences per scene.", "", g_table, "",
                      by_distance(gains, device), ""]
        parts += ["![gain against distance](selected_gain_vs_distance.png)", ""]
        _figure(gains, target)
    parts += ["#### What the selected pose exploits", "", exploits(scenes, "selected"), "",
              "Per-pose breakdown of the expected SDR (its model of distortion and residual noise) in one scene of "
              "each distance class, beside the rendered reference:", "",
              breakdown(scenes, target, "selected", "selected_poses_by_scene_type.png"), "",
              "![poses by scene type](selected_poses_by_scene_type.png)", ""]
    text = "\n".join(parts).lstrip("\n")
    write_atomic(target / "summary.md", text)
    return text


if __name__ == "__main__":
    print(summarise(sys.argv[1]))
