"""Training to ONNX, loading with its metadata, refusing models that do not fit."""
from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch
from conftest import REPO

from radarpose_ros.core.pose.features import FeatureSpec, normalise
from radarpose_ros.core.pose.model import METADATA_KEY, ModelError, ModelMetadata, PoseModel, resolve_providers
from radarpose_ros.offline.dataset import Dataset, dataset_from_bag
from radarpose_ros.offline.mars import import_mars
from radarpose_ros.training.train import StudyCnn, TrainParams, export_onnx, split, stretches, train


def cloud_and_moved(n: int, x: tuple, y: tuple, z: tuple, intensity: tuple, shift: tuple, seed: int):
    """A random cloud of ``n`` points in the given ranges and the same cloud moved by ``shift`` (x, y)."""
    rng = np.random.default_rng(seed)
    cloud = np.zeros(n, dtype=[(name, "<f4") for name in ("x", "y", "z", "velocity", "intensity", "range")])
    cloud["x"], cloud["y"], cloud["z"] = rng.uniform(*x, n), rng.uniform(*y, n), rng.uniform(*z, n)
    cloud["intensity"] = rng.uniform(*intensity, n)
    moved = cloud.copy()
    moved["x"] += shift[0]
    moved["y"] += shift[1]
    return cloud, moved


def assert_skeleton_moves_with_the_cloud(model: PoseModel, cloud, moved, shift: tuple, atol: float) -> None:
    np.testing.assert_allclose(model.predict(moved) - model.predict(cloud),
                               np.broadcast_to([shift[0], shift[1], 0.0], (13, 3)), atol=atol)


@pytest.fixture(scope="module")
def mars_bag(shared_data, tmp_path_factory):
    """MARS subject 4 (MIT licence) as a bag, through the normal import path."""
    out = tmp_path_factory.mktemp("mars") / "bag"
    mars = shared_data / "mars"
    import_mars([(mars / "subject4_radar_validate.csv", mars / "subject4_kinect_validate.csv")], out)
    return out


@pytest.fixture(scope="module")
def mars_dataset(mars_bag) -> Dataset:
    return dataset_from_bag(mars_bag, FeatureSpec(channels=("x", "y", "z", "intensity", "velocity")))


def test_dataset_round_trip(mars_dataset, tmp_path):
    assert len(mars_dataset) == 1536 and mars_dataset.features.shape[1:] == (5, 8, 8)
    path = tmp_path / "d.npz"
    mars_dataset.save(path)
    again = Dataset.load(path)
    np.testing.assert_array_equal(again.features, mars_dataset.features)
    assert again.channels == mars_dataset.channels


def test_splits_never_mix_a_time_span():
    groups = np.array([0] * 10 + [1] * 10)
    data = Dataset(np.zeros((20, 4, 8, 8), np.float32), np.zeros((20, 13, 3), np.float32), np.ones((20, 13), bool),
                   groups, np.arange(20, dtype=np.int64), np.array([""] * 20), ("x", "y", "z", "intensity"))
    train_idx, val_idx, test_idx = split(data, 0.2, test_groups=(1,))
    assert set(test_idx) == set(range(10, 20))
    assert list(train_idx) == list(range(8)) and list(val_idx) == [8, 9]  # the last 20 % in time


def test_held_out_parts_come_from_the_end_of_every_stretch(mars_dataset):
    """Two stretches per recording (its stamps jump by 100 s, as between MARS's movements; frames lost
    within a stretch are not a jump): test and validation come from the end of each, training sees both,
    and a guard keeps held-out samples from sharing frames with training windows."""
    stamps = np.concatenate([np.arange(50), np.arange(50) + 1000]) * 100_000_000  # 10 Hz, 100 s apart
    stamps[10:] += 300_000_000  # three frames lost: still one stretch
    data = Dataset(np.zeros((100, 4, 8, 8), np.float32), np.zeros((100, 13, 3), np.float32),
                   np.ones((100, 13), bool), np.zeros(100, np.int64), stamps.astype(np.int64),
                   np.array([""] * 100), ("x", "y", "z", "intensity"))
    train_idx, val_idx, test_idx = split(data, 0.2, test_fraction=0.2, stretch_gap_s=5.0, guard=2)
    assert list(test_idx) == list(range(42, 50)) + list(range(92, 100))  # the last 10 of each, less the guard
    assert list(val_idx) == list(range(34, 40)) + list(range(84, 90))  # the last 8 of the other 40, less 2
    assert list(train_idx) == list(range(32)) + list(range(50, 82))
    # Without the gap the recording is one stretch, as before: the held-out parts are its end.
    train_idx, val_idx, test_idx = split(data, 0.2, test_fraction=0.2)
    assert list(test_idx) == list(range(80, 100)) and list(val_idx) == list(range(64, 80))
    with pytest.raises(ValueError, match="fractions"):
        split(data, 0.2, test_fraction=1.0)
    # On MARS (subject 4): its recording is 9 stretches of about 170 frames (its movements), each giving
    # test frames.
    _, _, test_idx = split(mars_dataset, 0.2, test_fraction=0.2, stretch_gap_s=5.0)
    parts = stretches(mars_dataset.stamps_ns, 5.0)
    assert len(parts) == 9 and all(np.isin(part, test_idx).any() for part in parts)


