"""Physics of the rig only: friction laws, creep force, caliper and valve, plant, integrators, similitude.

Pure numpy/scipy. Nothing here knows of CAN, files or clocks.
"""
