import numpy as np
import pytest
import torch

from gprcli.data.augment import Augmentation
from gprcli.data.zind import find_pairs, load_tour
from gprcli.image import read_panorama
from gprcli.model.gprnet import GPRNet, ModelConfig
from gprcli.train import TrainConfig
from gprcli.train.data import FeatureBank, PairDataset, feature_batch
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


def test_feature_bank_disk_cache_is_reused_and_follows_the_image(synth_tour, tmp_path, monkeypatch):
    import os
    import shutil

    torch.manual_seed(0)
    model = GPRNet(ModelConfig(**TINY_MODEL)).eval()
    pairs = find_pairs(load_tour(synth_tour))[:2]
    paths = list(dict.fromkeys(p for pair in pairs for p in (pair.a.image_path, pair.b.image_path)))
    cache = tmp_path / "cache"
    first = FeatureBank(model, SIZE, torch.device("cpu"), cache)
    first.fill(paths, batch_size=2)
    assert len(list(cache.glob("*.pt"))) == len(paths)
    with torch.no_grad():  # batched maps equal one-image maps
        image = torch.from_numpy(read_panorama(paths[0], SIZE)).permute(2, 0, 1)[None]
        torch.testing.assert_close(first.get(paths[0], False), model.backbone(image)[0], atol=1e-2, rtol=1e-2)

    second = FeatureBank(model, SIZE, torch.device("cpu"), cache)
    monkeypatch.setattr(second, "_compute", lambda chunk: pytest.fail("a cached map was computed again"))
    second.fill(paths)
    for path in paths:
        for mirrored in (False, True):
            assert torch.equal(second.get(path, mirrored), first.get(path, mirrored))

    # a changed image (another file at the same path) gets a new map, not the stale one
    copy = tmp_path / "pano.jpg"
    shutil.copy(paths[0], copy)
    first.get(copy, False)
    shutil.copy(paths[1], copy)
    os.utime(copy, ns=(1, 1))
    third = FeatureBank(model, SIZE, torch.device("cpu"), cache)
    torch.testing.assert_close(third.get(copy, False), first.get(paths[1], False))


def test_learning_rate_schedule():
    constant = TrainConfig(steps=1000, warmup=100)
    assert constant.lr_factor(0) == pytest.approx(0.01)
    assert constant.lr_factor(99) == 1.0 and constant.lr_factor(999) == 1.0
    cosine = TrainConfig(steps=1000, warmup=0, schedule="cosine")
    assert cosine.lr_factor(0) == 1.0
    assert cosine.lr_factor(500) == pytest.approx(0.5 * (1 + 0.02))
    assert cosine.lr_factor(1000) == pytest.approx(0.02)
    with pytest.raises(Exception, match="schedule"):
        TrainConfig(schedule="linear")


def test_train_on_column_subsets_then_init_a_new_run(synth_tour, tmp_path):
    import json

    from gprcli.model.checkpoint import load_checkpoint
    from gprcli.train import train

    common = dict(data=(str(synth_tour.parent),), val_data=(str(synth_tour.parent),), batch_size=1,
                  val_every=100, val_pairs=1, workers=0, threads=1, model=TINY_MODEL)
    first = TrainConfig(out=str(tmp_path / "a"), steps=3, train_columns=8, schedule="cosine",
                        feature_cache=str(tmp_path / "cache"), **common)
    train(first)
    assert list((tmp_path / "cache").glob("*.pt"))
    records = [json.loads(x) for x in (tmp_path / "a" / "log.jsonl").read_text().splitlines()]
    assert {"match", "correspondence", "depth_floor"} <= set(records[0])

    second = TrainConfig(out=str(tmp_path / "b"), steps=1, init=str(tmp_path / "a" / "last.safetensors"),
                         lr=0.0, warmup=0, **common)
    train(second)
    a, _, extra_a = load_checkpoint(tmp_path / "a" / "last.safetensors")
    b, _, extra_b = load_checkpoint(tmp_path / "b" / "last.safetensors")
    assert extra_a["step"] == 3 and extra_b["step"] == 1  # a new run: its own step count
    for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True):
        torch.testing.assert_close(pa, pb, msg=name)  # lr 0: the initial weights are kept
    with pytest.raises(Exception, match="only one"):
        train(second, resume=True)


