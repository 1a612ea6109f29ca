"""Keep numba's on-disk cache of a kernel from outliving an edit of what it inlines.

``@njit(cache=True)`` stamps its cache with the source file that defines the
function only: a kernel that inlines ``register_jitable`` code from other modules
(the body step, the muscles, the policy rules) would keep running the old compiled
code after those modules change, and tests that demand bit-identical numbers would
check the stale code. :func:`drop_stale_cache`, called where the kernel module is
imported, removes the kernel module's cache index when any of its dependencies is
newer, so numba compiles again. Only the default cache place (``__pycache__`` beside
the module) is looked at; a read-only or relocated cache is left alone.
"""

from __future__ import annotations

from pathlib import Path


def drop_stale_cache(kernel_file: str, *dependencies: str | None) -> None:
    """Remove ``kernel_file``'s numba index files (``__pycache__/<stem>.*.nbi``) that are
    older than its own source or any of ``dependencies`` (paths of the modules' files)."""
    kernel = Path(kernel_file)
    try:
        files = [kernel_file, *(p for p in dependencies if p is not None)]
        newest = max(Path(p).stat().st_mtime for p in files)
        for index in (kernel.parent / "__pycache__").glob(f"{kernel.stem}.*.nbi"):
            if index.stat().st_mtime < newest:
                index.unlink()
    except OSError:  # another process removed it first, or the folder is read-only
        pass