def test_tiny_training_exports_a_loadable_model(mars_dataset, tmp_path):
    out = tmp_path / "tiny.onnx"
    report = train(mars_dataset.subset(np.arange(400)), out, TrainParams(epochs=3, progress=False),
                   description="tiny test run")
    assert (tmp_path / "tiny_report.json").is_file() and (tmp_path / "tiny_loss.png").is_file()
    assert (tmp_path / "tiny_pje.png").is_file()
    saved = json.loads((tmp_path / "tiny_report.json").read_text())
    assert saved["epochs_run"] == 3 and len(saved["validation"]["pje_m"]) == 13
    model = PoseModel(out)
    assert model.metadata.channels == ["x", "y", "z", "intensity", "velocity"]
    assert model.metadata.frame_id == "radar_link" and model.metadata.data_summary["frames"] == 400
    joints = model.predict(np.zeros(30, dtype=[(n, "<f4") for n in ("x", "y", "z", "velocity", "intensity",
                                                                     "range")]))
    assert joints.shape == (13, 3) and np.all(np.isfinite(joints))
    assert report["validation"]["mpjpe_m"] > 0


def plain_onnx(path, channels=4, metadata: ModelMetadata | None = None):
    model = StudyCnn(channels).eval()
    if metadata is None:
        torch.onnx.export(model, torch.zeros(1, channels, 8, 8), str(path), input_names=["features"],
                          output_names=["joints"], dynamic_axes={"features": {0: "b"}, "joints": {0: "b"}},
                          dynamo=False)
    else:
        export_onnx(model, path, metadata, (channels, 8, 8))


def good_metadata(channels=("x", "y", "z", "intensity")) -> ModelMetadata:
    from radarpose_ros.core.pose.skeleton import JOINT_NAMES

    return ModelMetadata(channels=list(channels), points=64, side=8, mean=[0.0] * len(channels),
                         std=[1.0] * len(channels), joint_names=list(JOINT_NAMES))


def test_models_that_do_not_fit_are_refused(tmp_path):
    with pytest.raises(ModelError, match="model file not found"):
        PoseModel(tmp_path / "none.onnx")
    (tmp_path / "text.onnx").write_text("not a model")
    with pytest.raises(ModelError, match="not a loadable ONNX model"):
        PoseModel(tmp_path / "text.onnx")
    plain_onnx(tmp_path / "plain.onnx")
    with pytest.raises(ModelError, match=f"no '{METADATA_KEY}' metadata"):
        PoseModel(tmp_path / "plain.onnx")
    plain_onnx(tmp_path / "five.onnx", channels=5, metadata=good_metadata())  # metadata says 4 channels
    with pytest.raises(ModelError, match=r"input shape .* does not match its metadata \[batch, 4, 8, 8\]"):
        PoseModel(tmp_path / "five.onnx")
    wrong = good_metadata()
    wrong.joint_names = list(reversed(wrong.joint_names))
    plain_onnx(tmp_path / "order.onnx", metadata=wrong)
    with pytest.raises(ModelError, match="not the study's 13 in our order"):
        PoseModel(tmp_path / "order.onnx")
    frozen = good_metadata()
    frozen.smoothing = 0.0  # would never follow the person
    plain_onnx(tmp_path / "frozen.onnx", metadata=frozen)
    with pytest.raises(ModelError, match=r"'smoothing' must be a number in \(0, 1\], got 0.0"):
        PoseModel(tmp_path / "frozen.onnx")
    # Metadata edited by hand: a string where a number belongs, a window of none, a channel's mean a word.
    for field, value, message in (("window", "nine", r"'window' must be a whole number of at least 1, got 'nine'"),
                                  ("window", 0, r"'window' must be a whole number of at least 1, got 0"),
                                  ("mean", ["a", 0.0, 0.0, 0.0], r"'mean' must be 4 finite numbers"),
                                  ("smoothing", "abc", r"'smoothing' must be a number"),
                                  ("height_adaptation", {"slope": "x"}, r"'height_adaptation' must give")):
        edited = good_metadata()
        setattr(edited, field, value)
        plain_onnx(tmp_path / "edited.onnx", metadata=edited)
        with pytest.raises(ModelError, match=message):
            PoseModel(tmp_path / "edited.onnx")
    plain_onnx(tmp_path / "ok.onnx", metadata=good_metadata())
    assert PoseModel(tmp_path / "ok.onnx", providers=["cuda", "cpu"]).providers == ["CPUExecutionProvider"]


