"""The C open-loop replay loop (harness/fmi/replay.c) run on an fmpy FMU2Slave.

The kernel is compiled by `make kernels` into harness/_lib/fmi_replay.so. It calls the FMU's own FMI 2.0
functions (their addresses taken from the shared library fmpy loaded) on the component fmpy
instantiated, so the instance's state, logger and lifecycle stay fmpy's; only the per-step loop moves to C.
A missing or unloadable kernel is an error (`KernelError`), never a silent switch to the Python loop.
"""
from __future__ import annotations

import ctypes
from typing import Sequence

import numpy as np

from harness.kernels import KernelError, kernel_path, load_kernel

KERNEL = "fmi_replay"

#: the FMI functions the kernel calls (fmi2SetRealInputDerivatives only when interpolating)
REQUIRED_FUNCTIONS = ("fmi2SetReal", "fmi2GetReal", "fmi2DoStep")
INTERPOLATION_FUNCTION = "fmi2SetRealInputDerivatives"
N_INPUTS = 3

# failure codes of fmi_replay.c
_FAILED = {1: "fmi2SetRealInputDerivatives", 2: "fmi2DoStep", 3: "fmi2SetReal", 4: "fmi2GetReal"}
_BAD_ARGUMENT = 5

_P_DOUBLE = ctypes.POINTER(ctypes.c_double)
_P_UINT = ctypes.POINTER(ctypes.c_uint)


class _FrFmu(ctypes.Structure):
    """fr_fmu of fmi_replay.c"""

    _fields_ = [
        ("component", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("set_real_input_derivatives", ctypes.c_void_p),
        ("vr_inputs", _P_UINT),
        ("vr_outputs", _P_UINT),
        ("n_outputs", ctypes.c_long),
    ]


_lib: ctypes.CDLL | None = None


def load_library() -> ctypes.CDLL:
    """The compiled kernel (loaded once); KernelError naming the fix when it is missing or broken."""
    global _lib
    if _lib is not None:
        return _lib
    lib = load_kernel(KERNEL)
    try:
        fn = lib.fr_replay
    except AttributeError:
        raise KernelError(f"{kernel_path(KERNEL)}: not the C replay kernel (no fr_replay); rebuild it with "
                          f"`make kernels`") from None
    fn.argtypes = [ctypes.POINTER(_FrFmu), ctypes.c_long, _P_DOUBLE, _P_DOUBLE, ctypes.c_int, ctypes.c_int,
                   _P_DOUBLE, ctypes.POINTER(ctypes.c_int)]
    fn.restype = ctypes.c_long
    _lib = lib
    return lib


def _address(dll, name: str) -> int | None:
    try:
        return ctypes.cast(getattr(dll, name), ctypes.c_void_p).value
    except AttributeError:
        return None


def unsupported_reason(slave: object, interpolate: bool) -> str | None:
    """Why the kernel cannot drive `slave` (None when it can): it needs an instantiated fmpy FMI 2.0
    Co-Simulation slave whose library exports the functions the loop calls."""
    from fmpy.fmi2 import FMU2Slave
    if not isinstance(slave, FMU2Slave):
        return f"not an FMI 2.0 Co-Simulation slave ({type(slave).__name__})"
    if getattr(slave, "component", None) is None:
        return "the FMU is not instantiated"
    if getattr(slave, "fmiCallLogger", None) is not None:
        return "fmpy logs the FMI calls of this instance (the C loop would bypass its call logger)"
    needed = REQUIRED_FUNCTIONS + ((INTERPOLATION_FUNCTION,) if interpolate else ())
    missing = [n for n in needed if _address(slave.dll, n) is None]
    if missing:
        return f"the FMU's library does not export {', '.join(missing)}"
    return None


class ReplayKernel:
    """The C replay loop bound to one instantiated FMU2Slave and its input/output value references."""

    def __init__(self, slave: object, input_vrs: Sequence[int], output_vrs: Sequence[int]) -> None:
        reason = unsupported_reason(slave, interpolate=False)
        if reason is not None:
            raise ValueError(f"the C replay kernel cannot drive this FMU: {reason}")
        if len(input_vrs) != N_INPUTS:
            raise ValueError(f"the replay kernel takes {N_INPUTS} inputs (delta, kappa_front, kappa_rear), "
                             f"got {len(input_vrs)} value references")
        if len(output_vrs) < 1:
            raise ValueError("the replay kernel needs at least one output value reference")
        self._fn = load_library().fr_replay
        dll = slave.dll
        self.n_outputs = len(output_vrs)
        self._vr_in = (ctypes.c_uint * N_INPUTS)(*map(int, input_vrs))
        self._vr_out = (ctypes.c_uint * self.n_outputs)(*map(int, output_vrs))
        self._set_der = _address(dll, INTERPOLATION_FUNCTION)
        self._ctx = _FrFmu(component=slave.component, set_real=_address(dll, "fmi2SetReal"),
                           get_real=_address(dll, "fmi2GetReal"), do_step=_address(dll, "fmi2DoStep"),
                           set_real_input_derivatives=self._set_der,
                           vr_inputs=self._vr_in, vr_outputs=self._vr_out, n_outputs=self.n_outputs)
        self._failed = ctypes.c_int(0)

    @property
    def can_interpolate(self) -> bool:
        return self._set_der is not None

    def run(self, time: np.ndarray, inputs: np.ndarray, out: np.ndarray, interpolate: bool,
            sample_first: bool = True) -> tuple[int, str | None]:
        """Replays inputs (n, 3) over the grid time (n,) into out (n, n_outputs), from the FMU's current
        state at time[0] (the inputs u[0] already set). Row 0 is sampled when sample_first.

        Returns (last, refused): the index of the last row sampled (n - 1 when the whole grid ran) and
        the FMI function that refused (None when none did); the FMU logged the reason.
        """
        if not (isinstance(time, np.ndarray) and time.dtype == np.float64 and time.ndim == 1
                and time.flags.c_contiguous):
            raise ValueError("time must be a C-contiguous 1-D float64 array")
        n = len(time)
        if n < 2 or not np.all(np.diff(time) > 0):
            raise ValueError("time must be a strictly increasing grid of at least two points")
        if not (isinstance(inputs, np.ndarray) and inputs.dtype == np.float64 and inputs.flags.c_contiguous):
            raise ValueError("inputs must be a C-contiguous float64 array")
        if inputs.shape != (n, N_INPUTS):
            raise ValueError(f"inputs must have shape ({n}, {N_INPUTS}), got {inputs.shape}")
        if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.flags.c_contiguous
                and out.flags.writeable):
            raise ValueError("out must be a writable C-contiguous float64 array")
        if out.shape != (n, self.n_outputs):
            raise ValueError(f"out must have shape ({n}, {self.n_outputs}), got {out.shape}")
        if interpolate and not self.can_interpolate:
            raise ValueError(f"the FMU's library does not export {INTERPOLATION_FUNCTION}: cannot interpolate")
        last = self._fn(ctypes.byref(self._ctx), n, time.ctypes.data_as(_P_DOUBLE),
                        inputs.ctypes.data_as(_P_DOUBLE), int(bool(interpolate)), int(bool(sample_first)),
                        out.ctypes.data_as(_P_DOUBLE), ctypes.byref(self._failed))
        code = self._failed.value
        if code == _BAD_ARGUMENT:  # the checks above exclude it; kept as a guard against a stale kernel
            raise KernelError(f"{kernel_path(KERNEL)}: the kernel rejected its arguments; rebuild it with `make kernels`")
        return int(last), _FAILED.get(code) if code else None
