"""The FMCW simulator against physics: analytic bins and angles, the radar equation, resolution, noise.

Every expectation here is computed from the radar's parameters with textbook
formulas (beat frequency 2 R S / c, Doppler 2 v / lambda, array phase pi sin),
and measured with plain NumPy FFTs of the int16 words, not with the simulator's
own helpers or the project's DSP.
"""
from __future__ import annotations

import itertools

import numpy as np
import pytest
from test_dca1000_ingest import graph  # noqa: F401  (the fixture)

from radarpose_ros.core.pose.skeleton import JOINT_INDEX
from radarpose_ros.core.radar.adc import raw_to_cube
from radarpose_ros.core.radar.config import parse_cfg_text
from radarpose_ros.core.sim.body import POSES, STUDY_POSES, BodyShape, MotionSequence, kinematics
from radarpose_ros.core.sim.fmcw import FmcwSimulator, FrontEnd, Scatterers, direct_paths, floor_bounce_paths
from radarpose_ros.core.sim.scene import SceneSpec, SimulatedScene

C = 299_792_458.0


def study_text(study_cfg_path) -> str:
    return study_cfg_path.read_text()


def config_with_tx_order(text: str, order: tuple[int, ...]):
    """The study's .cfg with chirp slot t on TX order[t] (0 = TX1)."""
    lines = [line for line in text.splitlines() if not line.startswith(("chirpCfg", "channelCfg", "frameCfg"))]
    mask = sum(1 << t for t in set(order))
    at = next(i for i, line in enumerate(lines) if line.startswith("profileCfg")) + 1
    chirps = [f"chirpCfg {i} {i} 0 0 0 0 0 {1 << t}" for i, t in enumerate(order)]
    lines[at:at] = chirps + [f"frameCfg 0 {len(order) - 1} 37 0 33.33 1 0"]
    lines.insert(at - 1, f"channelCfg 15 {mask} 0")
    return parse_cfg_text("\n".join(lines), source=f"tx order {order}", log=lambda _: None)


TX_ORDERS = list(itertools.permutations((0, 1, 2))) + [(0, 2), (2, 0)]
TARGETS = [  # range m, radial velocity m/s, azimuth deg, elevation deg
    (1.2, 0.0, 0.0, 0.0),
    (2.5, 0.8, 20.0, 10.0),
    (4.0, -1.5, -35.0, -8.0),
    (3.1, 2.5, 40.0, 14.0),
]


def point_target(range_m, velocity, azimuth_deg, elevation_deg, rcs=10.0) -> Scatterers:
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    unit = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return Scatterers(range_m * unit[None], velocity * unit[None], [rcs])


def dft_at(cube: np.ndarray, cycles_per_sample: float) -> np.ndarray:
    """The range-DFT value of every (loop, channel) at one exact beat frequency."""
    n = np.arange(cube.shape[-1])
    return cube @ np.exp(-2j * np.pi * cycles_per_sample * n)


def peak_frequency(signal: np.ndarray, axis: int, pad: int, signed: bool = True) -> float:
    """Frequency (cycles per sample; signed, or in [0, 1) for complex-sampled beat tones) of the strongest
    zero-padded FFT bin, power summed over the other axes."""
    spectrum = np.abs(np.fft.fft(signal, n=pad, axis=axis)) ** 2
    other = tuple(a for a in range(signal.ndim) if a != axis % signal.ndim)
    power = spectrum.sum(axis=other)
    k = int(np.argmax(power))
    return float(np.fft.fftfreq(pad)[k] if signed else k / pad)


