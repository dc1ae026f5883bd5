"""The ctypes layer: loads ``libmagcal`` and declares every C function.

Every function of ``include/magcal.h`` is declared here with its ``argtypes``
and ``restype`` (as wasmtime-py does), so ctypes converts and checks each
argument instead of guessing. Functions returning a ``MagcalStatus`` get an
``errcheck`` that raises :class:`MagcalError` with the library's message,
read right after the failing call, on the same thread (the message is
thread-local in the library).

Nothing here is public API: use the ``magcal`` package.
"""

import ctypes
import os
import sys
from ctypes import (
    POINTER,
    Structure,
    c_char,
    c_char_p,
    c_double,
    c_int32,
    c_size_t,
    c_uint8,
    c_uint32,
    c_uint64,
)
from pathlib import Path
from typing import Any, Optional

from ._status import Status

__all__ = ["lib", "LIBRARY_PATH", "MagcalConfig", "MagcalReport", "MagcalError"]


def _library_name() -> str:
    if sys.platform == "win32":
        return "magcal.dll"
    if sys.platform == "darwin":
        return "libmagcal.dylib"
    return "libmagcal.so"


def _library_path() -> Path:
    """The shared library shipped inside the package, or MAGCAL_LIBRARY."""
    override = os.environ.get("MAGCAL_LIBRARY")
    if override:
        return Path(override)
    return Path(__file__).resolve().parent / "_lib" / _library_name()


LIBRARY_PATH = _library_path()

if not LIBRARY_PATH.is_file():
    raise ImportError(
        f"magcal: the shared library {LIBRARY_PATH} is missing. Install the "
        "package with `pip install ./bindings/python` (its build runs "
        "cargo through setuptools-rust and ships the library inside the "
        "package), or point MAGCAL_LIBRARY at a libmagcal build. Importing "
        "from the source tree (bindings/python) does not work: it has no "
        "library."
    )

lib = ctypes.CDLL(str(LIBRARY_PATH))


# --- Types -------------------------------------------------------------------

MagcalStatus = c_int32


class MagcalCalibrator(Structure):
    """Opaque: only pointers to it are used."""


class MagcalConfig(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("hidden_neurons", c_uint32),
        ("seed", c_uint64),
        ("max_samples", c_uint32),
        ("restarts", c_uint32),
        ("max_iterations", c_uint32),
        ("weight_decay", c_double),
        ("max_gap_deg", c_double),
        ("robust", c_uint32),
        ("model", c_uint32),
        ("harmonic_order", c_uint32),
        ("retrain_every", c_uint64),
        ("warm_start", c_uint32),
        ("retrain_in_background", c_uint32),
        ("keep_per_sector", c_uint64),
        ("aux_inputs", c_uint64),
        ("reserved", c_uint64 * 12),
    ]


class MagcalReport(Structure):
    _fields_ = [
        ("struct_size", c_size_t),
        ("samples_used", c_uint32),
        ("samples_rejected", c_uint32),
        ("iterations", c_uint32),
        ("train_rms_deg", c_double),
        ("max_gap_deg", c_double),
        ("noise_deg", c_double),
        ("offset_deg", c_double),
        ("cv_rms_deg", c_double),
        ("uncalibrated_rms_deg", c_double),
        ("samples_dropped", c_uint32),
        ("model", c_uint32),
        ("field_variant", c_uint32),
        ("soft_iron", c_double * 9),
        ("hard_iron", c_double * 3),
        ("tilt_terms", c_double * 4),
        ("field_strength", c_double),
        ("field_residual", c_double),
        ("field_residual_deg", c_double),
        ("field_coverage", c_double),
        ("field_reference_free", c_uint32),
        ("reserved_pad", c_uint32),
        ("signature_changed", c_uint32),
        ("signature_change_sample", c_uint32),
        ("aux_inputs", c_uint32),
        ("aux_state", c_uint32 * 4),
        ("reserved_pad2", c_uint32),
        ("aux_heading_error_deg", c_double * 4),
        ("aux_per_unit", c_double * 12),
        ("aux_spread", c_double * 4),
        ("reserved", c_uint64 * 8),
    ]

    @classmethod
    def init(cls) -> "MagcalReport":
        """A report with ``struct_size`` set, as ``MAGCAL_REPORT_INIT`` gives."""
        report = cls()
        report.struct_size = ctypes.sizeof(cls)
        return report


