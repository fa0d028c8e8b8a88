"""Temporal context: a model that also sees the window before, trained, streamed and combined the same way."""
from __future__ import annotations

import numpy as np
import pytest

from radarpose_ros.core.dsp.pipeline import PipelineParams, PoseStage
from radarpose_ros.core.pose.features import (
    VIEW_X_RANGE,
    VIEW_Y_RANGE,
    ContextHistory,
    FeatureSpec,
    context_indices,
    shifted_views,
    view_maps,
    views_centre,
)
from radarpose_ros.core.pose.metrics import mpjpe
from radarpose_ros.core.pose.model import ModelError, PoseModel
from radarpose_ros.offline.bags import read_messages, stamp_ns
from radarpose_ros.offline.dataset import cloud_from_message, dataset_from_bag
from radarpose_ros.topics import Topic

CONTEXT_S = 0.3  # MARS records at 10 Hz: the window three frames before


@pytest.fixture(scope="module")
def mars(shared_data, tmp_path_factory):
    """MARS subject 4 (MIT licence) as a bag, and its first 300 clouds as they were recorded."""
    from radarpose_ros.offline.mars import import_mars

    folder = tmp_path_factory.mktemp("context")
    source = shared_data / "mars"
    import_mars([(source / "subject4_radar_validate.csv", source / "subject4_kinect_validate.csv")], folder / "bag")
    clouds = [(stamp_ns(msg.header), cloud_from_message(msg))
              for _, _, msg in read_messages(folder / "bag", (Topic.POINTS,), stop=300)]
    return folder, clouds


@pytest.fixture(scope="module")
def context_model(mars):
    """A views model with a 0.3 s context trained on the bag's first 300 windows of 3 clouds, its report
    and that dataset."""
    from radarpose_ros.training.train import TrainParams, train

    folder, _ = mars
    data = dataset_from_bag(folder / "bag", FeatureSpec.views(), window=3).subset(np.arange(300))
    report = train(data, folder / "context.onnx", TrainParams(epochs=2, progress=False, context_s=CONTEXT_S), window=3)
    return PoseModel(folder / "context.onnx"), report, data


def test_shifted_views_are_the_views_made_at_the_new_centre(mars):
    """Moving a window's views to another centre by whole cells gives exactly the views made there: every
    channel is a function of the points in a cell, and the cells only move (a real MARS cloud, kept within
    the views so that nothing moves in from outside)."""
    _, clouds = mars
    cloud = np.concatenate([c for _, c in clouds[100:109]])
    spec = FeatureSpec.views()
    here = views_centre(cloud)
    inner = (np.abs(cloud["y"] - here[1]) < 0.7) & (np.abs(cloud["x"] - here[0]) < 0.5)
    cloud = cloud[inner]
    bin_y = (VIEW_Y_RANGE[1] - VIEW_Y_RANGE[0]) / spec.bins
    bin_x = (VIEW_X_RANGE[1] - VIEW_X_RANGE[0]) / spec.bins
    for cells_x, cells_y in ((0, 0), (2, -3), (-1, 2)):
        there = here + np.array([cells_x * bin_x, cells_y * bin_y, 0.0], dtype=np.float32)
        moved = shifted_views(view_maps(cloud, spec, here)[None], here[None], there[None], np.zeros(3))[0]
        np.testing.assert_allclose(moved, view_maps(cloud, spec, there), atol=1e-6)
    # cells from outside the earlier views get the fill value
    far = here + np.array([0.0, 40 * bin_y, 0.0], dtype=np.float32)
    empty = shifted_views(view_maps(cloud, spec, here)[None], here[None], far[None], np.array([1.0, 2.0, 3.0]))[0]
    assert np.all(empty[:, :, :spec.bins] == np.array([1.0, 2.0, 3.0])[:, None, None])


def test_each_sample_gets_the_window_that_ended_the_context_before_it():
    period = 33_333_333
    stamps = np.concatenate([np.arange(20) * period, np.arange(20, 40) * period + 5 * 10**9, np.arange(15) * period])
    groups = np.array([0] * 40 + [1] * 15)
    earlier = context_indices(groups, stamps, 0.3)
    # nine frames back; up to a quarter of the context off (a dropped frame) when that is the nearest there is
    assert list(earlier[:10]) == [-1] * 7 + [0, 0, 0] and earlier[19] == 10
    assert list(earlier[20:30]) == [-1] * 7 + [20, 20, 20]  # after the 5 s gap, nothing for 0.3 s
    assert list(earlier[40:50]) == [-1] * 7 + [40, 40, 40]  # another recording: never a sample of group 0
    missing = np.delete(np.arange(20), 5)  # the frame nine before the 14th was dropped: the one next to it
    assert context_indices(np.zeros(19), stamps[missing], 0.3)[13] in (4, 5)
    shuffled = np.random.default_rng(0).permutation(len(stamps))
    again = context_indices(groups[shuffled], stamps[shuffled], 0.3)
    back = np.full(len(stamps), -1)
    back[shuffled] = np.where(again >= 0, shuffled[np.maximum(again, 0)], -1)
    np.testing.assert_array_equal(back, earlier)  # the order of the samples does not matter

    history = ContextHistory(0.3)  # a stream picks the same windows, and forgets them when time goes back
    picked = []
    for k, stamp in enumerate(stamps):
        found = history.earlier(int(stamp))
        picked.append(-1 if found is None else int(found[1][0]))
        history.push(int(stamp), np.zeros(1), np.array([k]))
    np.testing.assert_array_equal(picked, earlier)