@pytest.mark.parametrize("order", TX_ORDERS, ids=lambda o: "tx" + "".join(str(t + 1) for t in o))
def test_point_target_lands_in_the_analytic_range_doppler_and_angle(study_cfg_path, order):
    config = config_with_tx_order(study_text(study_cfg_path), order)
    sim = FmcwSimulator(config, FrontEnd(), seed=7)
    for range_m, velocity, azimuth_deg, elevation_deg in TARGETS:
        label = f"target {range_m} m, {velocity} m/s, az {azimuth_deg}, el {elevation_deg}, order {order}"
        paths = direct_paths(point_target(range_m, velocity, azimuth_deg, elevation_deg), config, sim.front_end)
        cube = raw_to_cube(sim.frame_words(paths, frame_index=3), config).astype(np.complex128)
        samples = config.samples_per_chirp

        # Range: beat frequency 2 R S / c (plus the Doppler shift 2 v / lambda, a few mm here).
        f_beat = peak_frequency(cube, axis=2, pad=64 * samples, signed=False)
        range_measured = f_beat * config.sample_rate_hz * C / (2 * config.slope_hz_per_s)
        assert range_measured == pytest.approx(range_m, abs=0.01), label

        # Doppler: phase advance 4 pi v T_loop / lambda between loops of one TX slot.
        z = dft_at(cube, f_beat)  # [loops, channels]
        rx = config.rx_count
        f_loop = peak_frequency(z[:, :rx], axis=0, pad=4096)
        velocity_measured = f_loop * config.wavelength_m / (2 * config.tdm_chirp_interval_s)
        assert velocity_measured == pytest.approx(velocity, abs=0.02), label

        # TDM-MIMO: slot t is transmitted t chirp times later, so a moving target adds 2 pi f_D t T_chirp.
        f_doppler = 2 * velocity_measured / config.wavelength_m
        slot = np.repeat(np.arange(config.num_tx_slots), rx)
        loops = np.arange(config.chirp_loops)[:, None]
        compensation = np.exp(-2j * np.pi * f_doppler * (loops * config.tdm_chirp_interval_s
                                                          + slot[None, :] * config.chirp_time_s))
        channels = (z * compensation).mean(axis=0)  # [channels], the array snapshot

        az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
        ula = config.azimuth_ula_channels()
        if len(ula) >= 4:
            # Azimuth: the phase grows by pi * u_y per half wavelength along the ULA.
            u_y = 2 * peak_frequency(channels[ula], axis=0, pad=4096)
            assert u_y == pytest.approx(np.cos(el) * np.sin(az), abs=0.01), label
        pairs = config.elevation_pairs()
        if len(pairs):
            # Elevation: TX2 sits half a wavelength higher, at the azimuth of the pair's lower channel.
            cross = np.sum(channels[pairs[:, 1]] * np.conj(channels[pairs[:, 0]]))
            assert np.angle(cross) / np.pi == pytest.approx(np.sin(el), abs=0.01), label
            if velocity != 0:  # without the TDM compensation the elevation phase is off by the slot delay
                for lower, upper in pairs:
                    raw_cross = np.sum(z[:, upper] * np.conj(z[:, lower]))
                    delay = (slot[upper] - slot[lower]) * config.chirp_time_s
                    expected = np.pi * np.sin(el) + 2 * np.pi * f_doppler * delay
                    assert np.angle(raw_cross * np.exp(-1j * expected)) == pytest.approx(0.0, abs=0.05), label


def quiet_simulator(config, **front_end) -> FmcwSimulator:
    return FmcwSimulator(config, FrontEnd(**front_end), noise=False, leakage=False)


def test_received_power_falls_as_range_to_the_fourth(study_cfg_path):
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    sim = quiet_simulator(config)
    powers = {}
    for range_m in (0.8, 1.6, 3.2, 6.4):
        paths = direct_paths(point_target(range_m, 0.0, 0.0, 0.0, rcs=1.0), config, sim.front_end)
        cube = sim.frame_cube(paths).astype(np.complex128)
        f = 2 * range_m * config.slope_hz_per_s / C / config.sample_rate_hz
        powers[range_m] = float(np.mean(np.abs(dft_at(cube, f)) ** 2))
    ranges = np.array(sorted(powers))
    slope = np.polyfit(np.log10(ranges), 10 * np.log10([powers[r] for r in ranges]), 1)[0]
    assert slope == pytest.approx(-40.0, abs=0.1)  # dB per decade: 1/R^4


