"""Models averaged in one ONNX graph: the mean of the members, the mirror images turned back, refusals."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import onnx
import pytest

from radarpose_ros.core.pose.features import FeatureSpec, normalise
from radarpose_ros.core.pose.model import PoseModel
from radarpose_ros.core.pose.skeleton import JOINT_INDEX, MIRRORED_JOINTS
from radarpose_ros.paths import config_path
from radarpose_ros.training.compact import compact
from radarpose_ros.training.ensemble import combine


@pytest.fixture(scope="module")
def mars_bag(shared_data, tmp_path_factory):
    """Real MARS clouds and skeletons (subject 4, MIT licence) in a bag."""
    from radarpose_ros.offline.mars import import_mars

    bag = tmp_path_factory.mktemp("mars") / "bag"
    mars = shared_data / "mars"
    import_mars([(mars / "subject4_radar_validate.csv", mars / "subject4_kinect_validate.csv")], bag)
    return bag


def mars_views(bag, channels=("count", "intensity", "velocity")):
    """Views of every fifth 9-frame window of the bag's first 1,500."""
    from radarpose_ros.offline.dataset import dataset_from_bag

    return dataset_from_bag(bag, FeatureSpec.views(channels), window=9).subset(np.arange(0, 1500, 5))


@pytest.fixture(scope="module")
def views_data(mars_bag):
    return mars_views(mars_bag)


@pytest.fixture(scope="module")
def views(views_data, tmp_path_factory):
    """A small views model of `radarpose train` (the shipped one is an ensemble itself) and views of real
    MARS clouds, normalised as it expects."""
    from radarpose_ros.training.train import TrainParams, train

    out = tmp_path_factory.mktemp("ensemble") / "views.onnx"
    train(views_data, out, TrainParams(epochs=1, progress=False))
    model = PoseModel(out)
    return model, normalise(views_data.features[:40], model.metadata.mean, model.metadata.std)


@pytest.fixture(scope="module")
def integral(views_data, tmp_path_factory):
    """The same data through the integral head (`radarpose train --head integral`): a graph of more than a
    chain of layers."""
    from radarpose_ros.training.train import TrainParams, train

    out = tmp_path_factory.mktemp("integral") / "integral.onnx"
    train(views_data, out, TrainParams(epochs=1, progress=False, head="integral"))
    return onnx.load(str(out))


def run(model_proto, features):
    import onnxruntime as ort

    session = ort.InferenceSession(model_proto.SerializeToString(), providers=["CPUExecutionProvider"])
    return session.run(None, {session.get_inputs()[0].name: features})[0]


def test_mirror_images_are_turned_back_and_averaged(views):
    model, features = views
    member = onnx.load(str(model.path))
    combined = combine([member], mirror=True)
    mirrored = features.copy()
    front = features.shape[3] // 2
    mirrored[:, :, :, :front] = features[:, :, :, front - 1::-1]
    back = run(member, mirrored)[:, list(MIRRORED_JOINTS)]
    back[..., 1] *= -1
    expected = (run(member, features) + back) / 2
    np.testing.assert_allclose(run(combined, features), expected, atol=1e-5)
    assert MIRRORED_JOINTS[JOINT_INDEX["left_wrist"]] == JOINT_INDEX["right_wrist"]
    # the views and their mirror image go through one copy of the network, as one batch of twice the size
    convolutions = sum(node.op_type == "Conv" for node in compact(member)[0].graph.node)
    assert sum(node.op_type == "Conv" for node in combined.graph.node) == convolutions
    np.testing.assert_allclose(run(combined, features[:1]), expected[:1], atol=1e-5)  # a batch of one, as live


