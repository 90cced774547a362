"""The simulated plant: the rig's CAN nodes in software, clocks, scenarios and fault injection."""