def test_train_only_the_boundary_head_leaves_every_other_weight(synth_tour, tmp_path):
    from gprcli.errors import InputError
    from gprcli.model.checkpoint import load_checkpoint
    from gprcli.train import train

    common = dict(data=(str(synth_tour.parent),), val_data=(str(synth_tour.parent),), batch_size=1,
                  val_every=100, val_pairs=1, workers=0, threads=1, model=TINY_MODEL, warmup=0)
    train(TrainConfig(out=str(tmp_path / "a"), steps=1, lr=0.0, **common))
    init = str(tmp_path / "a" / "last.safetensors")
    train(TrainConfig(out=str(tmp_path / "b"), steps=3, lr=1e-2, init=init, train_only=("boundary_head",),
                      **common))
    a, _, _ = load_checkpoint(init)
    b, _, _ = load_checkpoint(tmp_path / "b" / "last.safetensors")
    changed = {name for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True)
               if not torch.equal(pa, pb)}
    assert changed and all(name.startswith("boundary_head.") for name in changed)
    with pytest.raises(InputError, match="no part"):
        train(TrainConfig(out=str(tmp_path / "c"), steps=1, init=init, train_only=("boundary",), **common))
    with pytest.raises(InputError, match="needs --train-backbone"):
        train(TrainConfig(out=str(tmp_path / "d"), steps=1, init=init, train_only=("backbone",), **common))
    with pytest.raises(InputError, match="needs --train-backbone"):
        train(TrainConfig(out=str(tmp_path / "d"), steps=1, init=init, train_only=("backbone.trunk",), **common))


def test_an_open_boundary_head_added_at_init_trains_alone(synth_tour, tmp_path):
    """``--init`` with ``open_boundary`` adds the head (and its decoder layer) to a checkpoint without it;
    trained alone, it is all that changes, so the closed boundaries and the poses stay as they were."""
    from gprcli.model.checkpoint import load_checkpoint
    from gprcli.train import train

    common = dict(data=(str(synth_tour.parent),), val_data=(str(synth_tour.parent),), batch_size=1,
                  val_every=100, val_pairs=1, workers=0, threads=1, model=TINY_MODEL, warmup=0)
    train(TrainConfig(out=str(tmp_path / "a"), steps=1, lr=0.0, **common))
    init = str(tmp_path / "a" / "last.safetensors")
    parts = ("open_boundary_head", "open_decoder", "open_decoder_norm")
    train(TrainConfig(out=str(tmp_path / "b"), steps=3, lr=1e-2, init=init, train_only=parts,
                      **{**common, "model": {"open_boundary": True, "open_layers": 1}}))
    a, _, _ = load_checkpoint(init)
    b, config, _ = load_checkpoint(tmp_path / "b" / "last.safetensors")
    assert config.open_boundary and config.open_layers == 1
    grown = b.state_dict()
    for name, value in a.state_dict().items():
        torch.testing.assert_close(grown[name], value, rtol=0, atol=0, msg=name)
    added = set(grown) - set(a.state_dict())
    assert added and all(name.split(".")[0] in parts for name in added)
    trained = [name for name in added if name.startswith("open_boundary_head.")]
    start = a.state_dict()
    assert any(not torch.equal(grown[name], start[name.replace("open_boundary_head", "boundary_head")])
               for name in trained)


