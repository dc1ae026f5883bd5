"""Status and model codes, mirroring ``include/magcal.h`` (ABI: never renumbered)."""

import enum


class Status(enum.IntEnum):
    """``MagcalStatus`` values (``MAGCAL_STATUS_*``)."""

    OK = 0
    NULL_POINTER = 1
    INVALID_ARGUMENT = 2
    NOT_TRAINED = 3
    INSUFFICIENT_DATA = 4
    TRAINING_FAILED = 5
    IO = 6
    FORMAT = 7
    BUFFER_TOO_SMALL = 8
    PANIC = 9


class Model(enum.IntEnum):
    """``MagcalConfig.model`` values (``MAGCAL_MODEL_*``)."""

    NETWORK = 0
    HARMONIC = 1
    PAPER_NETWORK = 2
    FIELD = 3
    HARD_SOFT_IRON = 4
    AUTO = 5


#: ``MAGCAL_COVERAGE_BINS``: bins of :meth:`magcal.Calibrator.coverage`.
COVERAGE_BINS = 36
