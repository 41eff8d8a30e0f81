"""The C inner loops of PRONTO (_fmi_kernels.c, built by `make kernels` into harness/_lib/) and their
ctypes signatures."""
from __future__ import annotations

import ctypes

from harness.kernels import load_kernel

KERNEL = "pronto_fmi_kernels"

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
        ("get_second_dir_der", c_void_p),  # optional: exact second derivatives (None: finite differences)
        ("get_vector_dir_der", c_void_p),  # optional: exact parameter sensitivities (None: differences in p)
    ]


_SIGNATURES = {
    "pk_step_all": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, P], c_int),   # ..., U, U1 (NULL: held), Xn
    "pk_increment_all": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P], c_int),
    "pk_linearize": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, P], c_int),
    "pk_sensitivities": ([ctypes.POINTER(PkCtx), ctypes.POINTER(PkCtx), c_int, c_int, P, c_int, P, P, P, P, P],
                         c_int),
    "pk_sensitivities_exact": ([ctypes.POINTER(PkCtx), c_int, ctypes.POINTER(ctypes.c_uint), c_int, P, P, P, P, P],
                               c_int),
    "pk_output_sensitivities": ([ctypes.POINTER(PkCtx), c_int, ctypes.POINTER(ctypes.c_uint), c_int,
                                 ctypes.POINTER(ctypes.c_uint), c_int, P, P, P, P, P], c_int),
    "pk_weighted_hessians": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, c_double, c_int, P], c_int),
    "pk_stage_size": ([ctypes.POINTER(PkCtx)], c_int),
    "pk_linearize_stages": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, P, P], c_int),
    "pk_weighted_hessians_stages": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P], None),
    "pk_simulate": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P], c_int),   # ..., U, U1 (NULL: held), X
    "pk_project": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, P, P], c_int),
    "pk_project_constrained": ([ctypes.POINTER(PkCtx), c_int, P, P, P, P, P, P, c_int, P, P, P], c_int),
    "pk_lq_backward2": ([c_int, c_int, c_int, P, P, P, P, P, P, P, P, P, P, P, ctypes.POINTER(c_int)], c_int),
    "pk_lq_forward": ([c_int, c_int, c_int, P, P, P, P, P], None),
    "pk_costate": ([c_int, c_int, c_int, P, P, P, P, P, P], None),
}
_lib: ctypes.CDLL | None = None


def load() -> ctypes.CDLL:
    """The kernel library with its signatures set; KernelError if it is missing."""
    global _lib
    if _lib is None:
        lib = load_kernel(KERNEL)
        for name, (args, res) in _SIGNATURES.items():
            fn = getattr(lib, name)
            fn.argtypes, fn.restype = args, res
        _lib = lib
    return _lib


def ptr(a):
    """Pointer to a C-contiguous float64 array (the caller keeps it alive)."""
    return a.ctypes.data_as(P)
