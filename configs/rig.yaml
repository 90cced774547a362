# The rig configuration. Every parameter's source is in docs/model.md (physics), docs/can.md (bus),
# docs/safety.md (loop and safety). Validated on load: a wrong value names the field and the rule.
plant: {}
can:
  interface: socketcan      # python-can interface: socketcan (can0 / vcan0), virtual, or any other
  channel: can0
  bitrate: 1000000          # classic CAN, 1 Mbit/s (drivers/setup-can0.sh sets it on the interface)
  kernel_filters: true      # receive only the IDs rigctl consumes, plus error frames
  error_frames: true
  dbc: null                 # null = drivers/rig.dbc
  calibration: null         # null = configs/calibration.yaml
  encoder:                  # speed estimator, see docs/can.md
    min_window_s: 0.004
    min_counts: 32
    max_window_s: 0.1
    max_speed_radps: 2000.0
  valve_rate_limit_bar_per_s: null
loop:
  rate_hz: 1000.0
safety: {}
sim:                        # realism of the simulated plant (docs/sim.md); 0 / null switches one off
  seed: 0                   # same seed + same inputs -> byte-identical frames (lockstep)
  frame_s: 0.001            # model step; every DBC cycle time is a multiple of it
  encoder:
    interpolation_noise_counts: 0.3   # sin/cos interpolator position error, counts rms (65536 counts/rev)
    clock_offset: true      # each node's us clock starts at its own phase
  force_beam:
    noise_n: 2.0            # amplifier noise, N rms
    offset_n: 4.0           # amplifier zero offset, N (the tare at zero pressure removes it)
    span_error: 0.0         # relative span error against configs/calibration.yaml
    bandwidth_hz: 200.0     # amplifier low-pass
  valve:
    time_constant_s: null   # null = plant.valve values
    dead_time_s: null
    pressure_noise_bar: 0.01
    tracking_error_bar: 1.0 # FaultTracking after tracking_timeout_s further than this from the set-point
    tracking_timeout_s: 0.5
    failsafe: vent          # on RIGCTL heartbeat/command loss: vent | hold
  drive:
    torque_limit_nm: 120.0  # on the roller shaft: sets the spin-up time
    speed_kp_nms: 40.0
    speed_ki_nm: 80.0
    torque_time_constant_s: 0.005
    ramp_mps2: 3.0
  timing:
    jitter_s: 5.0e-05       # frame send jitter, realtime only
    heartbeat_timeout_s: 0.1  # nodes declare RIGCTL lost after this