def test_targets_farther_apart_than_the_range_resolution_are_resolved(study_cfg_path):
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    sim = quiet_simulator(config)
    resolution = C / (2 * config.sampled_bandwidth_hz)
    samples = config.samples_per_chirp

    def peaks(separation_in_resolutions: float) -> int:
        # Equal echoes; the second at 30 deg azimuth so that their relative phase differs from channel to channel.
        gain = 1 / np.cos(np.radians(30)) ** (2 * sim.front_end.azimuth_exponent)
        first = point_target(2.0, 0.0, 0.0, 0.0, rcs=1.0)
        second = point_target(2.0 + separation_in_resolutions * resolution, 0.0, 30.0, 0.0, rcs=gain)
        cube = sim.frame_cube(direct_paths(Scatterers.concatenate([first, second]), config, sim.front_end))
        pad = 32 * samples
        power = (np.abs(np.fft.fft(cube[0], n=pad, axis=-1)) ** 2).sum(axis=0)  # rectangular window
        bin_m = config.sample_rate_hz / pad * C / (2 * config.slope_hz_per_s)
        lo, hi = int(1.5 / bin_m), int(2.8 / bin_m)
        band = power[lo:hi]
        local_max = (band[1:-1] > band[:-2]) & (band[1:-1] > band[2:]) & (band[1:-1] > 0.3 * band.max())
        return int(local_max.sum())

    assert peaks(1.3) == 2
    assert peaks(2.0) == 2
    assert peaks(0.6) == 1
    assert peaks(0.3) == 1


@pytest.mark.parametrize("noise_figure_db, rx_gain_db", [(15.0, None), (10.0, 36.0)])
def test_noise_floor_matches_the_noise_figure(study_cfg_path, noise_figure_db, rx_gain_db):
    """k T0 F Fs at the input, through the receiver gain to a 1 V full-scale 16-bit ADC into 50 ohm."""
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    sim = FmcwSimulator(config, FrontEnd(noise_figure_db=noise_figure_db, rx_gain_db=rx_gain_db), seed=3,
                        leakage=False)
    empty = direct_paths(Scatterers(np.zeros((0, 3)), np.zeros((0, 3)), []), config, sim.front_end)
    words = np.concatenate([sim.frame_words(empty, k) for k in range(4)]).astype(np.float64)
    measured = np.mean(words ** 2) * 2  # E|n|^2 per complex sample, counts^2
    gain_db = rx_gain_db if rx_gain_db is not None else 30.0  # the study's profileCfg rxGain
    noise_w = 1.380649e-23 * 290.0 * 10 ** (noise_figure_db / 10) * config.sample_rate_hz
    counts_per_volt = 32767.0 / 1.0
    expected = noise_w * 2 * 50.0 * 10 ** (gain_db / 10) * counts_per_volt ** 2 + 2 / 12  # + quantisation
    assert 10 * np.log10(measured / expected) == pytest.approx(0.0, abs=0.1)


def test_post_fft_snr_matches_the_radar_equation(study_cfg_path):
    """SNR after coherent integration of N samples and L loops: N L P_r / (k T0 F Fs)."""
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    front = FrontEnd()
    sim = FmcwSimulator(config, front, seed=11, leakage=False)
    range_m, rcs = 5.0, 0.5
    paths = direct_paths(point_target(range_m, 0.0, 0.0, 0.0, rcs=rcs), config, front)
    frames = [raw_to_cube(sim.frame_words(paths, k), config).astype(np.complex128) for k in range(6)]
    f = 2 * range_m * config.slope_hz_per_s / C / config.sample_rate_hz
    signal = np.mean([np.abs(dft_at(cube, f).sum(axis=0)) ** 2 for cube in frames])  # per channel, all loops
    noise_f = f + 37 / config.samples_per_chirp  # a whole number of bins away: no leakage of the target
    noise = np.mean([np.abs(dft_at(cube, noise_f).sum(axis=0)) ** 2 for cube in frames])
    measured_db = 10 * np.log10(signal / noise - 1)
    wavelength = C / config.center_frequency_hz
    pt, g = 10 ** ((12.0 - 30) / 10), 10 ** (10.5 / 10)
    received = pt * g * g * wavelength ** 2 * rcs / ((4 * np.pi) ** 3 * range_m ** 4 * 10 ** (2.0 / 10))
    noise_w = 1.380649e-23 * 290.0 * 10 ** (15.0 / 10) * config.sample_rate_hz
    expected_db = 10 * np.log10(config.samples_per_chirp * config.chirp_loops * received / noise_w)
    assert measured_db == pytest.approx(expected_db, abs=0.6)


