#!/usr/bin/env bash
# Bring up the rig's SocketCAN interface: classic CAN at 1 Mbit/s, automatic bus-off recovery.
# usage: sudo drivers/setup-can0.sh [IFACE=can0] [BITRATE=1000000] [RESTART_MS=100] [TXQUEUELEN=128]
# restart-ms: the controller restarts by itself this long after bus-off (rigctl still sees the bus-off
# and CAN_ERR_RESTARTED error frames and counts them). A longer tx queue delays ENOBUFS under load.
set -euo pipefail
IFACE="${1:-can0}"
BITRATE="${2:-1000000}"
RESTART_MS="${3:-100}"
TXQUEUELEN="${4:-128}"
ip link set "$IFACE" down 2>/dev/null || true
ip link set "$IFACE" type can bitrate "$BITRATE" restart-ms "$RESTART_MS" berr-reporting on
ip link set "$IFACE" txqueuelen "$TXQUEUELEN"
ip link set "$IFACE" up
ip -details -statistics link show "$IFACE"