CalPtr = POINTER(MagcalCalibrator)
c_double_p = POINTER(c_double)
c_size_t_p = POINTER(c_size_t)
c_uint32_p = POINTER(c_uint32)
c_uint8_p = POINTER(c_uint8)


# --- Errors ------------------------------------------------------------------


class MagcalError(Exception):
    """A magcal call failed.

    Args:
        status (int): the ``MagcalStatus``.
        message (str): the library's message (its status name if empty).

    Attributes:
        status (Status or int): the ``MagcalStatus``, a
            :class:`magcal.Status` member when the value is known.
        status_name (str): the library's name for it
            (``"MAGCAL_STATUS_INVALID_ARGUMENT"``).
        message (str): the library's message, also ``str(e)``.
    """

    def __init__(self, status: int, message: str = "") -> None:
        try:
            status = Status(status)
        except ValueError:
            status = int(status)
        self.status = status
        self.status_name = status_string(int(status))
        self.message = message or self.status_name
        super().__init__(self.message)

    def __reduce__(self) -> tuple[type, tuple[int, str]]:
        return (type(self), (int(self.status), self.message))

    def __repr__(self) -> str:
        return f"MagcalError({self.status_name}, {self.message!r})"


def status_string(status: int) -> str:
    text: bytes = lib.magcal_status_string(status)
    return text.decode("utf-8", "replace")


def last_error_message() -> str:
    text: bytes = lib.magcal_last_error_message()
    return text.decode("utf-8", "replace")


def _errcheck(status: int, func: object, args: object) -> int:
    # Runs right after the call, on the calling thread: nothing can
    # overwrite this thread's message in between.
    if status != 0:
        raise MagcalError(status, last_error_message())
    return status


# --- Declarations ------------------------------------------------------------