def test_clipping_and_quantisation(study_cfg_path):
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    sim = quiet_simulator(config)
    near = direct_paths(point_target(0.3, 0.0, 0.0, 0.0, rcs=100.0), config, sim.front_end)
    cube = sim.frame_cube(near)
    words = sim.frame_words(near)
    assert sim.clipped_fraction(cube) > 0.1
    assert words.dtype == np.int16 and words.max() == 32767 and words.min() == -32768
    far = direct_paths(point_target(3.0, 0.0, 0.0, 0.0, rcs=1.0), config, sim.front_end)
    decoded = raw_to_cube(sim.frame_words(far), config)
    np.testing.assert_array_equal(decoded, np.rint(sim.frame_cube(far).real) + 1j * np.rint(sim.frame_cube(far).imag))


def test_floor_multipath_adds_the_longer_bounce_paths(study_cfg_path):
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    front = FrontEnd()
    target = point_target(3.0, 0.0, 0.0, 0.0)
    bounce = floor_bounce_paths(target, config, front, floor_z_m=-1.0, reflection=0.5)
    image_range = np.hypot(3.0, 2.0)
    np.testing.assert_allclose(np.sort(bounce.length_m), [3.0 + image_range, 3.0 + image_range, 2 * image_range])
    # The bounce arrives from below: from the mirror image at z = -2 m.
    assert bounce.u_rx[0, 2] == pytest.approx(-2.0 / image_range)
    direct = direct_paths(target, config, front)
    assert np.all(np.abs(bounce.amplitude) < np.abs(direct.amplitude[0]))


def test_people_follow_the_study_poses_and_stand_on_the_floor():
    shape = BodyShape.average(1.75)
    raised = kinematics(shape, POSES["arms_raised"].array()).joints
    neutral = kinematics(shape, POSES["neutral"].array()).joints
    j = JOINT_INDEX
    assert raised[j["right_wrist"], 2] > raised[j["head"], 2] > neutral[j["right_wrist"], 2]
    left = kinematics(shape, POSES["left_arm_extension"].array()).joints
    # The body frame has y to the person's left: the extended left wrist is far out at shoulder height.
    assert left[j["left_wrist"], 1] > 0.6 and abs(left[j["left_wrist"], 2] - left[j["left_shoulder"], 2]) < 0.05
    for name, pose in POSES.items():
        joints = kinematics(shape, pose.array()).joints
        assert min(joints[j["right_ankle"], 2], joints[j["left_ankle"], 2]) == pytest.approx(shape.ankle_height)
        for a, b, length in ((j["right_shoulder"], j["right_elbow"], shape.upper_arm),
                             (j["left_knee"], j["left_ankle"], shape.shin)):
            assert np.linalg.norm(joints[a] - joints[b]) == pytest.approx(length), name


