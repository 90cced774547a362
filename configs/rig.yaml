# The rig configuration. Every parameter's source is in docs/model.md (physics), docs/can.md (bus),
# docs/safety.md (loop and safety). Validated on load: a wrong value names the field and the rule.
plant:                      # the physics (docs/model.md gives every value's source)
  geometry:
    wheel_radius_m: 0.092     # 1:5 of a 920 mm wheel
    roller_radius_m: 0.18     # eq. 1: 200 kg -> 6.48 kg m2
  inertia:
    wheelset_inertia_kgm2: 0.0314   # incl. both disks; from the 0.0955 m torque/force lever of Tables 4, 6
    roller_inertia_kgm2: 0.052      # both rollers + joint (fixed hardware)
    gearbox_inertia_kgm2: 0.00012   # on the fast (flywheel) shaft, x ratio^2 on the roller
    drive_inertia_kgm2: 0.012       # motor rotor + coupling, left roller
    gear_ratio: 10.0                # paper section 1
    flywheel_inertia_kgm2: null     # null = eq. 1 for the run's mass: M R^2 / ratio^2
  contact:
    young_modulus_pa: 2.1e11
    poisson_ratio: 0.3
    wheel_transverse_radius_m: null # conical wheel (paper section 2.1)
    roller_crown_radius_m: 18.0     # near-cylindrical roller head (fit to Table 4; see docs/model.md)
    saturation_exponent: 2.0        # eq. 5 as printed
    f11_override_n: null            # null = Hertz + Kalker C11
    gravity_mps2: 9.81
    creepage_speed_floor_mps: 0.01
  caliper:
    count: 2
    piston_area_m2: 8.04e-4         # 32 mm piston (Brembo P32G)
    pad_mu: 0.4                     # eq. 4
    braking_radius_m: 0.0725        # eq. 4
    chi_n_per_mps: 1.0e6            # eq. 4
    clearance_m: 1.0e-4             # eq. 2 x0
    pad_stiffness_n_per_m: 2.0e7    # eq. 2 K
    pad_damping_n_s_per_m: 4.0e4    # eq. 2 C
    piston_drag_n_s_per_m: 4.0e3
    return_stiffness_n_per_m: 0.0
  valve:
    time_constant_s: 0.05
    dead_time_s: 0.015
    min_regulated_bar: 1.0          # paper section 4: linear regulation 1-8 bar
    max_regulated_bar: 8.0
  counting:                         # how the paper's tables count a manoeuvre
    ramp_s: 1.0
    time_origin_before_ramp_s: 0.76     # fit to Table 3's non-sliding rows
    distance_origin_before_ramp_s: 1.20 # fit to Table 3's non-sliding rows
    stop_speed_mps: 1.0e-3
    slide_creepage: 0.05
can:
  interface: socketcan      # python-can interface: socketcan (can0 / vcan0), virtual, or any other
  channel: can0
  bitrate: 1000000          # classic CAN, 1 Mbit/s (drivers/setup-can0.sh sets it on the interface)
  kernel_filters: true      # receive only the IDs rigctl consumes, plus error frames
  error_frames: true
  dbc: null                 # null = the shipped drivers/rig.dbc; a relative path is relative to this file
  calibration: null         # null = calibration.yaml beside this file; relative = relative to this file
  encoder:                  # speed estimator, see docs/can.md
    min_window_s: 0.004
    min_counts: 32
    max_window_s: 0.1
    max_speed_radps: 2000.0
  valve_rate_limit_bar_per_s: null
loop:
  rate_hz: 1000.0
safety:
  host_profile: rt          # the rig PC (PREEMPT_RT): inputs stale after stale_factor cycle times, loop trips
                            # 5 ms late; a loaded non-RT machine: shared-host (docs/safety.md). A simulated
                            # plant on a wall clock always uses shared-host unless numbers are set here.
sim:                        # realism of the simulated plant (docs/sim.md); 0 / null switches one off
  seed: 0                   # same seed + same inputs -> byte-identical frames (lockstep)
  frame_s: 0.001            # model step; every DBC cycle time is a multiple of it
  encoder:
    interpolation_noise_counts: 0.3   # sin/cos interpolator position error, counts rms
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
    tracking_error_bar: 1.0 # FaultTracking after tracking_timeout_s this far from the healthy valve's response
    tracking_timeout_s: 0.5
    failsafe: vent          # on RIGCTL heartbeat/command loss: vent | hold
  drive:
    torque_limit_nm: 120.0  # on the roller shaft: sets the spin-up time
    speed_kp_nms: 40.0
    speed_ki_nm: 80.0
    torque_time_constant_s: 0.005
    ramp_mps2: 3.0
    inertia_feedforward: false # ramp acceleration x load inertia fed forward (docs/sim.md); a stop to 0 ends with torque off at standstill either way
  timing:
    jitter_s: 5.0e-05       # frame send jitter, realtime only
    heartbeat_timeout_s: 0.25 # nodes declare RIGCTL lost after this (loaded non-RT hosts stall threads for 100 ms)
