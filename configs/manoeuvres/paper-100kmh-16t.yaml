# Paper case (Bosso, Gugliotta, Somà, section 3): 100 km/h, 16 t/axle full scale, 8 bar demand, 1 s ramp.
# Schema: docs/manoeuvres.md. The rig runs at the 1:5 similitude speed and mass.
name: paper-100kmh-16t
v0_kmh: 100
axle_load_t: 16
brake:
  pressure_bar: 8.0
  ramp_s: 1.0
antiskid:
  enabled: true
  controller: default
