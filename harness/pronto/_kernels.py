"""Compiles and loads the C inner loops (_fmi_kernels.c) on first use.

The shared object is cached under build/pronto/ keyed by the source's hash;
`load()` returns None when no C compiler is available, and the callers then
use their numpy versions (same results, slower).
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

SOURCE = Path(__file__).with_name("_fmi_kernels.c")
_REPO_BUILD = Path(__file__).resolve().parents[2] / "build" / "pronto"
_lib: ctypes.CDLL | None = None
_tried = False

c_int, c_double, c_void_p = ctypes.c_int, ctypes.c_double, ctypes.c_void_p
P = ctypes.POINTER(ctypes.c_double)


class PkCtx(ctypes.Structure):
    _fields_ = [
        ("component", c_void_p),
        ("set_states", c_void_p),
        ("set_real", c_void_p),
        ("get_derivatives", c_void_p),
        ("get_dir_der", c_void_p),
        ("nx", c_int),
        ("nu", c_int),
        ("vr_u", ctypes.POINTER(ctypes.c_uint)),
        ("vr_der", ctypes.POINTER(ctypes.c_uint)),
        ("vr_known", ctypes.POINTER(ctypes.c_uint)),
        ("zlo", ctypes.POINTER(ctypes.c_double)),
        ("zhi", ctypes.POINTER(ctypes.c_double)),
    ]


def _compile(target: Path) -> None:
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if not cc:
        raise FileNotFoundError("no C compiler")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = target.with_suffix(f".{os.getpid()}.tmp")
    subprocess.run([cc, "-std=c11", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Wpedantic", "-Werror", str(SOURCE), "-o", str(tmp), "-lm"],
                   check=True, capture_output=True)
    os.replace(tmp, target)  # atomic: concurrent processes may compile at once


def load() -> ctypes.CDLL | None:
    global _lib, _tried
    if _tried:
        return _lib
    _tried = True
    if os.environ.get("PRONTO_NO_C"):
        return None
    digest = hashlib.sha256(SOURCE.read_bytes()).hexdigest()[:16]
    for base in (_REPO_BUILD, Path(tempfile.gettempdir()) / "pronto_kernels"):
        target = base / f"pronto_fmi_{digest}.so"
        try:
            if not target.is_file():
                _compile(target)
            lib = ctypes.CDLL(str(target))
            break
        except (OSError, subprocess.CalledProcessError, FileNotFoundError):
            continue
    else:
        return None
    ctx = ctypes.POINTER(PkCtx)
    for name, args in {
        "pk_step_all": [ctx, c_int, P, P, P, P],
        "pk_linearize": [ctx, c_int, P, P, P, P, P],
        "pk_weighted_hessians": [ctx, c_int, P, P, P, P, c_double, c_int, P],
        "pk_project": [ctx, c_int, P, P, P, P, P, P],
        "pk_project_constrained": [ctx, c_int, P, P, P, P, P, P, c_int, P, P, P],
        "pk_lq_backward": [c_int, c_int, c_int, P, P, P, P, P, P, P, P, P, P],
        "pk_lq_backward2": [c_int, c_int, c_int, P, P, P, P, P, P, P, P, P, P, P, ctypes.POINTER(c_int)],
    }.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, c_int
    for name, args in {
        "pk_lq_forward": [c_int, c_int, c_int, P, P, P, P, P],
        "pk_costate": [c_int, c_int, c_int, P, P, P, P, P, P],
    }.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, None
    _lib = lib
    return lib


def ptr(a):
    """Pointer to a C-contiguous float64 array (the caller keeps it alive)."""
    return a.ctypes.data_as(P)
