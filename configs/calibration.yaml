# Calibration of the rig's devices (written by `rigctl calibrate`; format in docs/can.md).
# Shipped default: the nominal amplifier scaling, no measured valve characteristic (ideal valve).
force_beam:
  offset_counts: 0.0          # ADC counts at zero force (amplifier zero)
  span_n_per_count: 0.001     # N per ADC count: 24-bit signed ADC covers ±8388 N
  rated_load_n: 2000.0        # beam rating; readings above it are flagged implausible
  date: null
  reference_load_n: null
valve:
  characteristic: []          # optional: [{setpoint_bar: 1.0, measured_bar: 0.97}, ...] strictly increasing
  date: null
