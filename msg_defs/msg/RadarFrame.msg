# One raw ADC frame of a TI AWR1843 as streamed by a DCA1000EVM (LVDS, 2 lanes,
# 16-bit complex), with everything needed to interpret the samples without the
# mmWave SDK .cfg it was captured with.
#
# header.stamp: arrival time of the frame's first UDP data packet (host clock).
# header.frame_id: the radar's frame, radar_link by default (REP 103: x along
#   boresight, y left, z up).

# I/Q order of the int16 words on the LVDS stream (see samples below).
uint8 IQ_ORDER_I_FIRST = 0   # mmWave Studio / adcbufCfg sampleSwap 0: I0 I1 Q0 Q1
uint8 IQ_ORDER_Q_FIRST = 1   # mmWave SDK demo / adcbufCfg sampleSwap 1: Q0 Q1 I0 I1

std_msgs/Header header

# Arrival time of the frame's last UDP data packet (host clock): the frame is
# whole from then on. last_packet_stamp - header.stamp is the frame's transfer
# time (the real card streams while the radar chirps, about the active frame
# time); end-to-end latency is measured from here.
builtin_interfaces/Time last_packet_stamp

# Frame index since the DCA1000 started recording, 0-based. Derived from the
# stream's byte count, so it stays correct across lost packets.
uint64 frame_number

# --- Chirp and sampling parameters (profileCfg / frameCfg of the .cfg) ---
uint16 samples_per_chirp      # complex ADC samples per chirp (numAdcSamples)
uint16 chirp_loops            # loops per frame (frameCfg numLoops)
uint8[] tx_order              # TX antenna (0 = TX1, 1 = TX2, 2 = TX3) of each chirp slot in one loop
uint8 rx_count                # enabled receivers (channelCfg), RX1..RXn in order
float64 sample_rate_hz        # ADC sample rate (digOutSampleRate), Hz
float64 slope_hz_per_s        # chirp slope (freqSlopeConst), Hz/s
float64 start_frequency_hz    # chirp start frequency, Hz
float64 idle_time_s           # idle time before each chirp, s
float64 adc_start_time_s      # ADC start time after the ramp starts, s
float64 ramp_end_time_s       # ramp end time, s
float64 frame_period_s        # frame periodicity, s
uint8 iq_order                # one of IQ_ORDER_*

# --- Samples ---
# Raw signed 16-bit ADC words exactly in LVDS order:
#   for each chirp loop l, for each chirp slot t (tx_order[t]), for each RX r,
#   for each pair of complex samples (2k, 2k+1): four int16 words,
#   I(2k) I(2k+1) Q(2k) Q(2k+1) for IQ_ORDER_I_FIRST, Q(2k) Q(2k+1) I(2k) I(2k+1)
#   for IQ_ORDER_Q_FIRST.
# Length: chirp_loops * len(tx_order) * rx_count * samples_per_chirp * 2.
# Virtual channel index of (t, r) is t * rx_count + r.
int16[] samples

# --- Loss accounting ---
uint32 lost_bytes             # bytes of this frame that never arrived; zero-filled in samples
bool complete                 # true when lost_bytes == 0
