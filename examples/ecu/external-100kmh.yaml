# 100 km/h, 12 t/axle, 8 bar demanded; anti-skid by the WSP ECU on the bus (examples/ecu/wsp_ecu.py).
name: external-ecu-100kmh-12t
v0_kmh: 100
axle_load_t: 12
brake:
  pressure_bar: 8.0
  ramp_s: 1.0
antiskid:
  enabled: true
  controller: external
