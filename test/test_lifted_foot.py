"""tools/lifted_foot.py: how far a model lifts a lifted foot, on figures known by construction and on a dataset."""
from __future__ import annotations

import re
import subprocess
import sys

import numpy as np
from conftest import REPO, load_tool

from radarpose_ros.core.pose.skeleton import JOINT_INDEX

RIGHT, LEFT = JOINT_INDEX["right_ankle"], JOINT_INDEX["left_ankle"]


def _tool():
    return load_tool("lifted_foot")


def test_lift_statistics_of_known_skeletons():
    tool = _tool()
    truth = np.zeros((4, 13, 3))
    truth[:, :, 2] = 1.0                      # every other joint well above the feet
    truth[:, RIGHT, 2] = truth[:, LEFT, 2] = 0.0
    truth[0, RIGHT, 2] = 0.4                  # the right foot lifted
    truth[1, LEFT, 2] = 0.3                   # the left foot lifted
    truth[2, RIGHT, 2] = 0.1                  # below the threshold: not counted
    predicted = truth.copy()
    predicted[0, RIGHT, 2] = 0.1              # lifted a quarter as high: 0.3 m off
    predicted[1, LEFT, 2], predicted[1, RIGHT, 2] = 0.0, 0.2   # the wrong foot lifted: 0.3 m off the lifted one
    stats = tool.lift_statistics(predicted, truth, min_lift=0.15)
    assert stats["frames"] == 4 and stats["lifted_frames"] == 2
    assert np.isclose(stats["true_lift_m"], 0.35)
    assert np.isclose(stats["predicted_lift_m"], (0.1 + 0.2) / 2)
    assert np.isclose(stats["lifted_foot_share"], 0.5)
    assert np.isclose(stats["lifted_ankle_error_m"], 0.3)
    assert tool.lift_statistics(predicted, truth, min_lift=0.5) is None


def test_turn_rate_of_hips_turning_at_300_deg_s():
    tool = _tool()
    stamps_ns = np.arange(30) * 33_333_333
    heading = np.radians(300.0) * stamps_ns * 1e-9 + 3.0  # through the +-180 deg wrap
    truth = np.zeros((30, 13, 3))
    across = 0.1 * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    truth[:, JOINT_INDEX["left_hip"], :2], truth[:, JOINT_INDEX["right_hip"], :2] = across, -across
    np.testing.assert_allclose(tool.turn_rate(truth, stamps_ns), 300.0, rtol=1e-6)


def test_the_tool_on_a_simulated_dataset_and_a_bad_file(tmp_path):
    dataset = tmp_path / "spin.npz"
    made = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--dataset", str(dataset),
                           "--duration", "1.5", "--seed", "45999", "--motion", "procedural:spin", "--features",
                           "views", "--channels", "count,intensity,velocity,recent,age", "--no-progress"],
                          capture_output=True, text=True, timeout=300, cwd=REPO)
    assert made.returncode == 0, made.stderr
    model = REPO / "config" / "models" / "pose_motion.onnx"
    result = subprocess.run([sys.executable, str(REPO / "tools" / "lifted_foot.py"), str(model), str(dataset),
                             "--min-lift", "0", "--by-turn"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    found = re.search(r"(\d+) of (\d+) frames .*true lift ([\d.]+) m, predicted (-?[\d.]+) m, lifted foot higher (\d+) %, "
                      r"lifted ankle off ([\d.]+) cm", result.stdout)
    assert found, result.stdout
    lifted, frames = int(found.group(1)), int(found.group(2))
    assert lifted == frames > 20                # --min-lift 0: every frame
    assert 0.0 <= float(found.group(3)) < 0.6 and float(found.group(6)) < 100.0
    bands = re.search(r"by turn rate: (.*)", result.stdout).group(1).split("; ")
    assert [b.split(" deg/s")[0] for b in bands] == ["0-200", "200-400", "400-600", "600+"]
    counted = sum(int(m.group(1)) for m in re.finditer(r"deg/s: (\d+) frames", result.stdout))
    assert counted == lifted                    # every frame in one band
    bad = subprocess.run([sys.executable, str(REPO / "tools" / "lifted_foot.py"), str(model), str(REPO / "README.md")],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "README.md" in bad.stderr and "Traceback" not in bad.stderr
