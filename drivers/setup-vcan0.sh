#!/usr/bin/env bash
# Create the virtual SocketCAN interface the simulated plant and rigctl share across processes.
# usage: sudo drivers/setup-vcan0.sh [IFACE=vcan0]
# The driver test suite (tests/drivers) then also runs on it: python -m pytest -m vcan tests/drivers
set -euo pipefail
IFACE="${1:-vcan0}"
modprobe vcan
if ! ip link show "$IFACE" >/dev/null 2>&1; then
    ip link add dev "$IFACE" type vcan
fi
ip link set "$IFACE" mtu 16   # classic CAN frames only
ip link set "$IFACE" up
ip -details link show "$IFACE"
