# Paper case (Bosso, Gugliotta, Somà, section 3): 50 km/h, 22.5 t/axle full scale, 8 bar demand, 1 s ramp.
# Schema: docs/manoeuvres.md. The rig runs at the 1:5 similitude speed and mass.
name: paper-50kmh-22p5t
v0_kmh: 50
axle_load_t: 22.5
brake:
  pressure_bar: 8.0
  ramp_s: 1.0
antiskid:
  enabled: true
  controller: default
