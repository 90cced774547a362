"""Campaigns above the control loop: the anti-skid bench (fast harness and full stack), its oracle and plots."""