def test_a_context_model_sees_on_a_stream_what_it_was_trained_on(mars, context_model):
    """The exported model fed the stored maps with their earlier windows scores the report's figure; fed the
    bag's clouds one at a time through PoseStage (pose_inference's stage), it gives the same skeletons; a
    stage that only remembered the first frames (evaluate's workers) continues as one that predicted them;
    and the earlier window does change the skeleton."""
    from radarpose_ros.training.train import split

    _, clouds = mars
    model, report, data = context_model
    assert model.context_s == CONTEXT_S and model.input_shape == (6, 32, 64)
    _, val_idx, _ = split(data, guard=2)  # as train() holds out with windows of 3
    earlier = data.earlier_windows(model.context_s)
    joints = model.predict_maps(data.features, data.origins, data.channels, which=val_idx, earlier=earlier)
    assert mpjpe(joints, data.joints[val_idx], data.valid[val_idx]) == pytest.approx(
        report["validation"]["mpjpe_m"], abs=1e-5)
    with pytest.raises(ModelError, match="temporal context"):
        model.predict_maps(data.features, data.origins, data.channels)

    every = model.predict_maps(data.features, data.origins, data.channels, earlier=earlier)
    by_stamp = {int(s): k for k, s in enumerate(data.stamps_ns)}
    whole, resumed = PoseStage(model, PipelineParams()), PoseStage(model, PipelineParams())
    compared, estimated = 0, []
    for k, (stamp, cloud) in enumerate(clouds):
        out, _ = whole.push(stamp, cloud)
        if out is not None:
            estimated.append(stamp)
        if k < 150:
            resumed.remember(stamp, resumed.windowed(cloud))
            continue
        again, _ = resumed.push(stamp, cloud)
        if out is None:
            assert again is None
            continue
        np.testing.assert_allclose(again, out, atol=1e-5)
        np.testing.assert_allclose(out, every[by_stamp[stamp]], atol=1e-4)
        compared += 1
    assert compared > 100
    # windows without an earlier one: a recording's first 0.3 s, and after gaps in MARS's frames (windows too
    # small for the model are not kept)
    none_before = context_indices(np.zeros(len(estimated)), np.array(estimated), CONTEXT_S) < 0
    assert whole.without_earlier == none_before.sum() > 0
    alone = model.predict(whole.windowed(clouds[-1][1]))  # the last window again, without the one before
    assert np.abs(alone - every[-1]).max() > 1e-3


def test_context_models_combine_only_with_context_models(mars, context_model, tmp_path):
    import onnx

    from radarpose_ros.training.ensemble import combine
    from radarpose_ros.training.train import TrainParams, train

    folder, _ = mars
    model, _, data = context_model
    mirrored = combine([onnx.load(str(model.path))], mirror=True)
    onnx.save(mirrored, str(tmp_path / "mirrored.onnx"))
    both = PoseModel(tmp_path / "mirrored.onnx")
    assert both.context_s == CONTEXT_S and both.input_shape == (6, 32, 64)
    earlier = data.earlier_windows(CONTEXT_S)
    assert both.predict_maps(data.features, data.origins, data.channels, which=np.arange(50), earlier=earlier).shape \
        == (50, 13, 3)
    train(data, tmp_path / "plain.onnx", TrainParams(epochs=1, progress=False), window=3)
    with pytest.raises(ValueError, match="context_s"):
        combine([onnx.load(str(model.path)), onnx.load(str(tmp_path / "plain.onnx"))])


def test_evaluate_gives_a_context_model_the_same_numbers_with_any_number_of_workers(context_model, tmp_path):
    """Raw frames shared out to three workers: each remembers the windows before its part, so the earlier
    windows, and every estimate, are those of one pass."""
    import subprocess
    import sys

    from radarpose_ros.offline.evaluate import evaluate

    model, _, _ = context_model
    bag = tmp_path / "sim"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(bag), "--duration",
                             "2", "--seed", "3", "--no-progress"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    one = evaluate(bag, model.path, progress=False, workers=1)
    three = evaluate(bag, model.path, progress=False, workers=3)
    assert three["workers"] == 3 and one["frames"] == three["frames"] == 60
    assert three["mpjpe_m"] == pytest.approx(one["mpjpe_m"], rel=1e-6, abs=0)
    np.testing.assert_allclose(three["pje_m"], one["pje_m"], rtol=1e-6)
