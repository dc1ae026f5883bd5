"""magcal_nn: magnetic compass calibration with a small robust neural network.

Python bindings (ctypes) to the magcal C ABI (``include/magcal.h``), the
``magcal-nn`` distribution. The shared library ships inside this package.

    >>> import magcal_nn as magcal
    >>> cal = magcal.Calibrator(seed=7)
    >>> cal.add_samples(compass_deg, reference_deg)     # while GPS/INS is there
    >>> report = cal.train()
    >>> cal.correct(123.4)                               # afterwards, alone
    >>> cal.save("compass.json")

Headings are degrees clockwise from north; results are in [0, 360). Every
failure the library reports raises :class:`MagcalError`. Wrong Python types
raise ``TypeError`` and arrays of mismatched lengths ``ValueError``, as usual.

A :class:`Calibrator` may be shared between threads: every call may run
beside any other, as the C API allows. In particular ``train`` runs beside
``correct`` and the other reading calls, which keep using the model in use
until the new one is published, whole, when ``train`` ends (ctypes
releases the GIL during each library call, and the binding holds no lock
against them); samples added during a training go to the window for the
next one, and a second ``train`` meanwhile waits for the first. With
``retrain_in_background=True`` the library refits on a thread of its own.
``close`` waits for the calls in flight, then frees the calibrator.
"""

from __future__ import annotations

# Imported under private names: dir(magcal_nn) shows the API, not these.
import numbers as _numbers
import os as _os
import threading as _threading
import time as _time
from array import array as _array
from ctypes import byref as _byref
from ctypes import c_char_p as _c_char_p
from ctypes import c_double as _c_double
from ctypes import c_size_t as _c_size_t
from ctypes import c_uint8 as _c_uint8
from ctypes import c_uint32 as _c_uint32
from ctypes import c_uint64 as _c_uint64
from ctypes import c_void_p as _c_void_p
from ctypes import create_string_buffer as _create_string_buffer
from dataclasses import dataclass as _dataclass
from dataclasses import fields as _fields
from typing import TYPE_CHECKING as _TYPE_CHECKING
from typing import Any as _Any
from typing import Callable as _Callable
from typing import Iterable as _Iterable
from typing import Optional as _Optional
from typing import Union as _Union
from typing import overload as _overload

from . import _ffi
from ._ffi import MagcalError
from ._status import COVERAGE_BINS, Model, Status

if _TYPE_CHECKING:
    import os

    import numpy
    import numpy.typing

    #: A float64 array, what ``correct`` returns for an array.
    _FloatArray = numpy.typing.NDArray[numpy.float64]
    #: Headings in: a numpy array or any iterable of numbers.
    _Headings = _Union[_Iterable[float], numpy.typing.NDArray[_Any]]
    #: A file path, as ``open`` takes it.
    _Path = _Union[str, bytes, os.PathLike[str], os.PathLike[bytes]]

# The future import stays in force for this module; its name need not show.
del annotations

_np: _Any
try:  # numpy is optional: scalars, lists and array('d') work without it.
    import numpy as _np
except ImportError:  # pragma: no cover - exercised by monkeypatching in tests
    _np = None

_lib = _ffi.lib
# magcal_correct without the errcheck (correct() checks the status itself),
# and magcal_correct_batch taking the arrays' addresses as ints.
_correct = _ffi.unchecked("magcal_correct")
_correct_batch = _ffi.unchecked(
    "magcal_correct_batch", [_ffi.CalPtr, _c_void_p, _c_void_p, _c_size_t]
)

# Shown as magcal.MagcalError etc. in tracebacks and reprs.
MagcalError.__module__ = Status.__module__ = Model.__module__ = __name__

__version__: str = _lib.magcal_version().decode("ascii")

__all__ = [
    "Calibrator",
    "Report",
    "MagcalError",
    "Status",
    "Model",
    "compass_heading",
    "COVERAGE_BINS",
    "__version__",
]

# Module-level constants, named as in the C header without the MAGCAL_ prefix.
STATUS_OK = Status.OK
STATUS_NULL_POINTER = Status.NULL_POINTER
STATUS_INVALID_ARGUMENT = Status.INVALID_ARGUMENT
STATUS_NOT_TRAINED = Status.NOT_TRAINED
STATUS_INSUFFICIENT_DATA = Status.INSUFFICIENT_DATA
STATUS_TRAINING_FAILED = Status.TRAINING_FAILED
STATUS_IO = Status.IO
STATUS_FORMAT = Status.FORMAT
STATUS_BUFFER_TOO_SMALL = Status.BUFFER_TOO_SMALL
STATUS_PANIC = Status.PANIC
MODEL_NETWORK = Model.NETWORK
MODEL_HARMONIC = Model.HARMONIC
MODEL_PAPER_NETWORK = Model.PAPER_NETWORK
MODEL_FIELD = Model.FIELD
MODEL_HARD_SOFT_IRON = Model.HARD_SOFT_IRON
MODEL_AUTO = Model.AUTO
__all__ += ["STATUS_" + m.name for m in Status] + ["MODEL_" + m.name for m in Model]

_MODEL_NAMES = {m.name.lower(): m for m in Model}


# --- Results -----------------------------------------------------------------


