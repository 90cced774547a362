#!/usr/bin/env bash
# .ci/vcan-suite.sh [PYTEST ARGS...]: every vcan-marked test on real SocketCAN, wherever that can be had.
#   1. vcan0 exists (and we are root, for the tests that reconfigure vcan1) or `modprobe vcan` works:
#      drivers/setup-vcan0.sh makes vcan0 and vcan1 here and the tests run on this kernel;
#   2. otherwise (this kernel has no CAN support): inside a User-Mode Linux guest (.ci/vcan-vm.sh);
#   3. neither: exit 0 with a SKIPPED line that says why each way failed.
# RIGCTL_VCAN_REQUIRED=1 makes a vcan test that skips a failure (tests/conftest.py): the run must end with
# zero skipped, zero failed. can-utils (candump, cansend, cangen, canbusload, canplayer) are installed if
# missing (root; Debian's can-utils). Exit status: pytest's (or 0 for the skip).
set -uo pipefail
cd "$(dirname "$0")/.."
export PATH=$PATH:/usr/sbin:/sbin
# a private --basetemp: pytest prunes all but the newest three /tmp/pytest-of-$USER/pytest-N, which other
# pytest runs on a shared machine would otherwise do under this one's feet
BASETEMP=$(mktemp -d "${TMPDIR:-/tmp}/rigctl-vcan-suite.XXXXXX")
trap 'rm -rf "$BASETEMP"' EXIT
PYTEST=(python -m pytest -m vcan -p no:cacheprovider -q -rfEsxX --basetemp "$BASETEMP/pytest" "$@")
export RIGCTL_VCAN_REQUIRED=1
t0=$(date +%s)

apt_install() {  # apt_install PKG...: install what is missing (quietly; a fresh CI machine has no lists)
    [ "$(id -u)" = 0 ] || return 1
    apt-get install -y -q --no-install-recommends "$@" >/dev/null 2>&1 ||
        { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q --no-install-recommends "$@" >/dev/null 2>&1; }
}
command -v candump >/dev/null || apt_install can-utils ||
    echo "vcan-suite: can-utils missing and not installable: the can-utils tests will fail" >&2

local_vcan() {  # the plain path: vcan in this kernel
    [ "$(id -u)" = 0 ] || { why_local="not root (creating vcan interfaces and the scratch-bus tests need it)"; return 1; }
    if [ ! -e /sys/class/net/vcan0 ]; then
        command -v modprobe >/dev/null || apt_install kmod >/dev/null 2>&1 || true
        out=$(modprobe vcan 2>&1) || { why_local="modprobe vcan: ${out:-failed}"; return 1; }
    fi
    command -v tc >/dev/null || apt_install iproute2 || true
    out=$(drivers/setup-vcan0.sh vcan0 vcan1 2>&1) || { why_local="drivers/setup-vcan0.sh: $out"; return 1; }
    modprobe sch_plug 2>/dev/null || true   # the full-transmit-queue test's qdisc
}

why_local="" why_vm=""
if local_vcan; then
    echo "vcan-suite: SocketCAN on this kernel ($(uname -r)): vcan0, vcan1"
    "${PYTEST[@]}"; rc=$?
elif out=$(.ci/vcan-vm.sh --check 2>&1); then
    echo "vcan-suite: no vcan here ($why_local); running in a User-Mode Linux guest (.ci/vcan-vm.sh)"
    .ci/vcan-vm.sh "${PYTEST[@]}"; rc=$?
    [ $rc -lt 124 ] || echo "vcan-suite: the guest failed (status $rc)" >&2
else
    why_vm=$(printf '%s' "$out" | tail -n 3 | tr '\n' ' ')
    echo "vcan-suite: SKIPPED every vcan test: no vcan on this kernel ($why_local) and no User-Mode Linux" \
        "guest (.ci/vcan-vm.sh --check: ${why_vm:-failed})"
    exit 0
fi
echo "vcan-suite: $(( $(date +%s) - t0 )) s, status $rc"
exit $rc
