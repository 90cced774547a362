#!/usr/bin/env bash
# Create the virtual SocketCAN interface(s) the simulated plant and rigctl share across processes.
# usage: sudo drivers/setup-vcan0.sh [IFACE=vcan0]...
# Classic CAN only (MTU 16), as the rig's bus. The vcan tests then run here: .ci/vcan-suite.sh (which makes
# vcan0 and vcan1, the scratch bus of the tests that take an interface down) or python -m pytest -m vcan.
# Where the kernel has no vcan module (modprobe fails), .ci/vcan-vm.sh gives a User-Mode Linux guest that has.
set -euo pipefail
[ $# -gt 0 ] || set -- vcan0
modprobe vcan
for IFACE in "$@"; do
    if ! ip link show "$IFACE" >/dev/null 2>&1; then
        ip link add dev "$IFACE" type vcan
    fi
    ip link set "$IFACE" mtu 16   # classic CAN frames only
    ip link set "$IFACE" up
    ip -details link show "$IFACE"
done
