# CFAR detections of one radar frame on the channel-summed range-Doppler map,
# with the complex per-virtual-channel values that MVDR angle estimation needs.
#
# header.stamp: stamp of the RadarFrame the detections come from.
# header.frame_id: radar_link (REP 103: x along boresight, y left, z up).
#
# All per-detection arrays have length N = number of detections.

std_msgs/Header header
uint64 frame_number           # frame_number of the source RadarFrame

# --- Virtual array layout (one entry per virtual channel, C entries) ---
# Position of each virtual channel in units of half a wavelength:
# azimuth index along +y (left), elevation index along +z (up).
int16[] channel_azimuth_index
int16[] channel_elevation_index
float64 wavelength_m          # wavelength at the chirp's centre frequency, m

# --- Detections ---
uint16[] range_bin            # range FFT bin
int16[] doppler_bin           # Doppler bin after fftshift, 0 = zero velocity
float32[] range_m             # range, m
float32[] velocity_m_s        # radial velocity, m/s, positive = moving away
float32[] snr_db              # cell power over the CFAR noise estimate, dB
float32[] power_db            # channel-summed cell power, dB (arbitrary reference)

# --- MVDR snapshots ---
# Complex value of each virtual channel at the detected cell over the last M
# frames (snapshot 0 = oldest, M-1 = this frame), row-major
# [detection][snapshot][channel]: element (n, m, c) is at (n * M + m) * C + c.
# Length N * M * C each.
uint16 snapshots              # M
uint16 channels               # C
float32[] snapshot_real
float32[] snapshot_imag