def test_motion_sequences_hold_poses_and_move_smoothly():
    rng = np.random.default_rng(5)
    sequence = MotionSequence(STUDY_POSES, 40.0, rng)
    t = np.arange(0, 40, 1 / 30)
    angles = np.array([sequence.at(s)[0] for s in t])
    labels = [sequence.at(s)[1] for s in t]
    assert set(STUDY_POSES) <= set(labels)
    step = np.abs(np.diff(angles, axis=0)).max()
    assert step < 180.0 / 30 + 0.1  # degrees per frame: limbs swing at most 180 deg/s, no jumps
    held = [a for a, label in zip(angles, labels) if label == "star"]
    np.testing.assert_allclose(held[0], POSES["star"].array())


def test_a_scene_is_deterministic_for_its_seed_and_has_ground_truth(study_cfg_path):
    config = config_with_tx_order(study_text(study_cfg_path), (0, 1, 2))
    a = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=4, subjects=2))
    b = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=4, subjects=2))
    c = SimulatedScene(config, SceneSpec(duration_s=2.0, seed=5, subjects=2))
    words_a, truth_a = a.frame(10)
    words_b, truth_b = b.frame(10)
    np.testing.assert_array_equal(words_a, words_b)
    assert not np.array_equal(words_a, c.frame(10)[0])
    assert [t.track_id for t in truth_a] == [0, 1]
    for truth, again in zip(truth_a, truth_b):
        np.testing.assert_array_equal(truth.joints, again.joints)
        # Facing the radar 1.5-3.5 m away, feet on the floor 1 m below it (radar_link, REP 103).
        assert 1.3 < truth.joints[:, 0].mean() < 3.6
        assert truth.joints[:, 2].min() == pytest.approx(-1.0 + 0.039 * 1.72, abs=0.06)
        assert truth.pose_label in STUDY_POSES + ("transition",)
    assert len(a.people[0].state(0.3)[0]) > 300  # scatterers facing the radar


def test_a_simulated_session_streams_live_and_round_trips_through_ingestion(graph, tmp_path, study_cfg_path):
    """fake DCA1000 streaming a simulated session -> UDP -> dca1000_ingest -> /radar/adc: every frame's
    complex cube equals the one `radarpose simulate` writes for the same seed, sample for sample."""
    import os
    import subprocess
    import sys

    from test_dca1000_ingest import FAKE_IP, HOST_IP, fake_command, free_port, ingest_command

    from radarpose_ros.offline.bags import read_messages
    from radarpose_ros.ros.conversions import array_from_radar_frame

    frames = 20
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")  # bit-identical sums in both processes
    bag = tmp_path / "session"
    simulate = subprocess.run([sys.executable, "-m", "radarpose_ros.cli", "simulate", "--out", str(bag),
                               "--duration", "2", "--seed", "21", "--no-progress"],
                              capture_output=True, text=True, env=env, timeout=120)
    assert simulate.returncode == 0, simulate.stderr
    data_port, config_port = free_port(HOST_IP), free_port(FAKE_IP)
    graph.start(ingest_command(data_port, config_port, "-p", "configure_dca:=false"))
    graph.wait_for_node()
    command = fake_command(data_port, config_port, frames, tmp_path / "ledger.json", "--autostart", "--source",
                           "simulate", "--scene-seed", "21", "--scene-duration", "2")
    fake = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    graph.processes.append(fake)
    assert graph.spin_until(lambda: fake.poll() is not None, 60.0), "fake DCA1000 did not finish"
    assert fake.returncode == 0, fake.stderr.read()
    graph.spin_until(lambda: graph.frames and graph.frames[-1].frame_number >= frames - 1, 5.0)

    config = parse_cfg_text(study_cfg_path.read_text(), log=lambda _: None)
    written = {msg.frame_number: np.asarray(msg.samples) for topic, _, msg in read_messages(bag, ("/radar/adc",))}
    assert len(graph.frames) >= frames - 2
    for msg in graph.frames:
        assert msg.complete and msg.lost_bytes == 0
        received = raw_to_cube(array_from_radar_frame(msg), config)
        np.testing.assert_array_equal(received, raw_to_cube(written[msg.frame_number], config),
                                      err_msg=f"frame {msg.frame_number}")