def test_stored_maps_are_normalised_and_completed_as_in_training(mars_dataset):
    """predict_maps on a dataset's raw maps = the network on the normalised maps, plus each origin; maps with
    more channels give the model its own (as training selects them); a model reading channels the maps do not
    have (and cannot derive) is refused."""
    model = PoseModel(REPO / "config" / "models" / "pose_sim.onnx")
    maps = np.random.default_rng(0).random((5, 3, 32, 64)).astype(np.float32)
    origins = np.random.default_rng(1).random((5, 3)).astype(np.float32)
    expected = model.predict_features(normalise(maps, model.metadata.mean, model.metadata.std)) + origins[:, None]
    np.testing.assert_allclose(model.predict_maps(maps, origins, ("count", "intensity", "velocity"), batch=2),
                               expected, atol=1e-6)
    wider = np.concatenate([maps[:, :1], np.full((5, 2, 32, 64), 7.0, np.float32), maps[:, 1:]], axis=1)
    np.testing.assert_allclose(model.predict_maps(wider, origins, ("count", "recent", "hidden", "intensity", "velocity")),
                               expected, atol=1e-6)
    with pytest.raises(ModelError, match="the maps have"):
        model.predict_maps(mars_dataset.features[:2], mars_dataset.origins[:2], mars_dataset.channels)
    with pytest.raises(ModelError, match="the maps have"):
        model.predict_maps(maps[:, :2], origins, ("count", "intensity"))


def test_provider_fallback():
    use, missing = resolve_providers(["tensorrt", "cuda"], ["CPUExecutionProvider"])
    assert use == ["CPUExecutionProvider"] and missing == ["TensorrtExecutionProvider", "CUDAExecutionProvider"]
    assert resolve_providers(["cuda"], ["CUDAExecutionProvider", "CPUExecutionProvider"])[0] == [
        "CUDAExecutionProvider", "CPUExecutionProvider"]


def test_k_fold_cross_validation(mars_dataset, tmp_path):
    from radarpose_ros.training.train import folds

    small = mars_dataset.subset(np.arange(300))
    parts = folds(small, 3)
    assert sorted(np.concatenate(parts).tolist()) == list(range(300))  # a partition
    assert all(np.all(np.diff(small.stamps_ns[p]) >= 0) for p in parts)  # contiguous time blocks
    report = train(small, tmp_path / "cv.onnx", TrainParams(epochs=2, progress=False), k_folds=3)
    cv = report["cross_validation"]
    assert len(cv["folds"]) == 3 and sum(f["frames"] for f in cv["folds"]) == 300
    assert cv["mpjpe_m_mean"] > 0


def test_a_centred_model_moves_its_skeleton_with_the_cloud(mars_dataset, tmp_path):
    """--centre: the same cloud one metre further and 30 cm to the side gives the same skeleton, moved by the
    same offset; the metrics of training equal those of the absolute joints."""
    from radarpose_ros.core.pose.features import centre_offsets
    from radarpose_ros.training.train import centred_dataset

    data = mars_dataset.subset(np.arange(300))
    assert np.all(centre_offsets(data.features, data.channels, "xy")[:, 2] == 0)
    shifted = centred_dataset(data)
    offsets = centre_offsets(data.features, data.channels)
    np.testing.assert_allclose(shifted.joints + offsets[:, None, :], data.joints, atol=1e-5)
    out = tmp_path / "centred.onnx"
    train(data, out, TrainParams(epochs=2, progress=False, centre="xyz"))
    model = PoseModel(out)
    assert model.metadata.centre_axes == "xyz"
    cloud, moved = cloud_and_moved(40, (1.5, 2.5), (-0.4, 0.4), (-1, 0.7), (10, 40), (1.0, -0.3), seed=0)
    assert_skeleton_moves_with_the_cloud(model, cloud, moved, (1.0, -0.3), atol=1e-4)


def test_a_views_model_trains_and_moves_its_skeleton_with_the_cloud(mars_bag, tmp_path):
    """Front and side views (core.pose.features): the dataset keeps each sample's origin, the model is the
    smaller ViewCnn, and the same cloud moved in x and y gives the same skeleton moved as much."""
    from radarpose_ros.core.pose.features import views_centre

    data = dataset_from_bag(mars_bag, FeatureSpec.views(), window=3).subset(np.arange(300))
    assert data.kind == "views" and data.features.shape[1:] == (3, 32, 64)
    assert np.all(data.origins[:, 2] == 0) and np.all(data.origins[:, 0] > 0.5)
    path = tmp_path / "views.npz"
    data.save(path)
    again = Dataset.load(path)
    assert again.kind == "views" and again.channels == data.channels
    np.testing.assert_array_equal(again.origins, data.origins)
    out = tmp_path / "views.onnx"
    report = train(data, out, TrainParams(epochs=2, progress=False), window=3)
    assert report["validation"]["mpjpe_m"] > 0
    with pytest.raises(ValueError, match="applies to point maps"):
        train(data, tmp_path / "bad.onnx", TrainParams(epochs=1, progress=False, centre="xy"))
    model = PoseModel(out)
    assert model.metadata.kind == "views" and model.metadata.bins == 32 and model.spec.shape == (3, 32, 64)
    # moved by multiples of the cell sizes' binary fractions: the cells stay exactly the same
    cloud, moved = cloud_and_moved(200, (1.8, 2.4), (-0.4, 0.4), (-1, 0.8), (30, 60), (0.75, -0.5), seed=1)
    np.testing.assert_allclose(views_centre(moved) - views_centre(cloud), [0.75, -0.5, 0.0], atol=1e-5)
    assert_skeleton_moves_with_the_cloud(model, cloud, moved, (0.75, -0.5), atol=2e-3)