# name: (restype, argtypes). A restype of MagcalStatus gets _errcheck.
_SIGNATURES: "dict[str, tuple[object, list[object]]]" = {
    "magcal_config_default": (MagcalConfig, []),
    "magcal_new": (MagcalStatus, [POINTER(MagcalConfig), POINTER(CalPtr)]),
    "magcal_free": (None, [CalPtr]),
    "magcal_add_sample": (MagcalStatus, [CalPtr, c_double, c_double]),
    "magcal_add_samples": (
        MagcalStatus,
        [CalPtr, c_double_p, c_double_p, c_size_t],
    ),
    "magcal_add_mag_sample": (
        MagcalStatus,
        [CalPtr, c_double, c_double, c_double, c_double, c_double, c_double],
    ),
    "magcal_add_mag_sample_with_accuracy": (
        MagcalStatus,
        [CalPtr, c_double, c_double, c_double, c_double, c_double, c_double, c_double],
    ),
    "magcal_add_field_sample": (
        MagcalStatus,
        [CalPtr, c_double, c_double, c_double, c_double, c_double],
    ),
    "magcal_add_mag_samples": (
        MagcalStatus,
        [CalPtr] + [c_double_p] * 6 + [c_size_t],
    ),
    "magcal_add_field_samples": (
        MagcalStatus,
        [CalPtr] + [c_double_p] * 5 + [c_size_t],
    ),
    "magcal_add_mag_sample_aux": (
        MagcalStatus,
        [CalPtr] + [c_double] * 6 + [c_double_p, c_size_t],
    ),
    "magcal_add_field_sample_aux": (
        MagcalStatus,
        [CalPtr] + [c_double] * 5 + [c_double_p, c_size_t],
    ),
    "magcal_add_mag_samples_aux": (
        MagcalStatus,
        [CalPtr] + [c_double_p] * 7 + [c_size_t, c_size_t],
    ),
    "magcal_add_field_samples_aux": (
        MagcalStatus,
        [CalPtr] + [c_double_p] * 6 + [c_size_t, c_size_t],
    ),
    "magcal_correct_mag_aux": (
        MagcalStatus,
        [CalPtr] + [c_double] * 5 + [c_double_p, c_size_t, c_double_p],
    ),
    "magcal_correct_mag_with_accuracy_aux": (
        MagcalStatus,
        [CalPtr] + [c_double] * 5 + [c_double_p, c_size_t, c_double_p, c_double_p],
    ),
    "magcal_correct_mag_batch_aux": (
        MagcalStatus,
        [CalPtr] + [c_double_p] * 6 + [c_size_t, c_double_p, c_size_t],
    ),
    "magcal_sample_count": (c_size_t, [CalPtr]),
    "magcal_clear_samples": (MagcalStatus, [CalPtr]),
    "magcal_train": (MagcalStatus, [CalPtr, POINTER(MagcalReport)]),
    "magcal_get_report": (MagcalStatus, [CalPtr, POINTER(MagcalReport)]),
    "magcal_last_training": (
        MagcalStatus,
        [CalPtr, POINTER(MagcalStatus), POINTER(c_char_p), POINTER(c_uint64)],
    ),
    "magcal_correct": (MagcalStatus, [CalPtr, c_double, c_double_p]),
    "magcal_correct_batch": (
        MagcalStatus,
        [CalPtr, c_double_p, c_double_p, c_size_t],
    ),
    "magcal_correct_mag": (
        MagcalStatus,
        [CalPtr, c_double, c_double, c_double, c_double, c_double, c_double_p],
    ),
    "magcal_correct_mag_with_accuracy": (
        MagcalStatus,
        [CalPtr, c_double, c_double, c_double, c_double, c_double, c_double_p, c_double_p],
    ),
    "magcal_correct_with_accuracy": (
        MagcalStatus,
        [CalPtr, c_double, c_double_p, c_double_p],
    ),
    "magcal_correct_mag_batch": (
        MagcalStatus,
        [CalPtr, c_double_p, c_double_p, c_double_p, c_double_p, c_double_p, c_double_p, c_size_t],
    ),
    "magcal_save": (MagcalStatus, [CalPtr, c_char_p]),
    "magcal_load": (MagcalStatus, [c_char_p, POINTER(CalPtr)]),
    "magcal_save_to_buffer": (
        MagcalStatus,
        [CalPtr, POINTER(c_char), c_size_t, c_size_t_p],
    ),
    "magcal_export_c": (
        MagcalStatus,
        [CalPtr, c_char_p, POINTER(c_char), c_size_t, c_size_t_p],
    ),
    "magcal_load_from_buffer": (
        MagcalStatus,
        [c_char_p, c_size_t, POINTER(CalPtr)],
    ),
    "magcal_coverage": (MagcalStatus, [CalPtr, c_uint32_p, c_size_t]),
    "magcal_rejected": (MagcalStatus, [CalPtr, c_uint8_p, c_size_t, c_size_t_p]),
    "magcal_compass_heading": (
        MagcalStatus,
        [c_double, c_double, c_double, c_double, c_double, c_double_p],
    ),
    "magcal_version": (c_char_p, []),
    "magcal_last_error_message": (c_char_p, []),
    "magcal_status_string": (c_char_p, [MagcalStatus]),
}

#: Names of the functions declared on ``lib`` (for the tests).
DECLARED: "list[str]" = []


def _declare(name: str, restype: object, argtypes: "list[object]") -> None:
    func = getattr(lib, name)
    func.restype = restype
    func.argtypes = argtypes
    if restype is MagcalStatus:
        func.errcheck = _errcheck
    DECLARED.append(name)


def unchecked(name: str, argtypes: "Optional[list[object]]" = None) -> "Any":
    """A second function object for ``name``, declared alike (or with
    ``argtypes``: ``c_void_p`` for an array passed by its address) but
    without the errcheck: for a hot path that checks the status itself (an
    errcheck is a Python call after every C call). The caller must read
    :func:`last_error_message` right after a failure, on the same thread."""
    restype, declared = _SIGNATURES[name]
    if argtypes is None:
        argtypes = declared
    func: Any = lib[name]  # indexing makes a new function object, unlike getattr
    func.restype = restype
    func.argtypes = argtypes
    return func


for _name, (_restype, _argtypes) in _SIGNATURES.items():
    try:
        _declare(_name, _restype, _argtypes)
    except AttributeError:
        raise ImportError(
            f"magcal: {LIBRARY_PATH} has no function {_name}: "
            "the library is older than these bindings"
        ) from None
