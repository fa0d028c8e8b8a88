"""Channel calibration (core.dsp.calibration, `radarpose calibrate`, range_doppler's ``calibration``): TI's
format and antenna order, the measurement on a simulated corner reflector, and the angles of a target with
and without it on a board with per-channel gain and phase errors."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO

from radarpose_ros.core.dsp.calibration import (
    PAIRS,
    CalibrationError,
    ChannelCalibration,
    calibration_from_cfg_text,
    measure,
)
from radarpose_ros.core.dsp.pipeline import PipelineParams, RawChain
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.config import load_cfg, parse_cfg_text
from radarpose_ros.core.sim.fmcw import FmcwSimulator, Scatterers, direct_paths
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene, channel_gains


@pytest.fixture(scope="module")
def config():
    return load_cfg(REPO / "config" / "awr1843_pose.cfg", log=lambda _: None)


def _board_errors(config, seed=11):
    """An uncalibrated board: 60 deg rms phase and 1 dB rms gain error per virtual channel."""
    spec = SceneSpec(seed=seed, channel_phase_deg=60.0, channel_gain_db=1.0)
    return channel_gains(spec, config.num_virtual_channels)


def test_ti_line_round_trip_and_antenna_order(config):
    values = np.exp(1j * np.radians(np.arange(PAIRS) * 10.0)) * np.linspace(0.5, 1.0, PAIRS)
    calibration = ChannelCalibration(values, 0.042)
    line = calibration.ti_line()
    words = line.split()
    assert words[0] == "compRangeBiasAndRxChanPhase" and len(words) == 2 + 2 * PAIRS
    back = calibration_from_cfg_text(f"% a comment\n{line}  % trailing\n")
    np.testing.assert_allclose(back.coefficients, values, atol=1e-5)
    assert back.range_bias_m == pytest.approx(0.042, abs=1e-5)
    # Chirps sent TX1, TX3, TX2 (TI's demo order): cube channel t * 4 + r is pair tx_order[t] * 4 + r.
    config = dataclasses.replace(config, tx_order=(0, 2, 1))
    per_channel = calibration.for_config(config)
    for t, tx in enumerate(config.tx_order):
        for r in range(4):
            assert per_channel[t * 4 + r] == pytest.approx(values[tx * 4 + r], abs=1e-6)


def test_a_real_cfgs_line_is_read(shared_data):
    """The DCA1000 capture's .cfg (../shared/data/dca1000) carries TI's default: the identity."""
    path = shared_data / "dca1000" / "xwr18xx_profile_2023_01_01T00_00_00_000.cfg"
    calibration = ChannelCalibration.load(path)
    assert calibration.is_identity
    parse_cfg_text(path.read_text(), log=lambda _: None)  # and the radar parser still takes the file


@pytest.mark.parametrize("text, match", [
    ("compRangeBiasAndRxChanPhase 0.0 1 0 1 0", "25 numbers"),
    ("compRangeBiasAndRxChanPhase 0.0 " + "1 0 " * 11 + "1 zero", "'zero' is not a number"),
    ("compRangeBiasAndRxChanPhase 0.0 " + "0 0 " + "1 0 " * 11, "tx1_rx1 is zero"),
    ("compRangeBiasAndRxChanPhase nan " + "1 0 " * 12, "not finite"),
])
def test_a_bad_ti_line_is_one_clear_error(text, match):
    with pytest.raises(CalibrationError, match=match) as error:
        calibration_from_cfg_text(text, "board.cfg")
    assert "board.cfg:1" in str(error.value)


def test_file_round_trip_and_bad_files(tmp_path):
    calibration = ChannelCalibration(np.exp(1j * np.arange(PAIRS)), -0.03)
    calibration.save(tmp_path / "c.yaml", note="test")
    back = ChannelCalibration.load(tmp_path / "c.yaml")
    np.testing.assert_allclose(back.coefficients, calibration.coefficients, atol=1e-6)
    assert back.range_bias_m == pytest.approx(-0.03)
    (tmp_path / "bad.yaml").write_text("range_bias_m: 0\ncoefficients: {tx1_rx1: [1, 0]}\n")
    with pytest.raises(CalibrationError, match="must name the 12 pairs"):
        ChannelCalibration.load(tmp_path / "bad.yaml")
    (tmp_path / "plain.cfg").write_text("sensorStop\n")
    with pytest.raises(CalibrationError, match="has no compRangeBiasAndRxChanPhase"):
        ChannelCalibration.load(tmp_path / "plain.cfg")
    with pytest.raises(CalibrationError, match="not found"):
        ChannelCalibration.load(tmp_path / "missing.yaml")


def _reflector_cubes(config, gains, range_m=2.0, frames=15):
    spec = SceneSpec(duration_s=frames * config.frame_period_s + 1e-6, seed=5, subjects=0, reflector_range_m=range_m,
                     channel_gains=tuple(gains))
    scene = SimulatedScene(config, spec)
    return [raw_to_cube(scene.frame(k)[0], config) for k in range(scene.frames)]


def test_measure_undoes_the_boards_channel_errors_and_finds_the_range_bias(config):
    gains = _board_errors(config)
    # Told the reflector is 5 cm nearer than it is, the measurement sees a range bias of +5 cm.
    measured = measure(_reflector_cubes(config, gains), config, reflector_range_m=1.95)
    assert measured.calibration.range_bias_m == pytest.approx(0.05, abs=0.005)
    corrected = gains * measured.calibration.for_config(config)
    phase_error = np.degrees(np.angle(corrected / corrected[0]))
    assert np.abs(phase_error).max() < 0.5, phase_error
    np.testing.assert_allclose(np.abs(corrected) / np.abs(corrected[0]), 1.0, atol=0.01)
    assert np.all(np.abs(measured.calibration.coefficients) <= 1.0 + 1e-9)  # fits TI's Q15 format


def test_no_reflector_is_a_clear_error(config):
    spec = SceneSpec(duration_s=0.2, seed=5, subjects=0, room=None)
    scene = SimulatedScene(config, spec)
    cubes = [raw_to_cube(scene.frame(k)[0], config) for k in range(scene.frames)]
    with pytest.raises(CalibrationError, match="no reflector near 2.5 m"):
        measure(cubes, config, reflector_range_m=2.5)


def _strongest_angles(params, config, gains, target):
    """(azimuth, elevation) in deg of the strongest point of the cloud of a lone target that walks
    towards the radar (along its line of sight, so that its angles stay)."""
    simulator = FmcwSimulator(config, seed=3, channel_gains=gains, leakage=False)
    scatterers = Scatterers(target[None, :], -0.4 * target[None, :] / np.linalg.norm(target), np.array([1.0]))
    chain = RawChain(params)
    for k in range(12):
        moved = Scatterers(scatterers.positions + scatterers.velocities * k * config.frame_period_s,
                           scatterers.velocities, scatterers.rcs_m2)
        cloud = chain.cloud(raw_to_cube(simulator.frame_words(direct_paths(moved, config, simulator.front_end), k),
                                        config), config, k)
    if not len(cloud):
        return None  # every angle fell outside the region of interest
    best = cloud[np.argmax(cloud["intensity"])]
    x, y, z = float(best["x"]), float(best["y"]), float(best["z"])
    return np.degrees(np.arctan2(y, x)), np.degrees(np.arcsin(z / np.sqrt(x * x + y * y + z * z)))


def test_calibrated_angles_are_within_half_a_degree(config, tmp_path):
    gains = _board_errors(config)
    measured = measure(_reflector_cubes(config, gains), config, reflector_range_m=2.0)
    measured.calibration.save(tmp_path / "board.yaml")
    fine = {"azimuth_step_deg": 0.1, "window_frames": 1}
    plain = PipelineParams.from_values({"mvdr_pointcloud": fine})
    calibrated = PipelineParams.from_values({"mvdr_pointcloud": fine,
                                             "range_doppler": {"calibration": str(tmp_path / "board.yaml")}})
    for azimuth, elevation in ((20.0, 8.0), (-12.0, -5.0)):
        a, e = np.radians(azimuth), np.radians(elevation)
        target = 2.5 * np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
        ideal = _strongest_angles(plain, config, None, target)
        off = _strongest_angles(plain, config, gains, target)
        fixed = _strongest_angles(calibrated, config, gains, target)
        assert np.hypot(ideal[0] - azimuth, ideal[1] - elevation) < 0.5, ideal
        assert off is None or np.hypot(off[0] - azimuth, off[1] - elevation) > 2.0, off  # the board's errors
        assert abs(fixed[0] - azimuth) < 0.5 and abs(fixed[1] - elevation) < 0.5, fixed


def test_calibrate_command_on_a_simulated_recording(tmp_path):
    bag = tmp_path / "reflector"
    run = [sys.executable, "-m", "radarpose_ros.cli"]
    subprocess.run(run + ["simulate", "--subjects", "0", "--reflector-range", "2.0", "--channel-phase-deg", "60",
                          "--duration", "0.5", "--seed", "5", "--out", str(bag), "--no-progress"],
                   check=True, capture_output=True, cwd=REPO)
    out = tmp_path / "board.yaml"
    result = subprocess.run(run + ["calibrate", str(bag), "--reflector-range", "2.0", "--out", str(out)],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stderr
    assert "compRangeBiasAndRxChanPhase" in result.stdout and out.exists()
    assert abs(ChannelCalibration.load(out).range_bias_m) < 0.005
    # Wrong range, no bag, bad calibration file for evaluate: one line each, exit 2.
    for args, match in ((["calibrate", str(bag), "--reflector-range", "3.2"], "no reflector near 3.2 m"),
                        (["calibrate", str(tmp_path / "none"), "--reflector-range", "2"], "none"),
                        (["evaluate", str(bag), "--calibration", str(tmp_path / "x.yaml")], "not found")):
        result = subprocess.run(run + args + ["--out" if args[0] == "calibrate" else "--no-progress"]
                                + ([str(tmp_path / "o.yaml")] if args[0] == "calibrate" else []),
                                capture_output=True, text=True, cwd=REPO)
        assert result.returncode == 2 and match in result.stderr, result.stderr
        assert "Traceback" not in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_range_doppler_node_with_a_bad_calibration_file_says_so_and_exits(tmp_path):
    from conftest import node_command

    (tmp_path / "board.cfg").write_text("compRangeBiasAndRxChanPhase 0.0 1 0 1 0\n")
    result = subprocess.run(node_command("radarpose_ros.nodes.range_doppler", "-p",
                                         f"calibration:={tmp_path / 'board.cfg'}"),
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert "calibration" in result.stderr and "board.cfg:1" in result.stderr and "25 numbers" in result.stderr
    assert "Traceback" not in result.stderr


def test_run_applies_the_radar_cfgs_calibration(tmp_path):
    """`radarpose run`: a .cfg calibrated with TI's tools needs nothing more; the params file's own wins."""
    import yaml

    from radarpose_ros.graph.demo import live_specs

    cfg = tmp_path / "board.cfg"
    line = ChannelCalibration(np.exp(1j * np.arange(PAIRS)), 0.02).ti_line()
    cfg.write_text((REPO / "config" / "awr1843_pose.cfg").read_text() + line + "\n")
    params = yaml.safe_load((REPO / "config" / "awr1843_live.yaml").read_text())
    params["dca1000_ingest"]["ros__parameters"]["radar_cfg"] = str(cfg)
    (tmp_path / "live.yaml").write_text(yaml.safe_dump(params))
    specs = {spec.name: spec for spec in live_specs(tmp_path / "live.yaml")}
    assert specs["range_doppler"].parameters == {"calibration": str(cfg.resolve())}
    params["range_doppler"]["ros__parameters"]["calibration"] = "mine.yaml"
    (tmp_path / "live.yaml").write_text(yaml.safe_dump(params))
    specs = {spec.name: spec for spec in live_specs(tmp_path / "live.yaml")}
    assert specs["range_doppler"].parameters == {}
    params["range_doppler"]["ros__parameters"]["calibration"] = ""
    params["dca1000_ingest"]["ros__parameters"]["radar_cfg"] = str(REPO / "config" / "awr1843_pose.cfg")
    (tmp_path / "live.yaml").write_text(yaml.safe_dump(params))
    specs = {spec.name: spec for spec in live_specs(tmp_path / "live.yaml")}
    assert specs["range_doppler"].parameters == {}