def test_train_only_a_backbone_block_by_its_dotted_path(synth_tour, tmp_path):
    """``--train-backbone --train-only backbone.trunk._blocks.15 --train-only boundary_head``: the
    backbone's last block and the boundary head change, nothing else."""
    from gprcli.errors import InputError
    from gprcli.model.checkpoint import load_checkpoint
    from gprcli.train import train

    common = dict(data=(str(synth_tour.parent),), val_data=(str(synth_tour.parent),), batch_size=1,
                  val_every=100, val_pairs=1, workers=0, threads=1, model=TINY_MODEL, warmup=0)
    train(TrainConfig(out=str(tmp_path / "a"), steps=1, lr=0.0, **common))
    init = str(tmp_path / "a" / "last.safetensors")
    parts = ("backbone.trunk._blocks.15", "boundary_head")
    train(TrainConfig(out=str(tmp_path / "b"), steps=3, lr=1e-2, backbone_lr=1e-2, init=init, train_only=parts,
                      freeze_backbone=False, **common))
    a, _, _ = load_checkpoint(init)
    b, _, _ = load_checkpoint(tmp_path / "b" / "last.safetensors")
    changed = {name for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True)
               if not torch.equal(pa, pb)}
    assert any(name.startswith("backbone.trunk._blocks.15.") for name in changed)
    assert any(name.startswith("boundary_head.") for name in changed)
    assert all(name.startswith(parts) for name in changed), sorted(changed)
    with pytest.raises(InputError, match="no part backbone.trunk._blocks.99"):
        train(TrainConfig(out=str(tmp_path / "c"), steps=1, init=init, train_only=("backbone.trunk._blocks.99",),
                          freeze_backbone=False, **common))


def test_backbone_blocks_train_the_last_blocks_on_cached_maps(synth_tour, tmp_path):
    """``--backbone-blocks 1``: the maps before the backbone's last block are cached, the block trains
    with the transformer and heads, the rest of the backbone stays as it was."""
    from gprcli.errors import InputError
    from gprcli.model.checkpoint import load_checkpoint
    from gprcli.train import train

    common = dict(data=(str(synth_tour.parent),), val_data=(str(synth_tour.parent),), batch_size=1,
                  val_every=100, val_pairs=1, workers=0, threads=1, model=TINY_MODEL, warmup=0)
    train(TrainConfig(out=str(tmp_path / "a"), steps=1, lr=0.0, **common))
    init = str(tmp_path / "a" / "last.safetensors")
    a, _, _ = load_checkpoint(init)
    image = torch.rand(2, 3, TINY_MODEL["image_height"], TINY_MODEL["image_width"])
    with torch.no_grad():
        split = a.backbone.features_after(a.backbone.features_before(image, 3), 3)
        assert torch.allclose(split, a.backbone(image), atol=1e-5)
    cache = tmp_path / "cache"
    train(TrainConfig(out=str(tmp_path / "b"), steps=3, lr=1e-2, backbone_lr=1e-2, init=init, backbone_blocks=1,
                      feature_cache=str(cache), **common))
    b, _, _ = load_checkpoint(tmp_path / "b" / "last.safetensors")
    changed = {name for (name, pa), pb in zip(a.state_dict().items(), b.state_dict().values(), strict=True)
               if not torch.equal(pa, pb)}
    assert any(name.startswith("backbone.trunk._blocks.15.") for name in changed)
    assert any(not name.startswith("backbone.") for name in changed)
    assert all(name.startswith("backbone.trunk._blocks.15.") or not name.startswith("backbone.")
               for name in changed), sorted(changed)
    maps = torch.load(next(cache.glob("*.pt")))
    assert maps.shape[1] == 192  # the input of the last block (192 -> 320 channels)
    # Its BatchNorm stays in eval mode, as the frozen backbone's: with no learning rate nothing moves, not
    # even the running statistics, whether the maps are computed in the run or read from the cache.
    for run, cached in (("y", ""), ("z", str(cache))):
        train(TrainConfig(out=str(tmp_path / run), steps=2, lr=0.0, backbone_lr=0.0, init=init, backbone_blocks=1,
                          feature_cache=cached, **common))
        z, _, _ = load_checkpoint(tmp_path / run / "last.safetensors")
        assert all(torch.equal(pa, pz) for pa, pz in zip(a.state_dict().values(), z.state_dict().values(),
                                                         strict=True)), run
    with pytest.raises(InputError, match="take fewer blocks"):
        train(TrainConfig(out=str(tmp_path / "c"), steps=1, init=init, backbone_blocks=5, **common))
    with pytest.raises(InputError, match="trains all of it"):
        TrainConfig(backbone_blocks=1, freeze_backbone=False)