def test_an_integral_head_member_is_mirrored_and_averaged_with_a_dense_one(views, integral):
    """The integral head's graph (softmax maps, not a chain of layers) joins an ensemble as it is, its
    tiny weights flushed: mirrored, and averaged with a dense-head member on the same input."""
    model, features = views
    dense = onnx.load(str(model.path))
    mirrored = features.copy()
    front = features.shape[3] // 2
    mirrored[:, :, :, :front] = features[:, :, :, front - 1::-1]
    back = run(integral, mirrored)[:, list(MIRRORED_JOINTS)]
    back[..., 1] *= -1
    np.testing.assert_allclose(run(combine([integral], mirror=True), features),
                               (run(integral, features) + back) / 2, atol=1e-5)
    np.testing.assert_allclose(run(combine([dense, integral]), features),
                               (run(dense, features) + run(integral, features)) / 2, atol=1e-5)
    with pytest.raises(ValueError, match="member 0: an ensemble already"):
        combine([combine([integral], mirror=True)])


def test_the_hidden_channel_changes_sign_in_the_side_view_of_the_mirror_image(mars_bag, tmp_path):
    """A model with the ``hidden`` channel (the coordinate each view projects out) is normalised about zero
    there, and its mirror image in the graph is the front view reversed with the side view's ``hidden`` cells
    negated: the views of the mirrored cloud (test_mars_metrics_features.py)."""
    from radarpose_ros.core.pose.features import mirror_signs
    from radarpose_ros.training.train import TrainParams, train

    data = mars_views(mars_bag, ("count", "intensity", "velocity", "hidden"))
    train(data, tmp_path / "hidden.onnx", TrainParams(epochs=1, progress=False, augment_mirror=True))
    model = PoseModel(tmp_path / "hidden.onnx")
    assert model.metadata.mean[3] == 0.0 and model.metadata.std[3] > 0.01
    features = normalise(data.features[:40], model.metadata.mean, model.metadata.std)
    member = onnx.load(str(model.path))
    front = features.shape[3] // 2
    mirrored = features.copy()
    mirrored[:, :, :, :front] = features[:, :, :, front - 1::-1]
    back = run(member, mirrored * mirror_signs(model.metadata.channels, front))[:, list(MIRRORED_JOINTS)]
    back[..., 1] *= -1
    np.testing.assert_allclose(run(combine([member], mirror=True), features), (run(member, features) + back) / 2,
                               atol=1e-5)
    unsigned = run(member, mirrored)[:, list(MIRRORED_JOINTS)]
    unsigned[..., 1] *= -1
    assert np.abs(unsigned - back).max() > 1e-4  # the sign matters to the network
    # a member normalised off zero there (not one of `radarpose train`'s) cannot be mirrored by a sign
    import json

    from radarpose_ros.core.pose.model import METADATA_KEY

    meta = json.loads(next(p.value for p in member.metadata_props if p.key == METADATA_KEY))
    meta["mean"][3] = 0.1
    next(p for p in member.metadata_props if p.key == METADATA_KEY).value = json.dumps(meta)
    with pytest.raises(ValueError, match="normalises .*hidden.* not zero"):
        combine([member], mirror=True)


def test_members_are_averaged(views, tmp_path):
    model, features = views
    member = onnx.load(str(model.path))
    np.testing.assert_allclose(run(combine([member, member]), features), run(member, features), atol=1e-5)
    onnx.save(combine([member], mirror=True), str(tmp_path / "tta.onnx"))
    loaded = PoseModel(tmp_path / "tta.onnx")  # an ordinary radarpose model
    assert loaded.spec == model.spec and loaded.metadata.data_summary["ensemble"]["mirrored"] == [0]
    assert loaded.metadata.smoothing == 1.0  # the members': none
    onnx.save(combine([member, member], smoothing=0.6), str(tmp_path / "smooth.onnx"))
    assert PoseModel(tmp_path / "smooth.onnx").metadata.smoothing == 0.6
    single = combine([member], smoothing=0.7, description="one")  # the model itself, with new metadata
    assert [n.op_type for n in single.graph.node] == [n.op_type for n in compact(member)[0].graph.node]
    onnx.save(single, str(tmp_path / "single.onnx"))
    again = PoseModel(tmp_path / "single.onnx")
    assert again.metadata.smoothing == 0.7 and again.metadata.data_summary["description"] == "one"
    np.testing.assert_allclose(run(single, features), run(member, features), atol=1e-5)
    with pytest.raises(ValueError, match="smoothing weight"):
        combine([member], smoothing=1.5)


