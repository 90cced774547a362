# Open-loop reference: 100 km/h, 12 t/axle, 4 bar (about 19 Nm, below the dry sliding threshold), no anti-skid.
# Compare with `rigctl model brake --v0-kmh 100 --axle-load-t 12 --torque-nm 18.65`. Schema: docs/manoeuvres.md.
name: dry-100kmh-12t-open-loop
v0_kmh: 100
axle_load_t: 12
brake:
  pressure_bar: 4.0
  ramp_s: 1.0
antiskid:
  enabled: false
