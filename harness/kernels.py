"""The harness's C kernels: inner loops that call an FMU's FMI functions from C.

Their sources live beside the Python modules that use them (e.g. harness/pronto/_fmi_kernels.c); the
Makefile (`make kernels`, part of `make test` and `make demo`) compiles each into harness/_lib/<name>.so,
which is shipped with the package. A kernel that is missing or does not load is an error naming the
file and the command that builds it, never a silent switch to a slower path.
"""
from __future__ import annotations

import ctypes
import os
from pathlib import Path

LIB_DIR = Path(__file__).resolve().parent / "_lib"


class KernelError(RuntimeError):
    """A C kernel of the harness is missing or cannot be loaded."""


def kernel_path(name: str) -> Path:
    base = os.environ.get("LTCAR_KERNEL_DIR")
    return (Path(base) if base else LIB_DIR) / f"{name}.so"


_loaded: dict[str, ctypes.CDLL] = {}


def load_kernel(name: str) -> ctypes.CDLL:
    """The shared library of kernel `name` (loaded once per process)."""
    if name in _loaded:
        return _loaded[name]
    path = kernel_path(name)
    if not path.is_file():
        raise KernelError(f"{path}: the C kernel {name!r} is missing: build it with `make kernels` "
                          f"(from the repository root)")
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        raise KernelError(f"{path}: the C kernel {name!r} does not load ({exc}): rebuild it with "
                          f"`make kernels`") from None
    _loaded[name] = lib
    return lib