@_dataclass(frozen=True)
class Report:
    """Summary of a successful training (the C ``MagcalReport``).

    Attributes:
        samples_used (int): Samples in the window that training saw.
        samples_rejected (int): Samples given zero weight as disturbances.
        iterations (int): Levenberg-Marquardt iterations over all restarts and
            rounds.
        train_rms_deg (float): RMS residual over the samples kept, degrees.
        max_gap_deg (float): Largest gap between reference headings, degrees.
        noise_deg (float): Robust estimate of the heading noise, degrees.
        offset_deg (float): Constant part of the correction (declination plus
            mounting offset), degrees in [-180, 180).
        cv_rms_deg (float): Out-of-sample RMS error estimate (cross-validation),
            degrees.
        uncalibrated_rms_deg (float): RMS of (reference - compass) over the
            samples kept: the compass with no calibration, to set ``cv_rms_deg``
            against.
        samples_dropped (int): Samples the full window dropped since the
            previous successful training.
        model (Model): The model kind trained.
        field_variant (int): Field models: the form fitted (``MAGCAL_FIELD_*``:
            0 none, 1 levelled, 2 levelled with tilt terms, 3 the body-frame
            field in 3-D).
        soft_iron (tuple[float, ...]): Field models: soft iron, 3x3 row-major:
            ``S`` (determinant 1) of the 3-D form, or ``P`` of the levelled
            forms in the top-left 2x2.
        hard_iron (tuple[float, ...]): Field models: hard iron: ``b`` (3-D), or
            the levelled ``q`` and 0.
        tilt_terms (tuple[float, ...]): Field models with tilt terms: ``K`` (2x2
            row-major, columns pitch, roll).
        field_strength (float): Field models: the horizontal field strength the
            fit implies.
        field_residual (float): Field models: RMS distance of the kept samples'
            field from the model.
        field_residual_deg (float): Field models: the heading error that
            residual amounts to, degrees.
        field_coverage (float): Field models: how much of the circle (levelled
            forms) or sphere (3-D) the kept samples cover, 0 to 1.
        field_reference_free (int): Field models: 1 when fitted without
            reference headings (:meth:`Calibrator.add_field_sample`): magnetic
            heading plus the offset that referenced samples, if any, fixed.
        signature_changed (int): 1 when training found the magnetic signature
            changed and fitted the newest regime alone, from sample
            ``signature_change_sample`` on.
        signature_change_sample (int): The index (oldest first) of the newest
            regime's first sample.
        aux_inputs (int): Auxiliary inputs of a field model (``aux_inputs=``);
            0 without.
        aux_state (tuple[int, ...]): Per input (4 slots): ``MAGCAL_AUX_*``: 1
            fitted, 2 kept from an earlier training (the stationary
            procedure), 3 constant (never varied: not fitted), 4 not
            separable from the heading, 5 needs a reference; 0 for slots
            beyond ``aux_inputs``.
        aux_heading_error_deg (tuple[float, ...]): Per input: the heading
            error its compensation removes, degrees RMS.
        aux_per_unit (tuple[float, ...]): Per input: its field per unit,
            ``[x, y, z]`` (row-major, 4 x 3).
        aux_spread (tuple[float, ...]): Per input: its standard deviation over
            the window's field samples.
    """

    samples_used: int
    samples_rejected: int
    iterations: int
    train_rms_deg: float
    max_gap_deg: float
    noise_deg: float
    offset_deg: float
    cv_rms_deg: float
    uncalibrated_rms_deg: float
    samples_dropped: int
    model: Model
    field_variant: int
    soft_iron: tuple[float, ...]
    hard_iron: tuple[float, ...]
    tilt_terms: tuple[float, ...]
    field_strength: float
    field_residual: float
    field_residual_deg: float
    field_coverage: float
    field_reference_free: int
    signature_changed: int
    signature_change_sample: int
    #: Auxiliary inputs of a field model (``aux_inputs=``); 0 without.
    aux_inputs: int
    #: Per input (4 slots): ``MAGCAL_AUX_*``: 1 fitted, 2 kept from an
    #: earlier training (the stationary procedure), 3 constant (never
    #: varied: not fitted), 4 not separable from the heading, 5 needs a
    #: reference; 0 for slots beyond ``aux_inputs``.
    aux_state: tuple[int, ...]
    #: Per input: the heading error its compensation removes, degrees RMS.
    aux_heading_error_deg: tuple[float, ...]
    #: Per input: its field per unit, ``[x, y, z]`` (row-major, 4 x 3).
    aux_per_unit: tuple[float, ...]
    #: Per input: its standard deviation over the window's field samples.
    aux_spread: tuple[float, ...]

    @classmethod
    def _from_c(cls, report: _Any) -> Report:
        def value(name: str) -> _Any:
            v = getattr(report, name)
            if name == "model":
                return Model(v)
            return tuple(v) if hasattr(v, "_length_") else v

        return cls(**{f.name: value(f.name) for f in _fields(cls)})


# --- Argument conversion -----------------------------------------------------


def _real(value: _Any, name: str) -> float:
    """A float from any real number (numpy scalars included), never a str."""
    if isinstance(value, (str, bytes, bytearray)):
        raise TypeError(f"{name} must be a number, not {type(value).__name__}")
    try:
        return float(value)
    except TypeError:
        raise TypeError(
            f"{name} must be a number, not {type(value).__name__}"
        ) from None


def _invalid(message: str) -> MagcalError:
    return MagcalError(Status.INVALID_ARGUMENT, message)


def _uint(value: _Any, name: str, bits: int = 32) -> int:
    if isinstance(value, bool) or not isinstance(value, _numbers.Integral):
        raise TypeError(f"{name} must be an int, not {type(value).__name__}")
    number = int(value)
    if not 0 <= number < (1 << bits):
        # ctypes would silently wrap it into range.
        raise _invalid(f"{name} = {number} does not fit in a uint{bits}_t")
    return number


def _float_field(value: _Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, _numbers.Real):
        raise TypeError(f"{name} must be a number, not {type(value).__name__}")
    return float(value)


def _model(value: _Any) -> int:
    if isinstance(value, str):
        try:
            return int(_MODEL_NAMES[value.lower()])
        except KeyError:
            names = ", ".join(repr(n) for n in _MODEL_NAMES)
            raise _invalid(f"unknown model {value!r} (expected {names})") from None
    return _uint(value, "model")


def _flag(value: _Any, name: str) -> int:
    if isinstance(value, bool):
        return int(value)
    return _uint(value, name)


def _path_bytes(path: _Path) -> bytes:
    raw = _os.fsencode(path)  # str, bytes or os.PathLike
    if b"\0" in raw:
        raise _invalid("path contains a NUL byte")
    return raw


def _is_sized(values: _Any) -> bool:
    return hasattr(values, "__len__") or (
        _np is not None and isinstance(values, _np.ndarray)
    )