def test_an_old_dataset_file_loads_as_point_maps(mars_dataset, tmp_path):
    path = tmp_path / "old.npz"
    np.savez(path, features=mars_dataset.features[:5], joints=mars_dataset.joints[:5], valid=mars_dataset.valid[:5],
             groups=mars_dataset.groups[:5], stamps_ns=mars_dataset.stamps_ns[:5], labels=mars_dataset.labels[:5],
             channels=np.array(mars_dataset.channels))
    old = Dataset.load(path)
    assert old.kind == "points" and np.all(old.origins == 0) and old.spec.side == 8
    with pytest.raises(ValueError, match="different features"):
        Dataset.concatenate([old, Dataset(np.zeros((2, 3, 32, 64), np.float32), old.joints[:2], old.valid[:2],
                                          old.groups[:2], old.stamps_ns[:2], old.labels[:2],
                                          ("count", "intensity", "velocity"), "views")])


def test_combined_datasets_keep_every_sample_and_release_their_parts(mars_dataset):
    """concatenate: the parts' samples in order, string labels widened to the longest; the list is emptied
    (its parts are released as they are copied); no parts is one clear error."""
    a, b = mars_dataset.subset(np.arange(40)), mars_dataset.subset(np.arange(40, 100))
    b = dataclasses.replace(b, labels=np.array(["a much longer label"] * len(b)),
                            origins=np.full((len(b), 3), 0.25, np.float32))
    expected = {name: np.concatenate([getattr(a, name), getattr(b, name)]) for name in Dataset.ARRAYS}
    parts = [a, b]
    combined = Dataset.concatenate(parts)
    assert parts == [] and len(combined) == 100 and combined.channels == a.channels
    for name in Dataset.ARRAYS:
        np.testing.assert_array_equal(getattr(combined, name), expected[name])
        assert getattr(combined, name).dtype == expected[name].dtype
    with pytest.raises(ValueError, match="no datasets"):
        Dataset.concatenate([])


def test_training_inputs_are_normalised_per_batch_and_leave_the_dataset_alone(mars_bag):
    """InputAssembler holds no normalised copy of the dataset: each call normalises the samples asked for,
    (x - mean) / std as inference does, and the dataset's own features stay raw."""
    from radarpose_ros.training.train import InputAssembler

    data = dataset_from_bag(mars_bag, FeatureSpec.views(), window=3).subset(np.arange(60))
    raw = data.features.copy()
    rng = np.random.default_rng(2)
    mean, std = rng.random(3) * 0.1, 0.5 + rng.random(3)
    assemble = InputAssembler(data, mean, std, (), 0.0)
    assert assemble.features is data.features
    for idx in (np.array([5, 2, 59]), np.arange(10, 20)):
        np.testing.assert_allclose(assemble(idx), normalise(raw[idx], mean, std), rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(data.features, raw)


def test_feature_maps_held_as_float16_train_as_the_float32_ones(mars_bag, tmp_path):
    """`train --features-float16`: the maps held as half (half the memory) give the network the float32 maps'
    inputs within float16's rounding, and a training of the same validation error within 3 % (an epoch on 300
    samples, where any difference in the inputs grows); the report says the dtype. A
    dtype that is not floating point is refused."""
    import subprocess
    import sys

    from radarpose_ros.training.train import InputAssembler

    full = dataset_from_bag(mars_bag, FeatureSpec.views(("count", "intensity", "velocity", "recent", "age")))
    data = full.subset(np.arange(300))
    half = data.with_features_dtype(np.float16)
    assert half.features.dtype == np.float16 and half.features.nbytes * 2 == data.features.nbytes
    assert data.features.dtype == np.float32 and data.with_features_dtype(np.float32) is data
    mean, std = data.features.mean(axis=(0, 2, 3)), data.features.std(axis=(0, 2, 3)) + 1e-6
    idx = np.array([7, 3, 250, 100])
    wide, narrow = InputAssembler(data, mean, std, (), 0.0)(idx), InputAssembler(half, mean, std, (), 0.0)(idx)
    assert narrow.dtype == np.float32
    # float16 keeps 11 significant bits: each raw value within 2^-11 of itself, so within that over std
    bound = (np.abs(data.features[idx]) * 2.0 ** -11 / std[None, :, None, None]).max() + 1e-6
    assert 0 < np.abs(wide - narrow).max() <= bound
    with pytest.raises(ValueError, match="floating point"):
        data.with_features_dtype(np.int8)

    path = data.save(tmp_path / "five.npz")
    reports = {"full": train(Dataset.load(path), tmp_path / "full.onnx", TrainParams(epochs=1, progress=False))}
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "train", "--dataset", str(path),
                             "--features", "views", "--epochs", "1", "--no-progress", "--features-float16",
                             "--out", str(tmp_path / "half.onnx")], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    reports["half"] = json.loads((tmp_path / "half_report.json").read_text())
    assert reports["full"]["features_dtype"] == "float32" and reports["half"]["features_dtype"] == "float16"
    assert reports["half"]["validation"]["mpjpe_m"] == pytest.approx(reports["full"]["validation"]["mpjpe_m"],
                                                                     rel=0.03)
    assert PoseModel(tmp_path / "half.onnx").metadata.channels == list(data.channels)


