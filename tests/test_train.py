import numpy as np
import pytest
import torch

from gprcli.data.augment import Augmentation
from gprcli.data.zind import find_pairs, load_tour
from gprcli.image import read_panorama
from gprcli.model.gprnet import GPRNet, ModelConfig
from gprcli.train import FeatureBank, PairDataset, TrainConfig, feature_batch
from tests.conftest import TINY_MODEL

SIZE = (TINY_MODEL["image_width"], TINY_MODEL["image_height"])
N = TINY_MODEL["num_queries"]


def test_cached_features_equal_the_features_of_augmented_images(synth_tour):
    """The frozen-backbone path (cached maps of each image and its mirror, rolled by whole feature
    columns) gives what the backbone gives on the augmented images themselves."""
    torch.manual_seed(0)
    model = GPRNet(ModelConfig(**TINY_MODEL)).eval()
    pairs = find_pairs(load_tour(synth_tour))[:2]
    dataset = PairDataset(pairs, SIZE, N, augment=True, seed=3)
    bank = FeatureBank(model, SIZE, torch.device("cpu"))
    seen = set()
    for index in range(len(pairs)):
        for epoch in range(6):
            fa, fb, targets = feature_batch(dataset, bank, [index], epoch)
            width = fa.shape[-1]
            aug = Augmentation.draw(np.random.default_rng([3, epoch, index]), N, step=N // width)
            seen.add((aug.mirror, aug.swap))
            pair = pairs[index]
            image_a = torch.from_numpy(read_panorama(pair.a.image_path, SIZE)).permute(2, 0, 1)
            image_b = torch.from_numpy(read_panorama(pair.b.image_path, SIZE)).permute(2, 0, 1)
            image_a, image_b = aug.maps(image_a, image_b, N)
            with torch.no_grad():
                expected = model.backbone(torch.stack([image_a, image_b]))
            scale = expected.abs().max()
            torch.testing.assert_close(fa[0] / scale, expected[0] / scale, atol=2e-3, rtol=0)
            torch.testing.assert_close(fb[0] / scale, expected[1] / scale, atol=2e-3, rtol=0)
            target, heights = aug.targets(dataset.target(index), dataset.heights(index))
            np.testing.assert_allclose(targets.floor_v[0].numpy(), target.floor_v, atol=1e-6)
            np.testing.assert_allclose(targets.ceiling_height[0].numpy(), heights, atol=1e-6)
    assert len(seen) >= 3  # mirror and swap both exercised


def test_train_config_rejects_unknown_keys():
    with pytest.raises(Exception, match="unknown"):
        TrainConfig.from_dict({"stepz": 3})
    assert TrainConfig.from_dict(TrainConfig(data=("a",)).to_dict()) == TrainConfig(data=("a",))


def test_torchrun_two_gloo_processes_agree_on_the_weights(tmp_path):
    import json
    import os
    import shutil
    import subprocess
    import sys

    from gprcli.data.synth import synthesize

    tours = tmp_path / "tours"
    synthesize(tours, 2, seed=11, size=(256, 128))

    torchrun = shutil.which("torchrun") or os.path.join(os.path.dirname(sys.executable), "torchrun")
    run = tmp_path / "ddp"
    cmd = [
        torchrun, "--nproc_per_node", "2", "--master_port", "29517", "-m", "gprcli.train",
        "--data", str(tours), "--val-data", str(tours), "--out", str(run), "--steps", "3",
        "--batch-size", "1", "--val-every", "100", "--val-pairs", "1", "--workers", "0", "--threads", "1",
        "--model", json.dumps(TINY_MODEL),
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        _, stderr = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, 9)  # torchrun and both ranks
        raise
    assert proc.returncode == 0, stderr[-3000:]
    records = [json.loads(x) for x in (run / "log.jsonl").read_text().splitlines()]
    sums = next(r["weight_checksums"] for r in records if "weight_checksums" in r)
    assert len(sums) == 2 and sums[0] == sums[1]
    assert (run / "last.safetensors").exists()
