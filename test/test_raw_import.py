"""adc_data.bin and the study's HDF5 layout -> bags of RadarFrame, read back through rosbags."""
from __future__ import annotations

import subprocess
import sys

import h5py
import numpy as np
import pytest

from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.adc_bin import AdcBinError, read_bin_frames, write_bin
from radarpose_ros.core.radar.config import load_cfg
from radarpose_ros.core.radar.frame_fields import config_from_frame
from radarpose_ros.core.radar.test_pattern import point_target_cube, point_target_frame
from radarpose_ros.offline.bags import BagError, read_messages
from radarpose_ros.offline.raw_import import RawImportError, import_hdf5


@pytest.fixture(scope="module")
def config(study_cfg_path):
    return load_cfg(study_cfg_path)


def test_bin_round_trip_through_a_bag(tmp_path, config, study_cfg_path):
    frames = np.stack([point_target_frame(config, 1.0 + 0.5 * k, frame_index=k) for k in range(4)])
    bin_path = tmp_path / "adc_data.bin"
    write_bin(bin_path, frames)
    with open(bin_path, "ab") as handle:  # a capture stopped mid-frame
        handle.write(b"\x01\x02" * 100)
    assert read_bin_frames(bin_path, config).shape == (4, config.samples_per_frame * 2)
    out = tmp_path / "bag"
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "import-bin", "--bin", str(bin_path),
                             "--cfg", str(study_cfg_path), "--out", str(out)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    # The partial frame is said, in one line, with its size.
    assert "the last 200 bytes are a partial frame" in result.stderr and "left out" in result.stderr
    assert "wrote 4 RadarFrame" in result.stdout
    messages = list(read_messages(out))
    assert [m[0] for m in messages] == ["/radar/adc"] * 4
    period = int(round(config.frame_period_s * 1e9))
    assert [m[1] - messages[0][1] for m in messages] == [k * period for k in range(4)]
    for k, (_, _, msg) in enumerate(messages):
        assert msg.frame_number == k and msg.complete and msg.header.frame_id == "radar_link"
        np.testing.assert_array_equal(msg.samples, frames[k])
        assert config_from_frame(msg).bytes_per_frame == config.bytes_per_frame


def test_bin_errors(tmp_path, config):
    tiny = tmp_path / "tiny.bin"
    tiny.write_bytes(bytes(100))
    with pytest.raises(AdcBinError, match="less than one frame of 252192 bytes"):
        read_bin_frames(tiny, config)
    with pytest.raises(AdcBinError, match="file not found"):
        read_bin_frames(tmp_path / "none.bin", config)
    # A capture folder (what mmWave Studio writes into) is named as one, with the .bin files it holds.
    capture = tmp_path / "capture"
    capture.mkdir()
    (capture / "adc_data_Raw_0.bin").write_bytes(bytes(100))
    with pytest.raises(AdcBinError, match=r"a folder, not a \.bin file \(it holds adc_data_Raw_0\.bin\)"):
        read_bin_frames(capture, config)


def write_study_hdf5(path, config, frames: int, layout: str = "complex", break_frame: int | None = None):
    with h5py.File(path, "w") as h5:
        profile = h5.create_group("Sensors/TI_Radar/Parameters/profileCfg")
        for name, value in (("startFreq", 77.0), ("idleTime", 7.0), ("adcStartTime", 6.0), ("rampEndTime", 56.3),
                            ("freqSlopeConst", 63.2), ("numAdcSamples", 142), ("digOutSampleRate", 3000)):
            profile.create_dataset(name, data=value)
        frame_cfg = h5.create_group("Sensors/TI_Radar/Parameters/frameCfg")
        frame_cfg.attrs["numLoops"] = 37
        frame_cfg.attrs["framePeriodicity"] = 33.33
        cubes = []
        for k in range(frames):
            cube = np.round(point_target_cube(config, 1.5, frame_index=k))  # [loops, channels, samples]
            study = np.transpose(cube, (1, 0, 2))  # [channels, chirps, samples]
            if k == break_frame:
                study = study[:, :10]
            if layout == "complex":
                data = study.astype(np.complex64)
            elif layout == "compound":
                data = np.zeros(study.shape, dtype=[("real", "<f4"), ("imag", "<f4")])
                data["real"], data["imag"] = study.real, study.imag
            else:
                data = np.stack([study.real, study.imag]).astype(np.int16)
            h5.create_dataset(f"Sensors/TI_Radar/Data/Frame_{k}/frame_data", data=data)
            cubes.append(cube)
    return cubes


