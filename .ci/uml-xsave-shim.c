/* LD_PRELOAD shim for User-Mode Linux 6.1 on hosts whose CPUs have AMX (compiled once by .ci/vcan-vm.sh).
 *
 * Why: UML 6.1 keeps a 2696-byte XSAVE area for its guest processes and hands PTRACE_SETREGSET
 * (NT_X86_XSTATE) that size; on a host with AMX the kernel's XSAVE area is 11008 bytes and it refuses the
 * shorter one with EFAULT ("ptrace set fp regs failed, errno = 14", then a panic at init). This wrapper reads
 * the full area, lays UML's part on top, keeps the host's state for the components outside UML's part (AMX
 * tiles that guest processes never use) and writes the full area. Every other request goes straight to the
 * system call. On hosts where the sizes agree it changes nothing.
 */
#define _GNU_SOURCE
#include <cpuid.h>
#include <dlfcn.h>
#include <elf.h>
#include <stdarg.h>
#include <stdint.h>
#include <string.h>
#include <sys/ptrace.h>
#include <sys/syscall.h>
#include <sys/uio.h>
#include <unistd.h>

static unsigned char big[65536] __attribute__((aligned(64)));

long ptrace(enum __ptrace_request req, ...)
{
	va_list ap;
	va_start(ap, req);
	int pid = va_arg(ap, int);
	void *addr = va_arg(ap, void *), *data = va_arg(ap, void *);
	va_end(ap);
	struct iovec *iov = data, full = {big, sizeof(big)};
	if (req == PTRACE_SETREGSET && (uintptr_t)addr == NT_X86_XSTATE && iov && iov->iov_len >= 576 &&
	    syscall(SYS_ptrace, PTRACE_GETREGSET, pid, NT_X86_XSTATE, &full) == 0 && iov->iov_len < full.iov_len) {
		static size_t len;
		static uint64_t tail;
		uint64_t cur, bv;
		unsigned a, b, x, y, i;
		if (len != iov->iov_len) /* components outside UML's part; CPUID traps to the hypervisor: once */
			for (tail = 0, len = iov->iov_len, i = 2; i < 64; i++) {
				__cpuid_count(0xd, i, a, b, x, y);
				if (a && (uint64_t)b + a > len)
					tail |= 1ULL << i;
			}
		memcpy(&cur, big + 512, 8); /* XSTATE_BV of the host's area */
		memcpy(big, iov->iov_base, len);
		memcpy(&bv, big + 512, 8);
		bv = (bv & ~tail) | (cur & tail);
		memcpy(big + 512, &bv, 8);
		return syscall(SYS_ptrace, PTRACE_SETREGSET, pid, NT_X86_XSTATE, &full);
	}
	if (req >= PTRACE_PEEKTEXT && req <= PTRACE_PEEKUSER) /* glibc returns the word for these */
		return ((long (*)(int, ...))dlsym(RTLD_NEXT, "ptrace"))(req, pid, addr, data);
	return syscall(SYS_ptrace, req, pid, addr, data);
}
