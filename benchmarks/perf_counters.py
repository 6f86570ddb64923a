"""Hardware counters of this thread around a piece of code (Linux ``perf_event_open`` through ctypes).

Wall time on a shared 2-core machine moves with the other jobs; the number of user-space
instructions retired does not, and user-space cycles move with the frequency and the caches but
not with time spent descheduled. ``Counters`` reads both (and task-clock) around a block::

    with Counters() as c:
        work()
    c.values   # {"instructions": ..., "cycles": ..., "task_clock_ns": ...}

``Counters.available()`` is False where the kernel forbids it (``perf_event_paranoid`` > 2, a
container without the syscall); callers then report wall time only.
"""

from __future__ import annotations

import ctypes
import os
import platform
import struct

__all__ = ["Counters"]

_PERF_TYPE_HARDWARE, _PERF_TYPE_SOFTWARE = 0, 1
_HW_CPU_CYCLES, _HW_INSTRUCTIONS = 0, 1
_SW_TASK_CLOCK = 1
_SYSCALL = {"x86_64": 298, "aarch64": 241}.get(platform.machine())
_IOC_ENABLE, _IOC_DISABLE, _IOC_RESET = 0x2400, 0x2401, 0x2403


class _Attr(ctypes.Structure):
    _fields_ = [("type", ctypes.c_uint32), ("size", ctypes.c_uint32), ("config", ctypes.c_uint64),
                ("sample_period", ctypes.c_uint64), ("sample_type", ctypes.c_uint64),
                ("read_format", ctypes.c_uint64), ("flags", ctypes.c_uint64),
                ("wakeup_events", ctypes.c_uint32), ("bp_type", ctypes.c_uint32),
                ("config1", ctypes.c_uint64), ("config2", ctypes.c_uint64),
                ("branch_sample_type", ctypes.c_uint64), ("sample_regs_user", ctypes.c_uint64),
                ("sample_stack_user", ctypes.c_uint32), ("clockid", ctypes.c_int32),
                ("sample_regs_intr", ctypes.c_uint64), ("aux_watermark", ctypes.c_uint32),
                ("sample_max_stack", ctypes.c_uint16), ("reserved", ctypes.c_uint16)]


# flags bits: disabled (0), exclude_kernel (5), exclude_hv (6)
_FLAGS = (1 << 0) | (1 << 5) | (1 << 6)
_EVENTS = {"instructions": (_PERF_TYPE_HARDWARE, _HW_INSTRUCTIONS), "cycles": (_PERF_TYPE_HARDWARE, _HW_CPU_CYCLES),
           "task_clock_ns": (_PERF_TYPE_SOFTWARE, _SW_TASK_CLOCK)}


def _open(kind, config):
    libc = ctypes.CDLL(None, use_errno=True)
    attr = _Attr(type=kind, size=ctypes.sizeof(_Attr), config=config, flags=_FLAGS)
    fd = libc.syscall(_SYSCALL, ctypes.byref(attr), 0, -1, -1, 0)     # this thread, any CPU
    if fd < 0:
        raise OSError(ctypes.get_errno(), f"perf_event_open: {os.strerror(ctypes.get_errno())}")
    return fd


class Counters:
    """User-space instructions, cycles and task-clock of the calling thread inside a ``with`` block
    (accumulated over several blocks of the same object)."""

    def __init__(self):
        self.fds = {name: _open(*event) for name, event in _EVENTS.items()}
        self.values = dict.fromkeys(self.fds, 0)

    @staticmethod
    def available() -> bool:
        if _SYSCALL is None:
            return False
        try:
            Counters().close()
        except OSError:
            return False
        return True

    def __enter__(self):
        import fcntl
        for fd in self.fds.values():
            fcntl.ioctl(fd, _IOC_RESET, 0)
        for fd in self.fds.values():
            fcntl.ioctl(fd, _IOC_ENABLE, 0)
        return self

    def __exit__(self, *exc):
        import fcntl
        for fd in self.fds.values():
            fcntl.ioctl(fd, _IOC_DISABLE, 0)
        for name, fd in self.fds.items():
            self.values[name] += struct.unpack("q", os.read(fd, 8))[0]
        return False

    def close(self):
        for fd in self.fds.values():
            os.close(fd)
        self.fds = {}