def test_training_writes_a_checkpoint_that_another_training_starts_from(mars_bag, tmp_path):
    """`train` writes <model>_checkpoint.npz: the network before compaction (the exported model's outputs) and its
    normalisation. `train --init` starts from it (its first epoch's loss far below a fresh network's) with its
    normalisation; a checkpoint of another input, or a file that is none, is one error naming the cause."""
    from radarpose_ros.training.train import InputAssembler, build_model, checkpoint_path, read_checkpoint

    data = dataset_from_bag(mars_bag, FeatureSpec.views()).subset(np.arange(200))
    params = TrainParams(epochs=2, progress=False, augment_mirror=True)
    first = train(data, tmp_path / "first.onnx", params)
    path = checkpoint_path(tmp_path / "first.onnx")
    assert first["checkpoint"] == str(path) and path.is_file()
    state = read_checkpoint(path)
    network = build_model(data, params.dropout)
    network.load_state_dict(state["state_dict"])
    network.eval()
    mean, std = np.array(state["mean"]), np.array(state["std"])
    model = PoseModel(tmp_path / "first.onnx")
    np.testing.assert_allclose(model._mean, mean, rtol=1e-6)
    idx = np.arange(0, 200, 23)
    with torch.no_grad():
        joints = network(torch.from_numpy(InputAssembler(data, mean, std, (), 0.0)(idx))).numpy()
    np.testing.assert_allclose(model.predict_features(normalise(data.features[idx], mean, std)), joints, atol=1e-4)

    again = train(data, tmp_path / "again.onnx", dataclasses.replace(params, epochs=1, init=str(path)))
    fresh = first["history"]["train_mae_m"][0]
    assert again["history"]["train_mae_m"][0] < 0.8 * fresh
    np.testing.assert_allclose(PoseModel(tmp_path / "again.onnx")._mean, mean, rtol=1e-6)

    four = dataset_from_bag(mars_bag, FeatureSpec.views(("count", "intensity", "velocity", "range"))).subset(
        np.arange(200))
    with pytest.raises(ValueError, match="another input.*channels"):
        train(four, tmp_path / "four.onnx", dataclasses.replace(params, epochs=1, init=str(path)))
    (tmp_path / "junk.npz").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="junk.npz: not a readable .npz"):
        train(data, tmp_path / "x.onnx", dataclasses.replace(params, epochs=1, init=str(tmp_path / "junk.npz")))
    np.savez(tmp_path / "other.npz", meta=np.array("{}"), mean=np.zeros(3), std=np.ones(3))
    with pytest.raises(ValueError, match="other.npz: not a checkpoint of radarpose train"):
        train(data, tmp_path / "x.onnx", dataclasses.replace(params, epochs=1, init=str(tmp_path / "other.npz")))
    with pytest.raises(ValueError, match="no such file"):
        train(data, tmp_path / "x.onnx", dataclasses.replace(params, epochs=1, init=str(tmp_path / "none.npz")))


def test_mirror_augmentation_is_the_mirrored_cloud():
    """Mirroring a views sample (columns of the front view reversed, joints y -> -y, left <-> right) gives
    exactly the views of the cloud mirrored about the sample's origin."""
    from radarpose_ros.core.pose.features import mirror_signs, view_maps
    from radarpose_ros.core.pose.skeleton import JOINT_INDEX
    from radarpose_ros.training.train import mirror_views

    rng = np.random.default_rng(2)
    cloud = np.zeros(300, dtype=[(n, "<f4") for n in ("x", "y", "z", "velocity", "intensity", "range")])
    cloud["x"], cloud["y"], cloud["z"] = rng.uniform(1.6, 2.4, 300), rng.uniform(-0.9, 0.9, 300), rng.uniform(-1, 1.2, 300)
    cloud["intensity"], cloud["velocity"] = rng.uniform(30, 60, 300), rng.uniform(-1, 1, 300)
    origin = np.array([2.0, 0.1, 0.0], dtype=np.float32)
    mirrored = cloud.copy()
    mirrored["y"] = 2 * origin[1] - cloud["y"]
    spec = FeatureSpec.views()
    joints = rng.uniform(-0.5, 0.5, (1, 13, 3)).astype(np.float32)
    inputs, targets = mirror_views(torch.from_numpy(view_maps(cloud, spec, origin)[None]), torch.from_numpy(joints),
                                   torch.tensor([True]))
    np.testing.assert_allclose(inputs[0].numpy(), view_maps(mirrored, spec, origin), atol=1e-6)
    left, right = JOINT_INDEX["left_wrist"], JOINT_INDEX["right_wrist"]
    assert targets[0, left, 1] == -joints[0, right, 1] and targets[0, left, 0] == joints[0, right, 0]
    same, _ = mirror_views(torch.zeros(1, 3, 32, 64), torch.from_numpy(joints), torch.tensor([False]))
    assert not same.any()
    # with the hidden channel, whose side-view cells change sign: raw maps stand in for maps
    # normalised about zero, as training normalises it
    spec = FeatureSpec.views(("count", "intensity", "velocity", "hidden"))
    inputs, _ = mirror_views(torch.from_numpy(view_maps(cloud, spec, origin)[None]), torch.from_numpy(joints),
                             torch.tensor([True]), signs=torch.from_numpy(mirror_signs(spec.channels, spec.bins)))
    np.testing.assert_allclose(inputs[0].numpy(), view_maps(mirrored, spec, origin), atol=1e-6)
    assert np.abs(view_maps(mirrored, spec, origin)[3, :, 32:]).max() > 0.3