def _doubles(values: _Any, name: str) -> tuple[_Any, _Any, int]:
    """``values`` as 1-D contiguous float64 memory: (owner, pointer, n).

    ``owner`` keeps the memory alive while the pointer is in use. With numpy
    this is one conversion in C; without it, ``array('d', ...)``.
    """
    if not _is_sized(values):
        values = list(values)  # a generator or other iterable
    if _np is not None:
        arr = _np.asarray(values, dtype=_np.float64)
        if arr.ndim != 1:
            raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
        arr = _np.ascontiguousarray(arr)
        if arr.size == 0:
            return arr, None, 0
        return arr, arr.ctypes.data_as(_ffi.c_double_p), arr.size
    if isinstance(values, (str, bytes, bytearray)):
        raise TypeError(f"{name} must be a sequence of numbers, not {type(values).__name__}")
    buf = values if isinstance(values, _array) and values.typecode == "d" else _array("d", values)
    n = len(buf)
    if n == 0:
        return buf, None, 0
    carr = (_c_double * n).from_buffer(buf)  # no copy; keeps buf alive
    return carr, carr, n


def _aux_rows(aux: _Any, rows: int) -> tuple[_Any, _Any, int]:
    """``aux`` as row-major float64 memory of ``rows`` rows: (owner,
    pointer, values per row). A 2-D array (or a sequence of sequences) of
    ``rows`` rows; a 1-D one of ``rows`` values is one input per row."""
    if _np is not None:
        arr = _np.asarray(aux, dtype=_np.float64)
        if arr.ndim == 1 and arr.size == rows:
            arr = arr.reshape(rows, 1)
        if arr.ndim != 2 or arr.shape[0] != rows:
            raise ValueError(
                f"aux must be an array of {rows} rows (n x n_aux), got shape {arr.shape}"
            )
        width = arr.shape[1]
        owner, ptr, _ = _doubles(arr.reshape(-1), "aux")
        return owner, ptr, width
    table = [list(r) if _is_sized(r) else [r] for r in aux]
    if len(table) != rows:
        raise ValueError(f"aux must have {rows} rows (n x n_aux), got {len(table)}")
    width = len(table[0]) if table else 0
    if any(len(r) != width for r in table):
        raise ValueError("aux rows differ in length")
    owner, ptr, _ = _doubles([v for r in table for v in r], "aux")
    return owner, ptr, width


# --- Thread safety -----------------------------------------------------------


class _Access:
    """``with _Access(cal) as handle``: the live handle, counted in flight.

    The library synchronises the calls on one handle itself; what the
    binding must prevent is ``close`` freeing the handle while a call uses
    it. A call appends to the calibrator's ``_calls`` list before it reads
    ``_ptr`` and pops after the library returns; ``close`` clears ``_ptr``
    first and then waits for ``_calls`` to empty. List appends, pops and
    length reads are atomic (under the GIL, and with the per-object locks of
    free-threaded builds), so a call either is counted before ``close``
    looks, or reads ``_ptr`` after it was cleared. No call waits for
    another: a training holds nothing that corrections wait for.
    """

    __slots__ = ("_cal",)

    def __init__(self, cal: Calibrator) -> None:
        self._cal = cal

    def __enter__(self) -> _Any:
        cal = self._cal
        cal._calls.append(None)
        handle = cal._ptr
        if not handle:
            cal._calls.pop()
            raise MagcalError(Status.NULL_POINTER, "the calibrator is closed")
        return handle

    def __exit__(self, *exc: object) -> None:
        self._cal._calls.pop()


# --- The calibrator ----------------------------------------------------------


