# A controller file for `rigctl bench antiskid --controllers examples/antiskid-plugin/creep-band-tuned.yaml`.
name: creep-band-tuned
controller: example-creep-band
params:
  target_creepage: 0.005
  release_gain_bar_per_s: 30.0
