"""The .cfg parser and derived radar quantities, on the study's file and a real SDK file."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from radarpose_ros.core.radar.config import SPEED_OF_LIGHT_M_S, ConfigError, IqOrder, load_cfg, parse_cfg_text

STUDY_LINES = {
    "channelCfg": "channelCfg 15 7 0",
    "adcCfg": "adcCfg 2 1",
    "adcbufCfg": "adcbufCfg -1 0 1 1 1",
    "profileCfg": "profileCfg 0 77 7 6 56.3 0 0 63.2 1 142 3000 0 0 30",
    "chirp0": "chirpCfg 0 0 0 0 0 0 0 1",
    "chirp1": "chirpCfg 1 1 0 0 0 0 0 2",
    "chirp2": "chirpCfg 2 2 0 0 0 0 0 4",
    "frameCfg": "frameCfg 0 2 37 0 33.33 1 0",
    "lvds": "lvdsStreamCfg -1 0 1 0",
}


def cfg_text(**replace: str | None) -> str:
    lines = dict(STUDY_LINES)
    for key, value in replace.items():
        if value is None:
            del lines[key]
        else:
            lines[key] = value
    return "\n".join(["sensorStop", "flushCfg", *lines.values(), "sensorStart"]) + "\n"


def test_study_configuration_matches_the_thesis(study_cfg_path):
    config = load_cfg(study_cfg_path)
    # Thesis Table 4.3/4.4: 5.0 cm range resolution, 7.12 m maximum range.
    assert config.range_resolution_m == pytest.approx(0.050, abs=0.0005)
    assert config.max_range_m == pytest.approx(7.12, abs=0.01)
    assert config.sampled_bandwidth_hz == pytest.approx(2.99e9, rel=1e-3)  # "Bandwidth 2.99GHz"
    assert config.tx_order == (0, 1, 2)
    assert config.rx_count == 4 and config.num_virtual_channels == 12
    assert config.chirp_loops == 37 and config.samples_per_chirp == 142
    assert config.frame_rate_hz == pytest.approx(30.0, abs=0.01)
    # Velocity with TDM: three 63.3 us chirps between two chirps of one TX.
    assert config.tdm_chirp_interval_s == pytest.approx(3 * 63.3e-6)
    wavelength = SPEED_OF_LIGHT_M_S / config.center_frequency_hz
    assert config.max_velocity_m_s == pytest.approx(wavelength / (4 * 189.9e-6))
    assert config.velocity_resolution_m_s == pytest.approx(wavelength / (2 * 37 * 189.9e-6))
    # The frame straddles 1456-byte UDP payloads.
    assert config.bytes_per_frame == 142 * 4 * 3 * 37 * 4 == 252_192
    assert config.bytes_per_frame % 1456 != 0
    # Thesis 4.5.6: channels 1-4 and 9-12 (1-based) form the 8-element azimuth ULA.
    assert config.azimuth_ula_channels().tolist() == [0, 1, 2, 3, 8, 9, 10, 11]
    azimuth, elevation = config.virtual_array()
    assert azimuth[config.azimuth_ula_channels()].tolist() == list(range(8))
    assert elevation.tolist() == [0] * 4 + [1] * 4 + [0] * 4
    # Elevated TX2 channels sit above TX1 RX3/RX4 and TX3 RX1/RX2.
    assert config.elevation_pairs().tolist() == [[2, 4], [3, 5], [8, 6], [9, 7]]
    assert config.iq_order == IqOrder.Q_FIRST


def test_real_sdk_cfg_file(shared_data):
    """A real mmWave SDK 3.6 .cfg from mmwave-capture-std (BSD-3-Clause-Clear)."""
    logged = []
    path = shared_data / "dca1000" / "xwr18xx_profile_2023_01_01T00_00_00_000.cfg"
    config = parse_cfg_text(path.read_text(), source=path.name, log=logged.append)
    assert config.tx_order == (0, 2)  # TX1 then TX3
    assert config.samples_per_chirp == 256 and config.chirp_loops == 16
    assert config.bytes_per_frame == 256 * 4 * 2 * 16 * 4
    # The file's own header: range resolution 0.044 m, max radial velocity 1 m/s, resolution 0.13 m/s.
    assert config.range_resolution_m == pytest.approx(0.044, abs=0.0005)
    assert config.max_velocity_m_s == pytest.approx(1.0, abs=0.03)
    assert config.velocity_resolution_m_s == pytest.approx(0.13, abs=0.01)
    assert config.frame_period_s == pytest.approx(0.1)
    assert config.lvds_enabled
    assert config.azimuth_ula_channels().tolist() == list(range(8))
    assert config.elevation_pairs().shape == (0, 2)
    assert any("demo-only" in line and "cfarCfg" in line for line in logged)


@pytest.mark.parametrize(
    "replace, line_number, words",
    [
        ({"profileCfg": "profileCfg 0 77 7 6 50 0 0 63.2 1 142 3000 0 0 30"}, 4, "ramp too short"),
        ({"channelCfg": "channelCfg 15 3 0"}, 7, "uses TX3"),
        ({"chirp0": "chirpCfg 0 0 0 0 0 0 0 3"}, 5, "exactly one TX"),
        ({"chirp1": "chirpCfg 1 1 1 0 0 0 0 2"}, 6, "profile 1"),
        ({"frameCfg": "frameCfg 0 3 37 0 33.33 1 0"}, 8, "chirp 3"),
        ({"frameCfg": "frameCfg 0 2 37 0 5 1 0"}, 8, "frame too short"),
        ({"frameCfg": "frameCfg 0 2 300 0 100 1 0"}, 8, "numLoops"),
        ({"adcCfg": "adcCfg 1 1"}, 2, "16-bit"),
        ({"adcCfg": "adcCfg 2 0"}, 2, "real"),
        ({"profileCfg": "profileCfg 0 77 7 6 56.3 0 0 63.2 1 abc 3000 0 0 30"}, 4, "must be an integer"),
        ({"profileCfg": "profileCfg 0 77 7 6 56.3"}, 4, "needs 14 arguments"),
        ({"profileCfg": "profileCfg 0 60 7 6 56.3 0 0 63.2 1 142 3000 0 0 30"}, 4, "76-81 GHz"),
        ({"profileCfg": "profileCfg 0 80 7 6 56.3 0 0 63.2 1 142 3000 0 0 30"}, 4, "samples up to 83.371 GHz"),
        ({"profileCfg": "profileCfg 0 77 7 6 56.3 0 0 63.2 1 141 3000 0 0 30"}, 4, "even"),
        # Outside the device's limits (mmwavelink's rlProfileCfg_t): 100 Msps, a slope of 0.01 MHz/us, a ramp
        # of 6 ms, an ADC start of 50 us.
        ({"profileCfg": "profileCfg 0 77 7 6 56.3 0 0 63.2 1 142 100000 0 0 30"}, 4, "100000 ksps is outside"),
        ({"profileCfg": "profileCfg 0 77 7 6 56.3 0 0 0.01 1 142 3000 0 0 30"}, 4, "freqSlopeConst 0.01 MHz/us"),
        ({"profileCfg": "profileCfg 0 77 7 6 6000 0 0 0.5 1 142 3000 0 0 30"}, 4, "rampEndTime 6000 us"),
        ({"profileCfg": "profileCfg 0 77 7 50 100 0 0 20 1 142 3000 0 0 30"}, 4, "adcStartTime 50 us"),
    ],
)
def test_broken_files_name_the_line_and_the_rule(replace, line_number, words):
    text = cfg_text(**replace)
    with pytest.raises(ConfigError) as caught:
        parse_cfg_text(text, source="broken.cfg")
    error = caught.value
    # The line number in the message is of the generated file (sensorStop, flushCfg first).
    assert error.line_number == line_number + 2
    assert f"broken.cfg:{line_number + 2}" in str(error)
    if words:
        assert words in str(error)


def test_tx_not_enabled_in_channel_cfg_is_named():
    text = cfg_text(channelCfg="channelCfg 15 5 0")  # TX1 + TX3 only, but chirp 1 uses TX2
    with pytest.raises(ConfigError, match="uses TX2, which channelCfg does not enable"):
        parse_cfg_text(text, source="x.cfg")


@pytest.mark.parametrize("missing", ["profileCfg", "frameCfg", "channelCfg", "adcCfg"])
def test_missing_required_command(missing):
    with pytest.raises(ConfigError, match=f"required command {missing} is missing"):
        parse_cfg_text(cfg_text(**{missing: None}), source="x.cfg")


def test_duplicates_and_unknown_commands():
    with pytest.raises(ConfigError, match="chirp 1 is configured twice"):
        parse_cfg_text(cfg_text(chirp2="chirpCfg 1 2 0 0 0 0 0 4"))
    with pytest.raises(ConfigError, match="frameCfg appears twice"):
        parse_cfg_text(cfg_text() + "frameCfg 0 2 37 0 33.33 1 0\n")
    logged = []
    config = parse_cfg_text(cfg_text() + "fancyNewCmd 1 2 3\n% a comment\n\n", log=logged.append)
    assert config.chirp_loops == 37
    assert any("unknown command 'fancyNewCmd'" in line for line in logged)


def test_iq_order_follows_sample_swap_and_can_be_overridden():
    assert parse_cfg_text(cfg_text(adcbufCfg="adcbufCfg -1 0 0 1 1")).iq_order == IqOrder.I_FIRST
    assert parse_cfg_text(cfg_text()).iq_order == IqOrder.Q_FIRST
    assert parse_cfg_text(cfg_text(), iq_order=IqOrder.I_FIRST).iq_order == IqOrder.I_FIRST


def test_unreadable_files(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_cfg(tmp_path / "nope.cfg")
    binary = tmp_path / "binary.cfg"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(ConfigError, match="not a text file"):
        load_cfg(binary)


def test_mutated_files_never_raise_anything_but_config_error():
    """Random deletions and substitutions of tokens: a ConfigError or a valid config, never a traceback."""
    rng = np.random.default_rng(7)
    base = cfg_text().split()
    junk = ["0", "-1", "1e9", "nan", "x", "65535", "0.0", "%", "chirpCfg", "3"]
    for _ in range(500):
        words = list(base)
        for _ in range(rng.integers(1, 4)):
            i = rng.integers(len(words))
            if rng.random() < 0.5:
                words[i] = junk[rng.integers(len(junk))]
            else:
                del words[i]
        text = " ".join(words).replace(" sensorStop", "\nsensorStop").replace(" channelCfg", "\nchannelCfg")
        for command in ("adcCfg", "adcbufCfg", "profileCfg", "chirpCfg", "frameCfg", "lvdsStreamCfg"):
            text = text.replace(f" {command}", f"\n{command}")
        try:
            parse_cfg_text(text, log=lambda _: None)
        except ConfigError:
            pass


def test_inspect_command(study_cfg_path, tmp_path):
    out = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "inspect", str(study_cfg_path), "--json"],
                         capture_output=True, text=True, check=True).stdout
    table = json.loads(out)
    assert table["range_resolution_m"] == pytest.approx(0.0501, abs=1e-4)
    assert table["max_range_m"] == pytest.approx(7.12, abs=0.01)
    assert table["bytes_per_frame"] == 252192
    text = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "inspect", str(study_cfg_path)],
                          capture_output=True, text=True, check=True).stdout
    assert "range_resolution_m" in text and "0.0501" in text

    bad = tmp_path / "bad.cfg"
    bad.write_text(cfg_text(profileCfg="profileCfg 0 77 7 6 40 0 0 63.2 1 142 3000 0 0 30"))
    result = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "inspect", str(bad)],
                            capture_output=True, text=True)
    assert result.returncode == 2
    assert "ramp too short" in result.stderr and "bad.cfg:6" in result.stderr
    assert "Traceback" not in result.stderr
