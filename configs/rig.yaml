# The rig configuration. Every parameter's source is in docs/model.md (physics), docs/can.md (bus),
# docs/safety.md (loop and safety). Validated on load: a wrong value names the field and the rule.
plant: {}
can:
  interface: socketcan
  channel: can0
  bitrate: 1000000
loop:
  rate_hz: 1000.0
safety: {}
sim: {}
