"""LVDS words <-> complex cube, both I/Q orders, on hand-built words and a real frame."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from radarpose_ros.core.radar.adc import cube_to_raw, decode_groups, raw_to_cube
from radarpose_ros.core.radar.config import IqOrder, load_cfg


@pytest.fixture(scope="module")
def config(study_cfg_path):
    return load_cfg(study_cfg_path)


@pytest.mark.parametrize("order", [IqOrder.I_FIRST, IqOrder.Q_FIRST])
def test_word_order_by_hand(config, order):
    config = dataclasses.replace(config, iq_order=order)
    words = np.zeros(config.samples_per_frame * 2, dtype=np.int16)
    # First four words: two complex samples of loop 0, slot 0, RX 0.
    words[:4] = [1, 2, 3, 4]
    # Sample 5 of loop 1, slot 2, RX 3 (virtual channel 11): words of pair (4, 5).
    chirp_words = config.rx_count * config.samples_per_chirp * 2
    offset = (1 * config.num_tx_slots + 2) * chirp_words + 3 * config.samples_per_chirp * 2 + 2 * 4
    words[offset:offset + 4] = [10, 11, 12, 13]
    cube = raw_to_cube(words, config)
    if order == IqOrder.I_FIRST:
        assert cube[0, 0, :2].tolist() == [1 + 3j, 2 + 4j]
        assert cube[1, 11, 4:6].tolist() == [10 + 12j, 11 + 13j]
    else:
        assert cube[0, 0, :2].tolist() == [3 + 1j, 4 + 2j]
        assert cube[1, 11, 4:6].tolist() == [12 + 10j, 13 + 11j]
    np.testing.assert_array_equal(cube_to_raw(cube, config), words)


@pytest.mark.parametrize("order", [IqOrder.I_FIRST, IqOrder.Q_FIRST])
def test_decoding_matches_the_definition(config, order):
    """Against complex numbers assembled from the words' definition, on negative and extreme words too,
    in both precisions and from big-endian words."""
    config = dataclasses.replace(config, iq_order=order)
    words = np.random.default_rng(1).integers(-32768, 32768, config.samples_per_frame * 2).astype(np.int16)
    words[:8] = [-1, 32767, -32768, 0, -2, 1, -32768, 32767]
    groups = words.reshape(-1, 4).astype(np.float64)  # I0 I1 Q0 Q1 or Q0 Q1 I0 I1
    first, second = groups[:, :2], groups[:, 2:]
    real, imag = (first, second) if order == IqOrder.I_FIRST else (second, first)
    shape = (config.chirp_loops, config.num_virtual_channels, config.samples_per_chirp)
    expected = (real + 1j * imag).reshape(shape)
    np.testing.assert_array_equal(raw_to_cube(words, config), expected.astype(np.complex64))
    np.testing.assert_array_equal(raw_to_cube(words.astype(">i2"), config, dtype=np.complex128), expected)
    out = np.empty(words.size, dtype=np.float32)
    decode_groups(words.reshape(-1, 4), order, out.reshape(-1, 4))
    np.testing.assert_array_equal(out.view(np.complex64), expected.ravel().astype(np.complex64))


def test_round_trip_of_a_real_frame(openradar_frame):
    """OpenRadar's doppler_example_1.npy (Apache-2.0): I and Q stored as uint16, cast to int16."""
    cube, config = openradar_frame
    assert cube.shape == (128, 8, 128)
    words = cube_to_raw(cube, config)
    np.testing.assert_array_equal(raw_to_cube(words, config), cube)


def test_wrong_sizes_are_refused(config):
    with pytest.raises(ValueError, match="int16 words"):
        raw_to_cube(np.zeros(10, dtype=np.int16), config)
    with pytest.raises(ValueError, match="shape"):
        cube_to_raw(np.zeros((2, 2, 2), dtype=np.complex64), config)