def test_members_that_do_not_fit_are_refused(tmp_path):
    views_model = onnx.load(str(config_path("models/pose_sim.onnx")))
    points_model = onnx.load(str(config_path("models/pose_mars.onnx")))
    with pytest.raises(ValueError, match="member 1 differs from member 0 in 'kind'"):
        combine([views_model, points_model])
    with pytest.raises(ValueError, match="mirroring applies to views models"):
        combine([points_model], mirror=True)
    with pytest.raises(ValueError, match="member 0: .*combine the original members"):
        combine([views_model])  # the shipped pose_sim.onnx is an ensemble already
    out = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "ensemble", str(tmp_path / "none.onnx"),
                          "--out", str(tmp_path / "x.onnx")], capture_output=True, text=True)
    assert out.returncode == 2 and "none.onnx: not a loadable ONNX model" in out.stderr
    (tmp_path / "a_file").write_text("")
    out = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "ensemble",
                          str(config_path("models/pose_mars.onnx")), "--out", str(tmp_path / "a_file" / "x.onnx")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "cannot write" in out.stderr and "Traceback" not in out.stderr


def widened(model_proto):
    """The same network with a fourth input channel (range) that its first convolution ignores."""
    import json

    from onnx import numpy_helper

    wide = onnx.ModelProto()
    wide.CopyFrom(model_proto)
    first = wide.graph.node[0].input[1]
    for k, init in enumerate(wide.graph.initializer):
        if init.name == first:
            w = numpy_helper.to_array(init)
            w = np.concatenate([w, np.full(w.shape[:1] + (1,) + w.shape[2:], 0.0, w.dtype)], axis=1)
            wide.graph.initializer[k].CopyFrom(numpy_helper.from_array(w, first))
    dims = wide.graph.input[0].type.tensor_type.shape.dim
    dims[1].dim_value = 4
    prop = next(p for p in wide.metadata_props if p.key == "radarpose")
    meta = json.loads(prop.value)
    meta["channels"] = meta["channels"] + ["range"]
    meta["mean"], meta["std"] = meta["mean"] + [2.5], meta["std"] + [0.5]
    prop.value = json.dumps(meta)
    return wide


def test_members_with_fewer_channels_read_their_own(views):
    model, features = views
    member = onnx.load(str(model.path))
    wide = widened(member)
    four = np.concatenate([features, np.full(features[:, :1].shape, 0.3, np.float32)], axis=1)
    np.testing.assert_allclose(run(wide, four), run(member, features), atol=1e-5)
    combined = combine([member, wide], mirror=True)
    assert combined.graph.input[0].type.tensor_type.shape.dim[1].dim_value == 4
    np.testing.assert_allclose(run(combined, four), run(combine([member], mirror=True), features), atol=1e-5)



def test_members_normalised_differently_get_their_own_normalisation(views):
    """A member trained on other data (other normalisation statistics) sees its own normalised input:
    the combined model, fed the first member's normalisation, gives the mean of what each gives alone."""
    import json

    model, features = views
    member = onnx.load(str(model.path))
    other = onnx.ModelProto()
    other.CopyFrom(member)
    prop = next(p for p in other.metadata_props if p.key == "radarpose")
    meta = json.loads(prop.value)
    mean, std = np.array(meta["mean"]), np.array(meta["std"])
    meta["mean"], meta["std"] = (mean + [0.2, -0.1, 0.05]).tolist(), (std * [1.5, 0.8, 2.0]).tolist()
    prop.value = json.dumps(meta)
    raw = features * std[:, None, None] + mean[:, None, None]  # the maps before normalisation
    theirs = ((raw - np.array(meta["mean"])[:, None, None]) / np.array(meta["std"])[:, None, None]).astype(np.float32)
    expected = (run(member, features) + run(other, theirs)) / 2
    np.testing.assert_allclose(run(combine([member, other]), features), expected, atol=1e-5)
    np.testing.assert_allclose(run(combine([other, member]), theirs), expected, atol=1e-5)
