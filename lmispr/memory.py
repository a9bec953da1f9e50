"""Memory limits of the process: physical memory, address-space headroom and the default budget.

The lowest layer for every "estimate before allocating" check (the LMI
solvers in :mod:`lmispr.certify.continuous.lmi`, the sparse factorizations
in :mod:`lmispr.sparse_factor`). It imports nothing from lmispr.
"""

from __future__ import annotations

__all__ = ["DEFAULT_MEMORY_FRACTION", "physical_memory", "address_space_headroom", "memory_budget"]

#: The default budget: this fraction of the physical memory.
DEFAULT_MEMORY_FRACTION = 0.25


def physical_memory() -> int | None:
    """The physical memory in bytes (``os.sysconf``), or None where it is not available.

    Examples
    --------
    >>> m = physical_memory()
    >>> m is None or m > 2 ** 20
    True
    """
    import os

    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return int(pages) * int(size) if pages > 0 and size > 0 else None


def address_space_headroom() -> float:
    """What an address-space limit (``RLIMIT_AS``) leaves to this process, in bytes (inf without a limit)."""
    try:
        import resource

        soft = resource.getrlimit(resource.RLIMIT_AS)[0]
    except (ImportError, OSError, ValueError, AttributeError):
        return float("inf")
    if soft == resource.RLIM_INFINITY or soft < 0:
        return float("inf")
    used = 0.0
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmSize:"):
                    used = float(line.split()[1]) * 1024.0
                    break
    except OSError:
        pass
    return max(float(soft) - used, 0.0)


def memory_budget(fraction: float = DEFAULT_MEMORY_FRACTION) -> float:
    """The memory a large computation may use: ``fraction`` of the physical memory, and at most half of the address space left.

    The second limit matters under ``ulimit -v`` / ``RLIMIT_AS``, where an
    allocation that does not fit aborts the solver's process (Clarabel is
    written in Rust and aborts on a failed allocation instead of raising).
    Without a known physical memory, 4 GiB.

    Examples
    --------
    >>> memory_budget(0.0)
    0.0
    >>> bool(memory_budget() > 0)
    True
    """
    phys = physical_memory()
    base = float(fraction) * (float(phys) if phys is not None else 4.0 * 2 ** 30)
    return float(min(base, 0.5 * address_space_headroom()))
