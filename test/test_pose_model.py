"""Training to ONNX, loading with its metadata, refusing models that do not fit."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from radarpose_ros.core.features import FeatureSpec
from radarpose_ros.dataset import Dataset, dataset_from_bag
from radarpose_ros.mars import import_mars
from radarpose_ros.pose_model import METADATA_KEY, ModelError, ModelMetadata, PoseModel, resolve_providers
from radarpose_ros.training.train import StudyCnn, TrainParams, export_onnx, split, train


@pytest.fixture(scope="module")
def mars_dataset(shared_data, tmp_path_factory) -> Dataset:
    """MARS subject 4 (MIT licence): bag -> paired dataset, through the normal import path."""
    out = tmp_path_factory.mktemp("mars") / "bag"
    mars = shared_data / "mars"
    import_mars([(mars / "subject4_radar_validate.csv", mars / "subject4_kinect_validate.csv")], out)
    return dataset_from_bag(out, FeatureSpec(channels=("x", "y", "z", "intensity", "velocity")))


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
        export_onnx(model, path, metadata, channels, 8)


def good_metadata(channels=("x", "y", "z", "intensity")) -> ModelMetadata:
    from radarpose_ros.core.skeleton import JOINT_NAMES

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
    plain_onnx(tmp_path / "ok.onnx", metadata=good_metadata())
    assert PoseModel(tmp_path / "ok.onnx", providers=["cuda", "cpu"]).providers == ["CPUExecutionProvider"]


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
    from radarpose_ros.core.features import centre_offsets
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
    rng = np.random.default_rng(0)
    cloud = np.zeros(40, dtype=[(n, "<f4") for n in ("x", "y", "z", "velocity", "intensity", "range")])
    cloud["x"], cloud["y"], cloud["z"] = rng.uniform(1.5, 2.5, 40), rng.uniform(-0.4, 0.4, 40), rng.uniform(-1, 0.7, 40)
    cloud["intensity"] = rng.uniform(10, 40, 40)
    moved = cloud.copy()
    moved["x"] += 1.0
    moved["y"] -= 0.3
    np.testing.assert_allclose(model.predict(moved) - model.predict(cloud), np.broadcast_to([1.0, -0.3, 0.0], (13, 3)),
                               atol=1e-4)