class Calibrator:
    """Collects samples (compass or magnetometer readings with a reference
    heading), trains, corrects.

    Every argument is an optional keyword; one left out keeps the library's
    default (``magcal_config_default()``). Values out of range raise
    :class:`MagcalError` (``INVALID_ARGUMENT``).

    Args:
        hidden_neurons (int): the network's hidden neurons, 1 to 64
            (default 12).
        seed (int): the training's random seed (64 bits).
        max_samples (int): the sample window (default 10000).
        restarts (int): the network's seeded restarts.
        max_iterations (int): Levenberg-Marquardt iterations per fit.
        weight_decay (float): the network's weight decay.
        max_gap_deg (float): the largest gap between reference headings a
            training accepts, degrees.
        robust (bool): whether disturbed samples are found and rejected.
        model (str, int or Model): ``"auto"`` (the default: field samples
            train the field model), ``"network"``, ``"harmonic"``,
            ``"paper_network"``, ``"field"``, ``"hard_soft_iron"``, a
            :class:`Model` or its int.
        harmonic_order (int): the harmonic model's order.
        retrain_every (int): 0 (the default: off) or N: every N-th sample
            added trains the calibrator, and a refusal keeps the previous
            model (see :attr:`last_training_error`).
        warm_start (bool): each training's network starts from the model in
            use (default off).
        retrain_in_background (bool): those trainings run on a thread the
            library owns, and the adds return at once (default off).
        keep_per_sector (int): 0 (the default: off) or N: up to N of the
            field samples the window lets go are kept in each 10-degree
            sector of heading, so that an old turn still anchors a field fit.
        aux_inputs (int): 0 to 4 (default 0): each field sample carries that
            many auxiliary inputs (a battery current, a throttle), added
            with :meth:`add_mag_sample_aux` and given again to
            :meth:`correct_mag_aux` (docs/currents.md).

    Release the library's memory with :meth:`close` or a ``with`` block
    (garbage collection does it too).
    """

    def __init__(
        self,
        *,
        hidden_neurons: _Optional[int] = None,
        seed: _Optional[int] = None,
        max_samples: _Optional[int] = None,
        restarts: _Optional[int] = None,
        max_iterations: _Optional[int] = None,
        weight_decay: _Optional[float] = None,
        max_gap_deg: _Optional[float] = None,
        robust: _Optional[bool] = None,
        model: _Union[str, int, Model, None] = None,
        harmonic_order: _Optional[int] = None,
        retrain_every: _Optional[int] = None,
        warm_start: _Optional[bool] = None,
        retrain_in_background: _Optional[bool] = None,
        keep_per_sector: _Optional[int] = None,
        aux_inputs: _Optional[int] = None,
    ) -> None:
        self._calls: list[None] = []
        self._closing = _threading.Lock()
        self._ptr: _Any = None
        config = _lib.magcal_config_default()
        given: dict[str, tuple[_Any, _Callable[[_Any, str], _Any]]] = {
            "hidden_neurons": (hidden_neurons, _uint),
            "seed": (seed, lambda v, n: _uint(v, n, 64)),
            "max_samples": (max_samples, _uint),
            "restarts": (restarts, _uint),
            "max_iterations": (max_iterations, _uint),
            "weight_decay": (weight_decay, _float_field),
            "max_gap_deg": (max_gap_deg, _float_field),
            "robust": (robust, _flag),
            "model": (model, lambda v, n: _model(v)),
            "harmonic_order": (harmonic_order, _uint),
            "retrain_every": (retrain_every, lambda v, n: _uint(v, n, 64)),
            "warm_start": (warm_start, _flag),
            "retrain_in_background": (retrain_in_background, _flag),
            "keep_per_sector": (keep_per_sector, lambda v, n: _uint(v, n, 64)),
            "aux_inputs": (aux_inputs, lambda v, n: _uint(v, n, 64)),
        }
        for name, (value, convert) in given.items():
            if value is not None:
                setattr(config, name, convert(value, name))
        handle = _ffi.CalPtr()
        _lib.magcal_new(_byref(config), _byref(handle))
        self._ptr = handle

    @classmethod
    def _from_handle(cls, handle: _Any) -> Calibrator:
        self = cls.__new__(cls)
        self._calls = []
        self._closing = _threading.Lock()
        self._ptr = handle
        return self

    # -- samples --

    def add_sample(self, compass: float, reference: float) -> None:
        """Adds one (compass heading, reference heading) pair.

        Args:
            compass (float): the compass heading, degrees.
            reference (float): the reference heading (GNSS course, INS),
                degrees.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite.
        """
        c = _real(compass, "compass")
        r = _real(reference, "reference")
        with _Access(self) as h:
            _lib.magcal_add_sample(h, c, r)

    def add_samples(self, compass: _Headings, reference: _Headings) -> None:
        """Adds many pairs at once, oldest first. All or nothing: if any
        value is NaN or infinite, no sample is added.

        Args:
            compass (numpy array or iterable of float): compass headings,
                degrees, 1-D.
            reference (numpy array or iterable of float): reference
                headings, degrees, as many.

        Raises:
            ValueError: the two differ in length.
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite.
        """
        # The owners keep the converted arrays alive during the call.
        c_owner, c_ptr, n = _doubles(compass, "compass")
        r_owner, r_ptr, m = _doubles(reference, "reference")
        if n != m:
            raise ValueError(
                f"compass and reference differ in length ({n} and {m})"
            )
        with _Access(self) as h:
            _lib.magcal_add_samples(h, c_ptr, r_ptr, n)

    def add_mag_sample(
        self,
        mx: float,
        my: float,
        mz: float,
        roll: float,
        pitch: float,
        reference: float,
        reference_accuracy: _Optional[float] = None,
    ) -> None:
        """Adds a raw magnetometer reading with its attitude and the
        reference heading.

        Args:
            mx (float): the field along x (forward), any unit.
            my (float): the field along y (right), the same unit.
            mz (float): the field along z (down), the same unit.
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.
            reference (float): the reference heading (GNSS course, INS),
                degrees.
            reference_accuracy (Optional[float]): the accuracy the
                reference's source states for it, one standard deviation in
                degrees (u-blox ``headAcc``, Android ``bearingAccuracy``);
                the fit weighs the sample by it
                (``magcal_add_mag_sample_with_accuracy``), and beyond 15
                degrees keeps the reading without its reference. ``None``:
                no stated accuracy.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite,
                or a negative accuracy.
        """
        args = [
            _real(v, n)
            for v, n in (
                (mx, "mx"),
                (my, "my"),
                (mz, "mz"),
                (roll, "roll"),
                (pitch, "pitch"),
                (reference, "reference"),
            )
        ]
        if reference_accuracy is None:
            with _Access(self) as h:
                _lib.magcal_add_mag_sample(h, *args)
        else:
            accuracy = _real(reference_accuracy, "reference_accuracy")
            with _Access(self) as h:
                _lib.magcal_add_mag_sample_with_accuracy(h, *args, accuracy)

    def add_field_sample(
        self, mx: float, my: float, mz: float, roll: float, pitch: float
    ) -> None:
        """Adds a raw magnetometer reading with its attitude and no
        reference heading.

        A field model whose referenced samples cannot calibrate on their own
        fits the hard and soft iron to the shape the readings trace, and
        gives magnetic heading (plus the offset referenced samples fix);
        see ``magcal_add_field_sample``.

        Args:
            mx (float): the field along x (forward), any unit.
            my (float): the field along y (right), the same unit.
            mz (float): the field along z (down), the same unit.
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite.
        """
        args = [
            _real(v, n)
            for v, n in (
                (mx, "mx"),
                (my, "my"),
                (mz, "mz"),
                (roll, "roll"),
                (pitch, "pitch"),
            )
        ]
        with _Access(self) as h:
            _lib.magcal_add_field_sample(h, *args)

    def add_mag_sample_aux(
        self,
        mx: float,
        my: float,
        mz: float,
        roll: float,
        pitch: float,
        reference: float,
        aux: _Iterable[float],
    ) -> None:
        """:meth:`add_mag_sample` with the reading's auxiliary inputs (as
        many as ``aux_inputs``): a battery current, a throttle, a relay's
        state (``magcal_add_mag_sample_aux``).

        Args:
            mx (float): the field along x (forward), any unit.
            my (float): the field along y (right), the same unit.
            mz (float): the field along z (down), the same unit.
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.
            reference (float): the reference heading, degrees.
            aux (Iterable[float]): the reading's ``aux_inputs`` auxiliary
                inputs.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite
                or a count of inputs other than ``aux_inputs``.
        """
        args = [
            _real(v, n)
            for v, n in (
                (mx, "mx"),
                (my, "my"),
                (mz, "mz"),
                (roll, "roll"),
                (pitch, "pitch"),
                (reference, "reference"),
            )
        ]
        owner, ptr, k = _doubles(aux, "aux")
        with _Access(self) as h:
            _lib.magcal_add_mag_sample_aux(h, *args, ptr, k)

    def add_field_sample_aux(
        self, mx: float, my: float, mz: float, roll: float, pitch: float, aux: _Iterable[float]
    ) -> None:
        """:meth:`add_field_sample` (no reference) with the reading's
        auxiliary inputs (``magcal_add_field_sample_aux``).

        Args:
            mx (float): the field along x (forward), any unit.
            my (float): the field along y (right), the same unit.
            mz (float): the field along z (down), the same unit.
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.
            aux (Iterable[float]): the reading's ``aux_inputs`` auxiliary
                inputs.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a value that is not finite
                or a count of inputs other than ``aux_inputs``.
        """
        args = [
            _real(v, n)
            for v, n in ((mx, "mx"), (my, "my"), (mz, "mz"), (roll, "roll"), (pitch, "pitch"))
        ]
        owner, ptr, k = _doubles(aux, "aux")
        with _Access(self) as h:
            _lib.magcal_add_field_sample_aux(h, *args, ptr, k)

    def _columns(self, values: _Any, names: _Any) -> tuple[list[_Any], int]:
        arrays = [_doubles(v, n) for v, n in zip(values, names)]
        n = arrays[0][2]
        for (_, _, k), name in zip(arrays, names):
            if k != n:
                raise ValueError(f"{name} has {k} values, {names[0]} has {n}")
        return arrays, n

    def add_mag_samples(
        self, mx: _Any, my: _Any, mz: _Any, roll: _Any, pitch: _Any, reference: _Any
    ) -> None:
        """Adds many magnetometer readings with their reference headings
        in one call, from equally long 1-D arrays or sequences, oldest first
        (``magcal_add_mag_samples``). All or nothing: if any value is bad,
        no sample is added, and the error names its index.

        Args:
            mx (array-like): the fields along x (forward), any unit, 1-D.
            my (array-like): the fields along y (right), as long.
            mz (array-like): the fields along z (down), as long.
            roll (array-like): the rolls, degrees, as long.
            pitch (array-like): the pitches, degrees, as long.
            reference (array-like): the reference headings, degrees, as
                long.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a bad value (its index in
                the message).
            ValueError: for arrays of different lengths.
        """
        names = ("mx", "my", "mz", "roll", "pitch", "reference")
        arrays, n = self._columns((mx, my, mz, roll, pitch, reference), names)
        with _Access(self) as h:
            _lib.magcal_add_mag_samples(h, *[p for _, p, _ in arrays], n)

    def add_field_samples(self, mx: _Any, my: _Any, mz: _Any, roll: _Any, pitch: _Any) -> None:
        """:meth:`add_mag_samples` without reference headings
        (``magcal_add_field_samples``).

        Args:
            mx (array-like): the fields along x (forward), any unit, 1-D.
            my (array-like): the fields along y (right), as long.
            mz (array-like): the fields along z (down), as long.
            roll (array-like): the rolls, degrees, as long.
            pitch (array-like): the pitches, degrees, as long.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a bad value (its index in
                the message).
            ValueError: for arrays of different lengths.
        """
        names = ("mx", "my", "mz", "roll", "pitch")
        arrays, n = self._columns((mx, my, mz, roll, pitch), names)
        with _Access(self) as h:
            _lib.magcal_add_field_samples(h, *[p for _, p, _ in arrays], n)

    def add_mag_samples_aux(
        self,
        mx: _Any,
        my: _Any,
        mz: _Any,
        roll: _Any,
        pitch: _Any,
        reference: _Any,
        aux: _Any,
    ) -> None:
        """:meth:`add_mag_samples` with the auxiliary inputs: ``aux`` an
        ``n x aux_inputs`` array (or a 1-D one of ``n`` values for one
        input; ``magcal_add_mag_samples_aux``).

        Args:
            mx (array-like): the fields along x (forward), any unit, 1-D.
            my (array-like): the fields along y (right), as long.
            mz (array-like): the fields along z (down), as long.
            roll (array-like): the rolls, degrees, as long.
            pitch (array-like): the pitches, degrees, as long.
            reference (array-like): the reference headings, degrees, as
                long.
            aux (array-like): ``n x aux_inputs`` auxiliary inputs.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a bad value (its index in
                the message) or a count of inputs other than ``aux_inputs``.
            ValueError: for arrays of different lengths.
        """
        names = ("mx", "my", "mz", "roll", "pitch", "reference")
        arrays, n = self._columns((mx, my, mz, roll, pitch, reference), names)
        owner, ptr, k = _aux_rows(aux, n)
        with _Access(self) as h:
            _lib.magcal_add_mag_samples_aux(h, *[p for _, p, _ in arrays], ptr, k, n)

    def add_field_samples_aux(
        self, mx: _Any, my: _Any, mz: _Any, roll: _Any, pitch: _Any, aux: _Any
    ) -> None:
        """:meth:`add_field_samples` with the auxiliary inputs, ``aux`` as
        in :meth:`add_mag_samples_aux` (``magcal_add_field_samples_aux``).

        Args:
            mx (array-like): the fields along x (forward), any unit, 1-D.
            my (array-like): the fields along y (right), as long.
            mz (array-like): the fields along z (down), as long.
            roll (array-like): the rolls, degrees, as long.
            pitch (array-like): the pitches, degrees, as long.
            aux (array-like): ``n x aux_inputs`` auxiliary inputs.

        Raises:
            MagcalError: ``INVALID_ARGUMENT`` for a bad value (its index in
                the message) or a count of inputs other than ``aux_inputs``.
            ValueError: for arrays of different lengths.
        """
        names = ("mx", "my", "mz", "roll", "pitch")
        arrays, n = self._columns((mx, my, mz, roll, pitch), names)
        owner, ptr, k = _aux_rows(aux, n)
        with _Access(self) as h:
            _lib.magcal_add_field_samples_aux(h, *[p for _, p, _ in arrays], ptr, k, n)

    def clear_samples(self) -> None:
        """Drops every sample; a trained model stays in use.

        Returns:
            None
        """
        with _Access(self) as h:
            _lib.magcal_clear_samples(h)

    def __len__(self) -> int:
        """The number of samples in the window.

        Returns:
            int: the samples ``train`` would use now.
        """
        with _Access(self) as h:
            count: int = _lib.magcal_sample_count(h)
            return count

    def coverage(self) -> list[int]:
        """Samples per 10-degree bin of reference heading.

        Returns:
            list[int]: :data:`COVERAGE_BINS` (36) counts, bin 0 is [0, 10).
        """
        counts = (_c_uint32 * COVERAGE_BINS)()
        with _Access(self) as h:
            _lib.magcal_coverage(h, counts, COVERAGE_BINS)
        return list(counts)

    def rejected(self) -> list[bool]:
        """Which samples the last successful training rejected as disturbed.

        Returns:
            list[bool]: one per sample in the window, oldest first: ``True``
            where it was rejected (samples added since are ``False``).
        """
        n = _c_size_t(0)
        with _Access(self) as h:
            _lib.magcal_rejected(h, None, 0, _byref(n))
            flags = (_c_uint8 * n.value)()
            _lib.magcal_rejected(h, flags, n.value, _byref(n))
        return [bool(f) for f in flags]

    # -- training --

    def train(self) -> Report:
        """Trains on the samples in the window. On failure the previous
        model, if any, stays in use.

        Returns:
            Report: what the training found.

        Raises:
            MagcalError: ``INSUFFICIENT_DATA`` or ``TRAINING_FAILED``, with
                the reason (too few samples, a gap, a compass that does not
                turn once, ...).
        """
        report = _ffi.MagcalReport.init()
        with _Access(self) as h:
            _lib.magcal_train(h, _byref(report))
        return Report._from_c(report)

    @property
    def report(self) -> Report:
        """The :class:`Report` of the model in use.

        Returns:
            Report: the training's (or the loaded file's) report.

        Raises:
            MagcalError: ``NOT_TRAINED`` before a model is in use.
        """
        report = _ffi.MagcalReport.init()
        with _Access(self) as h:
            _lib.magcal_get_report(h, _byref(report))
        return Report._from_c(report)

    def _last_training(self) -> tuple[int, str, int]:
        status = _ffi.MagcalStatus()
        message = _c_char_p()
        trainings = _c_uint64()
        with _Access(self) as h:
            _lib.magcal_last_training(h, _byref(status), _byref(message), _byref(trainings))
            # Copied while the handle is held: the string is the handle's.
            text = (message.value or b"").decode("utf-8", "replace")
        return status.value, text, trainings.value

    @property
    def last_training_error(self) -> _Optional[MagcalError]:
        """The error of the most recent training, called (:meth:`train`) or
        scheduled (``retrain_every``), if it failed. A failed training keeps
        the previous model in use.

        Returns:
            MagcalError or None: the error (not raised); ``None`` when the
            training succeeded or none has run.
        """
        status, message, _ = self._last_training()
        return None if status == 0 else MagcalError(status, message)

    @property
    def trainings(self) -> int:
        """Trainings run so far, called or scheduled, successful or not.

        Returns:
            int: the count.
        """
        return self._last_training()[2]

    @property
    def is_trained(self) -> bool:
        """Whether a model is in use (trained or loaded).

        Returns:
            bool: ``True`` once :meth:`train` succeeded or a model was loaded.
        """
        try:
            self.report
        except MagcalError as e:
            if e.status == Status.NOT_TRAINED:
                return False
            raise
        return True

    # -- correcting --

    def correct_mag(self, mx: _Any, my: _Any, mz: _Any, roll: _Any, pitch: _Any) -> _Any:
        """Corrects raw magnetometer readings (body frame: x forward, y
        right, z down; the unit of the training samples) with roll and pitch
        in degrees into true headings in [0, 360), for any model: a heading
        model corrects each reading's compass heading, a field model
        (``model="field"``) calibrates the field itself.

        Numbers give a float; arrays (all the same length) give a float64
        array, or a list without numpy, through one call
        (``magcal_correct_mag_batch``): nothing is returned unless every
        reading can be corrected.

        Args:
            mx (float or array of float): the field along x (forward).
            my (float or array of float): the field along y (right).
            mz (float or array of float): the field along z (down).
            roll (float or array of float): roll, degrees.
            pitch (float or array of float): pitch, degrees.

        Returns:
            float, numpy.ndarray or list[float]: the true headings, degrees.

        Raises:
            ValueError: the arrays differ in length.
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT`` for a
                reading that is not finite.
        """
        values = (mx, my, mz, roll, pitch)
        names = ("mx", "my", "mz", "roll", "pitch")
        if all(isinstance(v, _numbers.Real) for v in values):
            out = _c_double()
            args = [_real(v, n) for v, n in zip(values, names)]
            with _Access(self) as h:
                _lib.magcal_correct_mag(h, *args, _byref(out))
            return out.value
        arrays = [_doubles(v, n) for v, n in zip(values, names)]
        n = arrays[0][2]
        for (_, _, k), name in zip(arrays, names):
            if k != n:
                raise ValueError(f"{name} has {k} values, mx has {n}")
        result = (_c_double * max(n, 1))()
        with _Access(self) as h:
            _lib.magcal_correct_mag_batch(
                h, *[ptr for _, ptr, _ in arrays], result if n else None, n
            )
        if _np is not None:
            return _np.array(result[:n], dtype=_np.float64)
        return list(result[:n])

    def correct_mag_with_accuracy(
        self, mx: float, my: float, mz: float, roll: float, pitch: float
    ) -> tuple[float, float]:
        """One reading's true heading and its estimated accuracy
        (``magcal_correct_mag_with_accuracy``): a standard deviation of the
        heading's error, from the calibration's own error and, for a field
        model, how far the reading's field lies from the fitted one.

        Args:
            mx (float): the field along x (forward).
            my (float): the field along y (right).
            mz (float): the field along z (down).
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.

        Returns:
            tuple[float, float]: the true heading in [0, 360) and its
            accuracy, degrees.

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT``.
        """
        values = (mx, my, mz, roll, pitch)
        names = ("mx", "my", "mz", "roll", "pitch")
        args = [_real(v, n) for v, n in zip(values, names)]
        heading, accuracy = _c_double(), _c_double()
        with _Access(self) as h:
            _lib.magcal_correct_mag_with_accuracy(h, *args, _byref(heading), _byref(accuracy))
        return heading.value, accuracy.value

    def correct_mag_aux(
        self, mx: _Any, my: _Any, mz: _Any, roll: _Any, pitch: _Any, aux: _Any
    ) -> _Any:
        """:meth:`correct_mag` with the readings' auxiliary inputs, their
        fitted field taken off first: numbers and a sequence of
        ``aux_inputs`` values give a float (``magcal_correct_mag_aux``);
        arrays and an ``n x aux_inputs`` ``aux`` give an array
        (``magcal_correct_mag_batch_aux``).

        Args:
            mx (float or array-like): the field along x (forward).
            my (float or array-like): the field along y (right).
            mz (float or array-like): the field along z (down).
            roll (float or array-like): roll, degrees.
            pitch (float or array-like): pitch, degrees.
            aux (array-like): the ``aux_inputs`` inputs of one reading, or
                ``n x aux_inputs`` of ``n`` readings.

        Returns:
            float, or a float64 array (a list without numpy): the true
            headings in [0, 360), NaN for a reading the model refuses in a
            batch.

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT``.
        """
        values = (mx, my, mz, roll, pitch)
        names = ("mx", "my", "mz", "roll", "pitch")
        if all(isinstance(v, _numbers.Real) for v in values):
            out = _c_double()
            args = [_real(v, n) for v, n in zip(values, names)]
            owner, ptr, k = _doubles(aux, "aux")
            with _Access(self) as h:
                _lib.magcal_correct_mag_aux(h, *args, ptr, k, _byref(out))
            return out.value
        arrays, n = self._columns(values, names)
        owner, ptr, k = _aux_rows(aux, n)
        result = (_c_double * max(n, 1))()
        with _Access(self) as h:
            _lib.magcal_correct_mag_batch_aux(
                h, *[p for _, p, _ in arrays], ptr, k, result if n else None, n
            )
        if _np is not None:
            return _np.array(result[:n], dtype=_np.float64)
        return list(result[:n])

    def correct_mag_with_accuracy_aux(
        self, mx: float, my: float, mz: float, roll: float, pitch: float, aux: _Iterable[float]
    ) -> tuple[float, float]:
        """:meth:`correct_mag_with_accuracy` with the reading's auxiliary
        inputs (``magcal_correct_mag_with_accuracy_aux``).

        Args:
            mx (float): the field along x (forward), any unit.
            my (float): the field along y (right), the same unit.
            mz (float): the field along z (down), the same unit.
            roll (float): roll, degrees.
            pitch (float): pitch, degrees.
            aux (Iterable[float]): the reading's ``aux_inputs`` auxiliary
                inputs.

        Returns:
            tuple[float, float]: the true heading in [0, 360) and its
            accuracy, degrees.

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT``.
        """
        values = (mx, my, mz, roll, pitch)
        names = ("mx", "my", "mz", "roll", "pitch")
        args = [_real(v, n) for v, n in zip(values, names)]
        owner, ptr, k = _doubles(aux, "aux")
        heading, accuracy = _c_double(), _c_double()
        with _Access(self) as h:
            _lib.magcal_correct_mag_with_accuracy_aux(
                h, *args, ptr, k, _byref(heading), _byref(accuracy)
            )
        return heading.value, accuracy.value

    def correct_with_accuracy(self, compass: float) -> tuple[float, float]:
        """A compass heading's true heading and its estimated accuracy
        (``magcal_correct_with_accuracy``): the calibration's own
        out-of-sample error.

        Args:
            compass (float): the compass heading, degrees.

        Returns:
            tuple[float, float]: the true heading in [0, 360) and its
            accuracy, degrees.

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT``.
        """
        heading, accuracy = _c_double(), _c_double()
        with _Access(self) as h:
            _lib.magcal_correct_with_accuracy(
                h, _real(compass, "compass"), _byref(heading), _byref(accuracy)
            )
        return heading.value, accuracy.value

    @_overload
    def correct(self, compass: float) -> float: ...
    @_overload
    def correct(self, compass: numpy.typing.NDArray[_Any]) -> _FloatArray: ...
    @_overload
    def correct(self, compass: _Iterable[float]) -> list[float]: ...

    def correct(self, compass: _Any) -> _Any:
        """Corrects compass headings into true headings in [0, 360).

        A number gives a float. A numpy array gives a float64 array of the
        same shape; any other sequence gives a list. Arrays go to the
        library in one call (``magcal_correct_batch``); nothing is returned
        unless every input is finite.

        Args:
            compass (float, numpy array or iterable of float): compass
                headings, degrees.

        Returns:
            float, numpy.ndarray or list[float]: the true headings, degrees.

        Raises:
            TypeError: ``compass`` is a string or bytes.
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT``.
        """
        if type(compass) is float or type(compass) is int:
            # The common case, with _Access spelled out: a call costs little
            # more than ctypes itself (the general path below takes several
            # times as long).
            calls = self._calls
            calls.append(None)
            try:
                handle = self._ptr
                if not handle:
                    raise MagcalError(Status.NULL_POINTER, "the calibrator is closed")
                out = _c_double()
                # ctypes passes a c_double by reference to a pointer
                # argument itself: a quarter of a call cheaper than byref().
                status = _correct(handle, compass, out)
            finally:
                calls.pop()
            if status:
                raise MagcalError(status, _ffi.last_error_message())
            return out.value
        if isinstance(compass, _numbers.Real) or (
            _np is not None and isinstance(compass, _np.ndarray) and compass.ndim == 0
        ):
            out = _c_double()
            value = _real(compass, "compass")
            with _Access(self) as h:
                _lib.magcal_correct(h, value, _byref(out))
            return out.value
        if isinstance(compass, (str, bytes, bytearray)):
            raise TypeError(f"compass must be a number or an array, not {type(compass).__name__}")
        if _np is not None:
            want_array = isinstance(compass, _np.ndarray)
            if not _is_sized(compass):
                compass = list(compass)
            arr = _np.asarray(compass, dtype=_np.float64)
            if arr.ndim == 0:
                return self.correct(float(arr))
            arr = _np.ascontiguousarray(arr)
            out = _np.empty(arr.shape, dtype=_np.float64)
            # Addresses as ints (``ctypes.data``): half the cost of
            # ``data_as`` pointers, a good part of a short array's call.
            src, dst = (arr.ctypes.data, out.ctypes.data) if arr.size else (None, None)
            with _Access(self) as h:
                status = _correct_batch(h, src, dst, arr.size)
            if status:
                raise MagcalError(status, _ffi.last_error_message())
            return out if want_array else out.tolist()
        _, ptr, n = _doubles(compass, "compass")
        results = (_c_double * n)()
        with _Access(self) as h:
            _lib.magcal_correct_batch(h, ptr, results if n else None, n)
        return list(results)

    # -- persistence --

    def save(self, path: _Path) -> None:
        """Saves the trained model to a file, atomically.

        Args:
            path (str, bytes or os.PathLike): the file.

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``IO``.
        """
        raw = _path_bytes(path)
        with _Access(self) as h:
            _lib.magcal_save(h, raw)

    @classmethod
    def load(cls, path: _Path) -> Calibrator:
        """A trained calibrator (with no samples) from a file :meth:`save`
        wrote.

        Args:
            path (str, bytes or os.PathLike): the file.

        Returns:
            Calibrator: the calibrator, its model in use.

        Raises:
            MagcalError: ``IO``, or ``FORMAT`` for a file that is not a model.
        """
        raw = _path_bytes(path)
        handle = _ffi.CalPtr()
        _lib.magcal_load(raw, _byref(handle))
        return cls._from_handle(handle)

    def to_bytes(self) -> bytes:
        """The trained model as bytes (the file format of :meth:`save`), to
        store or to send to another process (:meth:`from_bytes`).

        Returns:
            bytes: the model file.

        Raises:
            MagcalError: ``NOT_TRAINED``.
        """
        needed = _c_size_t()
        written = _c_size_t()
        with _Access(self) as h:
            _lib.magcal_save_to_buffer(h, None, 0, _byref(needed))
            buf = _create_string_buffer(needed.value)
            _lib.magcal_save_to_buffer(h, buf, needed.value, _byref(written))
        raw: bytes = buf.raw
        return raw[: written.value]

    def export_c(self, path: _Path, prefix: _Optional[str] = None) -> None:
        """Writes the trained model as one dependency-free C99 header for a
        microcontroller (``magcal_export_c``; docs/microcontroller.md).

        Args:
            path (str, bytes or os.PathLike): the header file.
            prefix (str or None): what its names start with, a C
                identifier; by default the file's stem (``compass.h``:
                ``compass``).

        Raises:
            MagcalError: ``NOT_TRAINED``, or ``INVALID_ARGUMENT`` for a
                prefix that is no C identifier.
        """
        if prefix is None:
            stem = _os.path.basename(_os.fsdecode(path))
            prefix = stem.split(".", 1)[0]
        raw_prefix = prefix.encode("utf-8")
        needed = _c_size_t()
        written = _c_size_t()
        with _Access(self) as h:
            _lib.magcal_export_c(h, raw_prefix, None, 0, _byref(needed))
            buf = _create_string_buffer(needed.value)
            _lib.magcal_export_c(h, raw_prefix, buf, needed.value, _byref(written))
        with open(path, "wb") as f:
            f.write(buf.raw[: written.value])

    @classmethod
    def from_bytes(cls, data: _Union[bytes, bytearray, memoryview]) -> Calibrator:
        """A trained calibrator from :meth:`to_bytes` output.

        Args:
            data (bytes, bytearray or memoryview): the model file's bytes.

        Returns:
            Calibrator: the calibrator, its model in use.

        Raises:
            TypeError: ``data`` is a str.
            MagcalError: ``FORMAT`` for bytes that are not a model.
        """
        if isinstance(data, str):
            raise TypeError("from_bytes needs bytes, not str")
        data = bytes(data)
        handle = _ffi.CalPtr()
        _lib.magcal_load_from_buffer(data, len(data), _byref(handle))
        return cls._from_handle(handle)

    # -- lifetime --

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` released the calibrator.

        Returns:
            bool: ``True`` once closed.
        """
        return not self._ptr

    def close(self) -> None:
        """Releases the library's calibrator, after the calls in flight end.
        Idempotent; any later call raises :class:`MagcalError`
        (``NULL_POINTER``).

        Returns:
            None
        """
        with self._closing:
            handle, self._ptr = self._ptr, None
            if not handle:
                return
            # Calls in flight end first (a training may take a while);
            # new calls see the calibrator closed.
            while self._calls:
                _time.sleep(0.0005)
            _lib.magcal_free(handle)

    def __enter__(self) -> Calibrator:
        if not self._ptr:
            raise MagcalError(Status.NULL_POINTER, "the calibrator is closed")
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        if getattr(self, "_ptr", None) and getattr(self, "_closing", None):
            try:
                self.close()
            except Exception:  # interpreter shutdown: nothing sensible to do
                pass

    def __repr__(self) -> str:
        if not self._ptr:
            return "<magcal_nn.Calibrator closed>"
        try:
            state = "trained" if self.is_trained else "untrained"
            return f"<magcal_nn.Calibrator {len(self)} samples, {state}>"
        except MagcalError:  # closed meanwhile
            return "<magcal_nn.Calibrator closed>"

    def __reduce__(self) -> _Any:
        raise TypeError(
            "a magcal.Calibrator cannot be pickled: store to_bytes() and "
            "use Calibrator.from_bytes()"
        )


def compass_heading(mx: float, my: float, mz: float, roll: float, pitch: float) -> float:
    """Tilt-compensated compass heading from a body-frame field.

    Args:
        mx (float): the field along x (forward), any unit.
        my (float): the field along y (right), the same unit.
        mz (float): the field along z (down), the same unit.
        roll (float): roll, degrees.
        pitch (float): pitch, degrees.

    Returns:
        float: the compass heading in [0, 360), degrees.

    Raises:
        MagcalError: ``INVALID_ARGUMENT`` for a field that is not finite or
            has no horizontal part.
    """
    args = [
        _real(v, n)
        for v, n in ((mx, "mx"), (my, "my"), (mz, "mz"), (roll, "roll"), (pitch, "pitch"))
    ]
    out = _c_double()
    _lib.magcal_compass_heading(*args, _byref(out))
    return out.value