@pytest.mark.parametrize("layout", ["complex", "compound", "stacked"])
def test_hdf5_import(tmp_path, config, layout):
    path = tmp_path / "capture.h5"
    cubes = write_study_hdf5(path, config, 3, layout)
    assert import_hdf5(path, tmp_path / "bag") == 3
    messages = [m for _, _, m in read_messages(tmp_path / "bag")]
    for cube, msg in zip(cubes, messages):
        derived = config_from_frame(msg)
        assert derived.tx_order == (0, 1, 2) and derived.range_resolution_m == pytest.approx(config.range_resolution_m)
        np.testing.assert_array_equal(raw_to_cube(msg.samples, derived), cube.astype(np.complex64))


def test_hdf5_errors(tmp_path, config):
    path = tmp_path / "broken.h5"
    write_study_hdf5(path, config, 3, break_frame=2)
    with pytest.raises(RawImportError, match=r"Frame_2/frame_data has shape \(12, 10, 142\)"):
        import_hdf5(path, tmp_path / "bag")
    # The frames before the bad one are kept.
    assert len(list(read_messages(tmp_path / "bag"))) == 2
    with h5py.File(tmp_path / "empty.h5", "w") as h5:
        h5.create_group("Sensors/TI_Radar/Data")
    with pytest.raises(RawImportError, match="no Frame_<i> groups"):
        import_hdf5(tmp_path / "empty.h5", tmp_path / "bag2")
    (tmp_path / "not.h5").write_text("hello")
    with pytest.raises(RawImportError, match="not a readable HDF5 file"):
        import_hdf5(tmp_path / "not.h5", tmp_path / "bag3")


def test_corrupt_and_missing_bags(tmp_path):
    with pytest.raises(BagError, match="no such bag"):
        list(read_messages(tmp_path / "nothing"))
    bag = tmp_path / "junk"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("not: [a, bag")
    with pytest.raises(BagError, match="cannot read the bag"):
        list(read_messages(bag))


def damage_file(path, damage: str, at: float, length: int) -> None:
    """Truncate ``path`` to half, or overwrite ``length`` bytes from ``at`` (a fraction of it) with noise."""
    size = path.stat().st_size
    with open(path, "r+b") as handle:
        if damage == "truncate":
            handle.truncate(size // 2)
        else:
            handle.seek(int(size * at))
            handle.write(np.random.default_rng(0).bytes(length))


@pytest.mark.parametrize("damage", ["truncate", "overwrite"])
def test_damaged_mcap_is_one_bag_error(tmp_path, damage):
    """A truncated or overwritten copy of the sample bag: BagError naming the bag, nothing else."""
    import shutil

    from conftest import REPO

    bag = tmp_path / "bag"
    shutil.copytree(REPO / "bags" / "mars_subject4_validate", bag)
    mcap = bag / "mars_subject4_validate.mcap"
    damage_file(mcap, damage, at=1 / 3, length=5000)
    with pytest.raises(BagError, match=str(bag)):
        for _ in read_messages(bag):
            pass


@pytest.mark.parametrize("damage", ["truncate", "overwrite"])
def test_damaged_sqlite3_bag_is_one_bag_error(tmp_path, damage):
    """The same for rosbag2's sqlite3 storage: one BagError naming the bag, the messages before it delivered."""
    from radarpose_ros.offline.bags import RELIABLE_QOS, BagWriter, skeleton_message

    bag = tmp_path / "sq"
    with BagWriter(bag, storage="sqlite3") as writer:
        writer.add_topic("/ground_truth/skeleton", "radarpose_msgs/msg/Skeleton", RELIABLE_QOS)
        for k in range(2000):
            stamp = 1_000_000_000 + k * 10_000_000
            writer.write("/ground_truth/skeleton", stamp, skeleton_message(np.full((13, 3), k / 1000), stamp,
                                                                           "radar_link"))
    assert sum(1 for _ in read_messages(bag)) == 2000
    db = next(bag.glob("*.db3"))
    damage_file(db, damage, at=1 / 2, length=db.stat().st_size // 4)
    delivered = 0
    with pytest.raises(BagError, match=str(bag)):
        for _ in read_messages(bag):
            delivered += 1
    assert delivered < 2000
