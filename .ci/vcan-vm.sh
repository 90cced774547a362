#!/usr/bin/env bash
# .ci/vcan-vm.sh CMD [ARG...]: run CMD inside a User-Mode Linux guest (Debian's user-mode-linux, kernel 6.1)
# that has the kernel's real SocketCAN stack (can, can-raw, can-bcm, can-dev, vcan) and vcan interfaces up,
# for machines whose own kernel has no CAN support (`modprobe vcan` fails). .ci/vcan-suite.sh uses it.
#
# The host's / is the guest's / (hostfs, read-write, same paths): a virtual environment, the worktree and
# can-utils installed on the host all work inside. CMD runs as root in $PWD with this environment; its
# stdout/stderr come out here; the exit status is CMD's (124: the VM timed out, 125: the VM died first).
#   .ci/vcan-vm.sh --check      boot the guest and run `ip link show vcan0` (exit 0 = the path works here)
# Knobs (the names of ../shared/tools/run-in-vcan-vm.sh, which this is adapted from):
#   VCANVM_IFACES  "vcan0 vcan1"  interfaces created in the guest (vcan1: the scratch bus of the tests that
#                                 take an interface down or fill its queue, so vcan0 stays usable)
#   VCANVM_MTU     16             classic CAN only, as drivers/setup-vcan0.sh sets it (72 = CAN FD capable)
#   VCANVM_MEM     1024M          guest memory
#   VCANVM_TIMEOUT 1800           seconds before the VM is killed (exit 124)
#   VCANVM_KEEP=1                 keep the run directory (guest console log) and print where it is
# Inside the guest VCANVM_GUEST=1 is set (the tests relax wall-clock tolerances on it, see tests/vcan/).
# Needs apt packages user-mode-linux kmod gcc libc6-dev iproute2; installs the missing ones (as root).
#
# Guest facts (2-core hosts): boot ~3 s; ~20 us per system call and ~60 us per page fault; one CPU (UML 6.1
# has no SMP), so two 1 kHz processes share it. The LD_PRELOAD shim (.ci/uml-xsave-shim.c, compiled once per
# source version into the cache dir) lets UML 6.1 run on CPUs with AMX; see that file for why.
set -euo pipefail
HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
[ $# -gt 0 ] || { sed -n '2,8p' "$0" >&2; exit 2; }
CHECK=0
if [ "$1" = --check ]; then CHECK=1; set -- ip link show vcan0; fi
export PATH=$PATH:/usr/sbin:/sbin

need=()
for p in linux.uml:user-mode-linux insmod:kmod "gcc:gcc libc6-dev" ip:iproute2; do
    command -v "${p%%:*}" >/dev/null || need+=(${p#*:})
done
if [ ${#need[@]} -gt 0 ]; then
    [ "$(id -u)" = 0 ] || { echo "vcan-vm: missing ${need[*]} (apt packages; need root to install)" >&2; exit 125; }
    { apt-get install -y -q --no-install-recommends "${need[@]}" ||
        { apt-get update -q && apt-get install -y -q --no-install-recommends "${need[@]}"; }; } >&2 ||
        { echo "vcan-vm: could not install ${need[*]}" >&2; exit 125; }
fi
KVER=$(linux.uml --version)
MODS=/usr/lib/uml/modules/$KVER/kernel
[ -f "$MODS/drivers/net/can/vcan.ko" ] || { echo "vcan-vm: no vcan module in $MODS" >&2; exit 125; }

# The shim, compiled once per version of its source (the cache survives between CI runs on one machine).
CACHE=${RIGCTL_CACHE_DIR:-${XDG_CACHE_HOME:-${HOME:-/tmp}/.cache}/rigctl}
SRC=$HERE/uml-xsave-shim.c
SHIM=$CACHE/uml-xsave-shim-$(sha256sum "$SRC" | cut -c1-12).so
if [ ! -f "$SHIM" ]; then
    mkdir -p "$CACHE"
    gcc -O2 -shared -fPIC -o "$SHIM.$$" "$SRC" -ldl && mv "$SHIM.$$" "$SHIM" ||
        { rm -f "$SHIM.$$"; echo "vcan-vm: compiling $SRC failed" >&2; exit 125; }
fi

RUN=$(mktemp -d "${TMPDIR:-/tmp}/rigctl-vcanvm.XXXXXX")
cleanup() { if [ "${VCANVM_KEEP:-}" = 1 ]; then echo "vcan-vm: run dir kept: $RUN" >&2; else rm -rf "$RUN"; fi; }
trap cleanup EXIT
CMD=("$@")
declare -p CMD > "$RUN/cmd"
export -p > "$RUN/env"
IFACES=${VCANVM_IFACES:-vcan0 vcan1}
MTU=${VCANVM_MTU:-16}
# Guest PID 1. / is the host's /: nothing here but guest-side mounts, the CAN modules and the interfaces.
# sch_plug: a qdisc that holds frames, so a test can fill an interface's transmit queue (ENOBUFS); can-gw:
# the kernel's CAN gateway between interfaces. The kernel cannot autoload modules here (modprobe looks in
# /lib/modules of the host's kernel), so everything is loaded up front.
cat > "$RUN/init" <<EOF
#!/bin/bash
export PATH=/usr/sbin:/usr/bin:/sbin:/bin
mount -t proc proc /proc; mount -t sysfs sys /sys; mkdir -p /dev/pts /dev/shm
mount -t devpts devpts /dev/pts; mount -t tmpfs tmpfs /dev/shm; ip link set lo up; hostname $(uname -n)
for m in net/can/can net/can/can-raw net/can/can-bcm net/can/can-gw drivers/net/can/dev/can-dev \\
         drivers/net/can/vcan net/sched/sch_plug; do
    [ -f $MODS/\$m.ko ] && insmod $MODS/\$m.ko; done
# The guest can lose the host's CPU for a second on a loaded machine; socket receive buffers that hold a
# second of a loaded 1 Mbit/s bus (4-8 k frames) keep the readers (candump, canbusload, the tests, rigctl)
# from dropping frames across such a stall (the kernel's default, 208 KiB, holds a few hundred).
echo 8388608 > /proc/sys/net/core/rmem_max; echo 8388608 > /proc/sys/net/core/rmem_default
for i in $IFACES; do
    ip link add dev \$i type vcan && ip link set \$i mtu $MTU && ip link set \$i up; done
exec 5>/dev/ttyS0 6>/dev/ttyS1; stty raw -echo <&5; stty raw -echo <&6   # = the host's stdout, stderr
( source $RUN/env; source $RUN/cmd; export VCANVM_GUEST=1; cd $(printf %q "$PWD") &&
  { "\${CMD[@]}" </dev/null 2>&1 1>&7 7>&- 5>&- 6>&- | cat >&6; echo "\${PIPESTATUS[0]}" >$RUN/rc; } 7>&1 | cat >&5 )
sync; poweroff -f
EOF
chmod +x "$RUN/init"
if [ $CHECK = 1 ]; then exec 5>/dev/null; else exec 5>&1; fi   # fds 5, 6: the guest's serial lines
exec 6>&2
timeout -k 15 "${VCANVM_TIMEOUT:-1800}" nice -n "${VCANVM_NICE:-0}" env LD_PRELOAD="$SHIM" linux.uml umid="rigctl-vcanvm-$$" uml_dir="$RUN" \
    mem="${VCANVM_MEM:-1024M}" quiet root=/dev/root rootfstype=hostfs rootflags=/ rw init="$RUN/init" \
    con=null ssl=null con0=null,fd:4 ssl0=null,fd:5 ssl1=null,fd:6 \
    </dev/null 4>>"$RUN/console" >>"$RUN/console" 2>&1 &
vm=$!
trap 'kill $vm 2>/dev/null' INT TERM
vmrc=0
wait $vm || vmrc=$?
if [ -s "$RUN/rc" ]; then
    rc=$(cat "$RUN/rc")
    [ $CHECK = 0 ] || [ "$rc" = 0 ] || echo "vcan-vm: the guest booted but has no vcan0 (status $rc)" >&2
    exit "$rc"
fi
echo "vcan-vm: the VM ended (status $vmrc) before the command finished; its console:" >&2
tail -n 30 "$RUN/console" >&2
[ "$vmrc" = 124 ] && exit 124
exit 125
