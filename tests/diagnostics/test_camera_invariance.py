"""The camera-invariance diagnostic on real MuJoCo scenes: closed cases (the same condition twice; a policy that
reads no image) pin it to 0, and a moved camera changes the BEV and an image policy's chunk."""

import numpy as np


def _checkpoint(experiment, sim_storage, out_dir):
    from dexbev.config import load_experiment_config
    from dexbev.policies.flow.training import train

    storage, _ = sim_storage
    exp = load_experiment_config(experiment, ["train.steps=2", "train.batch_size=4", "train.warmup_steps=1"])
    return train(exp, [storage / "cache" / "sim_lift_panda"], out_dir, progress=False)["checkpoint"]


def test_only_images_make_a_chunk_depend_on_the_camera(sim_storage, tmp_path):
    from dexbev.diagnostics.camera_invariance import camera_invariance, markdown, save_pictures

    _, out = sim_storage
    state, image, filled = (
        _checkpoint("ladder_state", sim_storage, tmp_path / "state"),
        _checkpoint("result_ablation_2d", sim_storage, tmp_path / "image"),
        _checkpoint("result_dexbev_bev", sim_storage, tmp_path / "filled"),  # bev_fill: ground
    )
    bev = dict(out["aligned"].info.bev)
    moved = camera_invariance([state, image, filled], "panda", bev, [5000], image_size=(128, 128))
    same = camera_invariance(
        [state, image, filled], "panda", bev, [5000], image_size=(128, 128), conditions=("official", "official")
    )

    records = moved["records"]
    assert len(records) == len(same["records"]) >= 5 and [r["step"] for r in records[:3]] == [0, 8, 16]
    assert records[-1]["tcp_to_object_m"] < 0.03 < records[0]["tcp_to_object_m"]  # the expert reached the cube
    assert all(r["bev"]["iou"] == 1.0 and r["bev"]["height_mae"] == 0.0 for r in same["records"])
    assert all(r["bev_plain"]["iou"] == 1.0 for r in same["records"])
    assert all(c["camera_change_m"] == 0.0 for r in same["records"] for c in r["chunks"].values())
    assert all(r["chunks"][state]["camera_change_m"] == 0.0 for r in records)  # object poses do not see the camera
    assert all(r["chunks"][image]["camera_change_m"] > 0.0 for r in records)
    assert all(c["noise_spread_m"] > 0.0 for r in records for c in r["chunks"].values())
    assert np.median([r["bev"]["iou"] for r in records]) < 1.0
    # What the filling policy reads changes less than the scene BEV it is made from, and not at all without a move.
    assert all(r["changed"]["bev_read"] == 0.0 for r in same["records"])
    changed = {k: np.median([r["changed"][k] for r in records]) for k in ("bev_plain", "bev", "bev_read")}
    assert changed["bev_read"] < changed["bev"] and changed["bev_read"] < changed["bev_plain"], changed
    table = markdown(moved, {state: "state", image: "image"})
    assert "| state: camera change / noise spread (cm) | 0.0 / " in table and "| image: " in table and "0-3 cm" in table
    save_pictures(moved["pictures"], tmp_path / "pairs.png")
    assert len(moved["pictures"]) >= 3 and (tmp_path / "pairs.png").stat().st_size > 0
    assert "BEV as the policy reads it" in table and all(p[5] is not None for p in moved["pictures"])