def test_temporal_context_refuses_the_hidden_channel():
    """The earlier window's views are moved to the current centre by whole columns; the hidden channel's
    offsets would stay relative to the earlier one: refused, with the channel named."""
    from radarpose_ros.offline.dataset import Dataset
    from radarpose_ros.training.train import TrainParams, train

    n = 8
    data = Dataset(np.zeros((n, 4, 32, 64), np.float32), np.zeros((n, 13, 3), np.float32), np.ones((n, 13), bool),
                   np.zeros(n, np.int64), np.arange(n, dtype=np.int64) * 33_000_000, np.zeros(n, np.int64),
                   ("count", "intensity", "velocity", "hidden"), "views")
    with pytest.raises(ValueError, match="temporal context cannot move the 'hidden' channel"):
        train(data, "/nonexistent/x.onnx", TrainParams(epochs=1, progress=False, context_s=0.3))


def test_cosine_schedule_anneals_over_the_run(mars_dataset, tmp_path):
    """--lr-schedule cosine: the rate falls from the initial one to its final fraction, by epochs or by the
    time limit, whichever is further along; an unknown schedule is one clear error. --lr sets where it starts."""
    from radarpose_ros.training.train import cosine_rate

    assert cosine_rate(5e-4, 0.02, 0.0) == pytest.approx(5e-4)
    assert cosine_rate(5e-4, 0.02, 0.5) == pytest.approx(5e-4 * 0.51)
    assert cosine_rate(5e-4, 0.02, 1.0) == pytest.approx(1e-5) == cosine_rate(5e-4, 0.02, 3.0)
    params = TrainParams(epochs=3, progress=False, lr_schedule="cosine")
    report = train(mars_dataset.subset(np.arange(300)), tmp_path / "cos.onnx", params)
    rates = report["history"]["learning_rate"]
    assert len(rates) == 3 and 5e-4 > rates[0] > rates[1] > rates[2] > 1e-5
    with pytest.raises(ValueError, match="unknown learning-rate schedule 'step'"):
        train(mars_dataset.subset(np.arange(100)), tmp_path / "bad.onnx",
              TrainParams(epochs=1, progress=False, lr_schedule="step"))
    # --lr: the schedule starts from the rate asked for (a fine-tune of an --init checkpoint at a lower one)
    low = train(mars_dataset.subset(np.arange(300)), tmp_path / "low.onnx",
                dataclasses.replace(params, learning_rate=1e-4))
    assert low["history"]["learning_rate"] == pytest.approx([r / 5 for r in rates])
    for bad in (0.0, float("nan")):
        with pytest.raises(ValueError, match="learning rate must be a finite number above 0"):
            train(mars_dataset.subset(np.arange(100)), tmp_path / "bad.onnx",
                  TrainParams(epochs=1, progress=False, learning_rate=bad))


def test_regularisation_is_the_one_asked_for(mars_dataset, tmp_path):
    """--weight-decay and --dropout reach the dense layers and the report; out-of-range values are one clear
    error each, before any training (from the command line: one line, no model written)."""
    import subprocess
    import sys

    from radarpose_ros.training.train import build_model

    data = mars_dataset.subset(np.arange(200))
    dropouts = [m.p for m in build_model(data, 0.1).modules() if isinstance(m, torch.nn.Dropout)]
    assert dropouts == [0.1, 0.1]
    report = train(data, tmp_path / "free.onnx", TrainParams(epochs=1, progress=False, weight_decay=0.0,
                                                             dropout=0.0))
    assert report["params"]["weight_decay"] == 0.0 and report["params"]["dropout"] == 0.0
    for bad, message in ((TrainParams(epochs=1, dropout=1.0), "dropout rate must be in \\[0, 1\\), got 1.0"),
                         (TrainParams(epochs=1, weight_decay=-1e-4), "weight decay must be .* 0 or more")):
        with pytest.raises(ValueError, match=message):
            train(data, tmp_path / "bad.onnx", bad)
    path = data.save(tmp_path / "d.npz")
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "train", "--dataset", str(path),
                             "--dropout", "1", "--epochs", "1", "--no-progress", "--out", str(tmp_path / "m.onnx")],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 2 and "dropout rate must be in [0, 1), got 1.0" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "m.onnx").exists()


