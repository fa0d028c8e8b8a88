# dca1000_ingest parameters for a live AWR1843 + DCA1000EVM (the card's factory addresses).
# Every parameter has a description and a range: `ros2 param describe /dca1000_ingest <name>`.
dca1000_ingest:
  ros__parameters:
    radar_cfg: ""                  # empty: the package's config/awr1843_pose.cfg
    host_ip: 192.168.33.30         # this machine's address on the DCA1000 link
    dca_ip: 192.168.33.180         # the card; data from any other address is ignored
    data_port: 4098                # [1, 65535]
    config_port: 4096              # [1, 65535]
    configure_dca: true            # connect, check FPGA, configure raw 2-lane 16-bit, record start/stop
    uart_port: ""                  # e.g. /dev/ttyACM0 (AWR1843 CLI); '' = do not configure the radar
    uart_baud: 115200              # [1200, 3000000]
    incomplete_policy: publish     # publish | drop
    frame_id: radar_link
    iq_order: auto                 # auto (from adcbufCfg sampleSwap) | I_FIRST | Q_FIRST
    receive_buffer_bytes: 8388608  # [65536, 2^30]; raise net.core.rmem_max to match
    max_open_frames: 4             # [2, 64] frames assembled at once
    reorder_window_packets: 64     # [0, 100000]
    stale_timeout_s: 0.5           # [0.01, 60]
    gather_packets: true           # sleep while a frame arrives: ~3 wake-ups per frame, not 15
    dca_timeout_s: 1.0             # [0.01, 30]
    dca_connect_wait_s: 5.0        # [0, 600]
    packet_delay_us: 25.0          # [0, 500]
    max_jump_frames: 64            # [1, 1000000] a byte count further ahead waits for confirmation
    confirm_packets: 8             # [1, 1000] continuing packets that confirm a jump or restart
