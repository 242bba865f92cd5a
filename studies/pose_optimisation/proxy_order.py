"""Does a higher image order make the proxies rank poses as the rendered SI-SDR does?

    python -m studies.pose_optimisation.proxy_order

For every quick-grid geometry and SNR, both proxies score the five devices whose poses are known without
re-optimising (the paper's IK pose, Stat. 1-3, the square array) at image order 2 (the default) and 6 (the
renderer's), and their Spearman rank correlation with the rendered oracle-mask SI-SDR of
``results/quick/results.csv`` is averaged. Prints per geometry and the means (about 3 min on the 2-core CPU).
"""

import csv
import dataclasses
from pathlib import Path

import numpy as np

from studies.pose_optimisation.run import geometries
from studies.pose_optimisation.summary import spearman

RESULTS = Path(__file__).parent / "results" / "quick" / "results.csv"


def main() -> None:
    import jax.numpy as jnp

    from armear_jax import arm as A
    from armear_jax import pose_optimisation as O
    from armear_jax import room as R
    from armear_jax import simulation as S

    with open(RESULTS, newline="") as f:
        rows = list(csv.DictReader(f))
    model = A.build_arm()
    square = jnp.asarray(R.square_array().positions, jnp.float32)
    results = {o: [] for o in ("sinr2", "sdr2", "sinr6", "sdr6")}
    for g in geometries("quick"):
        world = S.make_world(g.talker_doa, g.noise_doa, g.noise, 0.0, seed=g.index, talker_distance=g.distance,
                             face_height=g.face_height)
        env = dataclasses.replace(world.environment, talker=world.face)
        face = np.asarray(world.face)
        look = A.named_pose("face_detection").copy()
        look[0] = -np.arctan2(face[1], face[0])
        paper = A.listening_pose(model, face, look, env).q
        qs = np.stack([paper] + [A.named_pose(f"stat_{k}") for k in (1, 2, 3)])
        for snr in (-5.0, 0.0, 5.0, 10.0):
            rendered = [np.mean([float(r["si_sdr_db"]) for r in rows if r["geometry"] == g.name
                                 and float(r["snr_db"]) == snr and r["masks"] == "oracle" and r["device"] == d])
                        for d in ("paper", "stat_1", "stat_2", "stat_3", "square")]
            for order in (2, 6):
                scene = O.pose_scene(dataclasses.replace(world.scene, snr_db=snr), order=order)
                for obj in ("sinr", "sdr"):
                    proxy = [*np.asarray(O.score_poses(model, qs, scene, obj)),
                             float(O.proxy_of_positions(square, scene, obj))]
                    results[f"{obj}{order}"].append(spearman(proxy, rendered))
        print(g.name, {k: round(float(np.mean(v[-4:])), 2) for k, v in results.items()}, flush=True)
    print("mean Spearman over 5 known devices:", {k: round(float(np.mean(v)), 2) for k, v in results.items()})


if __name__ == "__main__":
    main()