def test_a_derived_range_channel_trains_as_inference_computes_it(mars_bag, tmp_path):
    """A stored 3-channel views dataset trained with the range channel added per batch: the exported model,
    fed the 4-channel views that inference computes from the clouds, scores exactly the report's figure."""
    from radarpose_ros.core.pose.metrics import mpjpe
    from radarpose_ros.training.train import split

    plain = dataset_from_bag(mars_bag, FeatureSpec.views()).subset(np.arange(300))
    full = dataset_from_bag(mars_bag, FeatureSpec.views(("count", "intensity", "velocity", "range"))).subset(
        np.arange(300))
    np.testing.assert_array_equal(full.features[:, :3], plain.features)
    report = train(plain, tmp_path / "range.onnx", TrainParams(epochs=2, progress=False, extra_channels=("range",)))
    model = PoseModel(tmp_path / "range.onnx")
    assert model.metadata.channels == ["count", "intensity", "velocity", "range"] and model.spec.shape == (4, 32, 64)
    _, val_idx, _ = split(full)
    features = normalise(full.features[val_idx], model._mean, model._std)
    joints = model.predict_features(features) + full.origins[val_idx][:, None, :]
    assert mpjpe(joints, full.joints[val_idx], full.valid[val_idx]) == pytest.approx(
        report["validation"]["mpjpe_m"], abs=1e-5)
    with pytest.raises(ValueError, match="cannot add channels"):
        train(plain, tmp_path / "again.onnx", TrainParams(epochs=1, progress=False, extra_channels=("count",)))


def test_training_takes_the_stored_channels_it_is_asked_for(mars_bag, tmp_path):
    """`radarpose train --channels` on a stored 5-channel views dataset trains on the named stored channels
    (here without recent and age, to measure what they bring on the same data) plus derived ones; derived
    ones before stored ones are one line of error."""
    import subprocess
    import sys

    five = ("count", "intensity", "velocity", "recent", "age")
    stored = dataset_from_bag(mars_bag, FeatureSpec.views(five)).subset(np.arange(200))
    path = stored.save(tmp_path / "five.npz")
    chosen = Dataset.load(path).with_channels(("count", "velocity"))
    np.testing.assert_array_equal(chosen.features, stored.features[:, [0, 2]])

    def run(channels, out):
        return subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "train", "--dataset", str(path),
                               "--features", "views", "--channels", channels, "--epochs", "1", "--no-progress",
                               "--out", str(tmp_path / out)], capture_output=True, text=True, timeout=300)

    result = run("count,velocity,range", "some.onnx")
    assert result.returncode == 0, result.stderr
    assert PoseModel(tmp_path / "some.onnx").metadata.channels == ["count", "velocity", "range"]
    result = run("count,range,velocity", "bad.onnx")  # derived before stored (unknown ones: test_views_...)
    assert result.returncode == 2 and "does not fit" in result.stderr and "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_an_unwritable_out_fails_before_training(tmp_path):
    """`radarpose train --out` in a folder that cannot exist fails at once with one line, not after the
    training; a folder that does not exist yet is made."""
    import subprocess
    import sys

    blocker = tmp_path / "a_file"
    blocker.write_text("")
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "train", "--dataset",
                             str(tmp_path / "no.npz"), "--out", str(blocker / "m.onnx")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "radarpose train:" in result.stderr and "a_file" in result.stderr
    assert "Traceback" not in result.stderr


def test_tensorrt_gets_an_engine_cache_and_fp16_and_the_others_nothing():
    from radarpose_ros.core.pose.model import provider_options

    options = provider_options(["TensorrtExecutionProvider", "CUDAExecutionProvider", "CPUExecutionProvider"],
                               tensorrt_cache="/var/cache/trt", tensorrt_fp16=True)
    assert options[0] == {"trt_fp16_enable": "True", "trt_engine_cache_enable": "True",
                          "trt_engine_cache_path": "/var/cache/trt"}
    assert options[1:] == [{}, {}]
    assert provider_options(["TensorrtExecutionProvider"]) == [{"trt_fp16_enable": "False"}]


def test_the_training_layout_is_the_same_network(mars_dataset):
    """Training pools before the ReLU and stores the network channels last (faster on the CPU,
    benchmarks/bench_training.py); on the same weights and the real MARS maps it computes what the network
    as first written does, outputs and gradients, so models trained either way are alike."""
    from radarpose_ros.training.train import ViewCnn, channels_last, relu_then_pool

    rng = np.random.default_rng(0)
    maps = normalise(mars_dataset.features[:16], mars_dataset.features.mean(axis=(0, 2, 3)),
                     mars_dataset.features.std(axis=(0, 2, 3)) + 1e-6)
    # Real maps (and views tiled from them), with a little noise: where two values of a pooling window are
    # exactly equal (the zero padding), the layouts may route the gradient to different ones of them, an
    # equally valid choice that this comparison would count as a difference.
    views = np.tile(maps, (1, 1, 4, 8)) + rng.normal(0, 0.1, (16, 5, 32, 64))
    maps = maps + rng.normal(0, 0.1, maps.shape)
    maps, views = torch.from_numpy(maps.astype(np.float32)), torch.from_numpy(views.astype(np.float32))
    for make, x in ((lambda: StudyCnn(5, 8), maps), (lambda: ViewCnn(5, 32, 64), views)):
        torch.manual_seed(3)
        new, old = make(), relu_then_pool(make())
        assert [type(m) for m in new.features] != [type(m) for m in old.features]
        old.load_state_dict(new.state_dict())  # the same parameter names
        new = new.to(memory_format=torch.channels_last)
        outputs = []
        for model, inputs in ((new, channels_last(x)), (old, x)):
            model.train()
            torch.manual_seed(4)  # the same dropout
            out = model(inputs)
            out.abs().sum().backward()
            outputs.append((out.detach(), [p.grad.clone() for p in model.parameters()]))
        (a, grads_a), (b, grads_b) = outputs
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-5)
        # the same up to the order of float32 sums (a convolution's bias before batch norm has a gradient
        # of zero, which is rounding noise either way)
        scale = max(float(g.norm()) for g in grads_b)
        for ga, gb in zip(grads_a, grads_b):
            assert float((ga - gb).norm()) <= 1e-4 * float(gb.norm()) + 1e-6 * scale


