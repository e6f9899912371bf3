"""How well the radiance planners' field fits a house, and how well its ray entropy ranks the candidates.

Flies one scene of a split along uniform-hemisphere's schedule (a fixed trajectory, so that the field and
nothing else varies between runs) and, after each view, fits the uncertainty-guided planner's field as the
planner does and prints:

- the PSNR (dB) of six held-out candidate views (every 17th of the 100 hemisphere candidates, rendered by the
  env's own camera), over all pixels and by what the pixel sees (building, ground, sky), beside the PSNR of a
  constant image at the views' mean gray, and the PSNR of the view just taken (a training view);
- Spearman's rank correlation between the candidates' mean ray entropy (the planner's score) and their true
  gain (the GT voxels each would newly observe, from a render of the mesh: this diagnostic reads the ground
  truth, the planner does not), and the true gain of the candidate the planner would pick beside the best.

Run: ``.venv/bin/python scripts/radiance_fit.py [--dataset data/default] [--split val] [--scene 0]
[--views 12] [--field '{initial_density_per_m: 1.0}'] [--out results/radiance/field_fit/density_1.json]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import yaml

HELD_OUT_EVERY = 17
"""Every 17th hemisphere candidate is a held-out view: 6 of the 100, spread over the rings."""


def psnr_db(predicted: np.ndarray, true: np.ndarray) -> float:
    """Peak signal-to-noise ratio of images in [0, 1], dB."""
    return float(-10.0 * np.log10(max(float(np.mean((predicted - true) ** 2)), 1e-12)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="data/default")
    parser.add_argument("--split", default="val")
    parser.add_argument("--scene", type=int, default=0, help="index of the scene in the split")
    parser.add_argument("--views", type=int, default=12)
    parser.add_argument("--config", default="configs/eval_cpu.yaml")
    parser.add_argument("--field", default="{}", help="RadianceFieldConfig's keywords, a YAML mapping")
    parser.add_argument("--out", default="", help="write the rows as JSON here")
    args = parser.parse_args()
    from scipy.stats import spearmanr

    from nbvtai import backend

    backend.init("cpu")
    from nbvtai.envs import BatchedNBVEnv
    from nbvtai.policies.base import GroundTruth
    from nbvtai.policies.baselines import candidate_renderer
    from nbvtai.policies.radiance import UncertaintyGuidedPlanner, view_rays
    from nbvtai.policies.registry import make_planner
    from nbvtai.sim.frame import HIT_BUILDING, HIT_GROUND, HIT_SKY

    hit_names = {HIT_SKY: "sky", HIT_BUILDING: "building", HIT_GROUND: "ground"}

    field = yaml.safe_load(args.field) or {}
    env = BatchedNBVEnv(args.dataset, args.split, num_envs=1, config=args.config)
    env.reset(seed=0, scene_ids=[args.scene])
    planner = UncertaintyGuidedPlanner(field=field)
    planner.reset(env, seed=0)
    schedule = make_planner("uniform-hemisphere")
    schedule.reset(env, seed=0)
    ground_truth = GroundTruth(env)
    gain_renderer = candidate_renderer(None, env.scene_bank, env.config.camera, 64, 64)
    held = planner.candidates[:, ::HELD_OUT_EVERY]
    held_frame = env.renderer.render(held, env.scene_ids)
    side = held_frame["gray"].shape[-1]
    true = held_frame["gray"][0].reshape(-1) / 255.0
    # The hit kind of each gray pixel: the depth image subsampled to the gray view's side.
    depth_side = held_frame["hit_kind"].shape[-1]
    pick = (np.arange(side) * depth_side) // side
    kind = held_frame["hit_kind"][0][:, pick][:, :, pick].reshape(-1)
    held_origins, held_directions = view_rays(held, side, env.config.camera.fov_deg)
    scene = env.scene_names[int(env.scene_ids[0])]
    print(f"{scene}: field {planner.field_config}")
    rows = []
    for view in range(1, args.views + 1):
        start = time.perf_counter()
        planner.observe(env)
        fit_s = time.perf_counter() - start
        entropy = planner.uncertainty(env)[0]
        gain = ground_truth.candidate_gain(gain_renderer.render(planner.candidates, env.scene_ids), planner.candidates)
        gain = gain[0].astype(np.float64)
        predicted = planner.field.render(held_origins, held_directions)["colour"].numpy()[0, :, 0]
        last = env.last_frame
        origins, directions = view_rays(last["poses"], last["gray"].shape[-1], last["fov_deg"])
        train_predicted = planner.field.render(origins, directions)["colour"].numpy()[0, :, 0]
        row = {
            "view": view,
            "fit_s": fit_s,
            "held_out_psnr_db": psnr_db(predicted, true),
            "held_out_psnr_db_by_hit": {
                hit_names[int(k)]: psnr_db(predicted[kind == k], true[kind == k]) for k in np.unique(kind)
            },
            "constant_psnr_db": psnr_db(np.full_like(true, true.mean()), true),
            "training_view_psnr_db": psnr_db(train_predicted, last["gray"][0].reshape(-1) / 255.0),
            "spearman_entropy_gain": float(spearmanr(entropy, gain).correlation),
            "gain_of_most_uncertain": float(gain[int(np.argmax(entropy))]),
            "best_gain": float(gain.max()),
        }
        rows.append(row)
        by_hit = ", ".join(f"{k} {v:.1f}" for k, v in row["held_out_psnr_db_by_hit"].items())
        print(f"view {view:2d}: held-out {row['held_out_psnr_db']:.2f} dB ({by_hit}; a constant "
              f"{row['constant_psnr_db']:.2f}), training view {row['training_view_psnr_db']:.2f} dB; "
              f"spearman(entropy, gain) {row['spearman_entropy_gain']:+.2f}, the most uncertain candidate "
              f"gains {row['gain_of_most_uncertain']:.0f} voxels of the best's {row['best_gain']:.0f} "
              f"(fit {fit_s:.1f} s)", flush=True)  # fmt: skip
        env.step(schedule.act(env))
    if args.out:
        record = {"dataset": args.dataset, "split": args.split, "scene": scene, "config": args.config,
                  "field": field, "rows": rows}  # fmt: skip
        from nbvtai.files import write_json_atomically

        out = write_json_atomically(args.out, record)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