def test_the_integral_head_reads_positions_off_the_views_geometry():
    """IntegralViewCnn: a map peaked at one cell puts the joint at that cell's centre, and that centre is
    where the views (core.pose.features.view_maps) put a point falling in the cell: the head and the
    feature maps agree on the geometry, to within half a map cell."""
    from radarpose_ros.core.pose.features import view_maps
    from radarpose_ros.training.train import IntegralViewCnn

    net = IntegralViewCnn(3, 32, 64)
    spec = FeatureSpec.views()
    origin = np.array([2.0, 0.3, 0.0], dtype=np.float32)
    rng = np.random.default_rng(5)
    points = np.zeros(13, dtype=[(n, "<f4") for n in ("x", "y", "z", "velocity", "intensity", "range")])
    points["x"] = origin[0] + rng.uniform(-0.75, 0.75, 13)
    points["y"] = origin[1] + rng.uniform(-0.95, 0.95, 13)
    points["z"] = rng.uniform(-0.95, 1.25, 13)
    points["intensity"] = 50.0
    logits = torch.full((1, 26, 8, 16), -60.0)
    for j, point in enumerate(points):
        image = view_maps(point[None], spec, origin)[0]  # count channel: the point's cell in each view
        (row, front), (_, side) = np.argwhere(image[:, :32] > 0)[0], np.argwhere(image[:, 32:] > 0)[0]
        logits[0, j, row // 4, front // 4] = 60.0
        logits[0, 13 + j, row // 4, 8 + side // 4] = 60.0
    joints = net.joints_from_maps(logits)[0].numpy()
    truth = np.stack([points["x"] - origin[0], points["y"] - origin[1], points["z"]], axis=1)
    half_cell = np.array([1.6 / 16, 2.0 / 16, 2.3 / 16])
    assert np.all(np.abs(joints - truth) <= half_cell + 1e-6)
    assert np.abs(joints - truth).max() > 0.01  # cell centres, not the points themselves


def test_an_integral_head_model_exports_what_it_trained(mars_bag, tmp_path):
    """`--head integral`: trains on views, exports an ONNX graph (tiny weights flushed, no units removed)
    that onnxruntime runs to the same joints as torch, loads as an ordinary radarpose model whose skeleton
    moves with the cloud; on point maps it is refused with one clear error."""
    from radarpose_ros.training.train import InputAssembler, IntegralViewCnn, build_model, train_model

    data = dataset_from_bag(mars_bag, FeatureSpec.views(), window=3).subset(np.arange(300))
    params = TrainParams(epochs=2, progress=False, head="integral", augment_mirror=True)
    out = tmp_path / "integral.onnx"
    report = train(data, out, params, window=3)
    assert report["validation"]["mpjpe_m"] > 0 and report["compaction"]["units_before"] == []
    model = PoseModel(out)
    assert model.metadata.kind == "views"
    net, mean, std, _ = train_model(data, np.arange(200), np.arange(200, 300), params)
    assert isinstance(net, IntegralViewCnn)
    export_onnx(net, tmp_path / "again.onnx", model.metadata, (3, 32, 64))
    inputs = InputAssembler(data, mean, std, (), 0.0)(np.arange(250, 300))
    with torch.no_grad():
        expected = net(torch.from_numpy(inputs)).numpy()
    import onnxruntime as ort

    session = ort.InferenceSession(str(tmp_path / "again.onnx"), providers=["CPUExecutionProvider"])
    np.testing.assert_allclose(session.run(None, {"features": inputs})[0], expected, atol=1e-5)
    cloud, moved = cloud_and_moved(200, (1.8, 2.4), (-0.4, 0.4), (-1, 0.8), (30, 60), (0.75, -0.5), seed=1)
    assert_skeleton_moves_with_the_cloud(model, cloud, moved, (0.75, -0.5), atol=2e-3)
    points = dataset_from_bag(mars_bag, FeatureSpec(channels=("x", "y", "z", "intensity"))).subset(np.arange(50))
    with pytest.raises(ValueError, match="integral head needs views"):
        build_model(points, 0.3, head="integral")
