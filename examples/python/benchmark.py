"""What a Python program gets from magcal_nn: training on 960 samples,
``Calibrator.correct`` of one float a call, and of numpy arrays of 1024 and
10^6 headings; a bare ctypes call of ``magcal_correct`` beside them, the
floor any ctypes binding pays.

Each figure is the median over repetitions, with the fastest and slowest
repetition beside it.

    python examples/python/benchmark.py            (needs numpy)
    python examples/python/benchmark.py --quick    a few iterations, to check it runs

``cargo run --release --example benchmark`` runs it against the release
library (MAGCAL_LIBRARY, PYTHONPATH=bindings/python) beside the Rust API
and the C program; the Python tests run ``--quick``. The samples and the
headings corrected are those of ``examples/c/benchmark.c``.
"""

import argparse
import ctypes
import math
import statistics
import sys
import time

import numpy as np

import magcal_nn as magcal


def report(what, times, scale, unit):
    times = sorted(times)
    print(
        f"{what:<50} {statistics.median(times) * scale:9.2f} {unit}  "
        f"(min {times[0] * scale:.2f}, max {times[-1] * scale:.2f}, {len(times)} runs)"
    )


def simulated_compass(truth_deg):
    """The compass of examples/c/benchmark.c: hard and soft iron, 7 deg of
    declination."""
    psi = np.radians(truth_deg)
    mx = 1.3 * np.cos(psi) + 0.2
    my = 1.1 * -np.sin(psi) - 0.15
    return np.mod(np.degrees(np.arctan2(-my, mx)) + 7.0, 360.0)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a few iterations of each")
    quick = parser.parse_args().quick

    i = np.arange(960, dtype=np.float64)
    truth = 360.0 * i / 960
    compass = np.mod(simulated_compass(truth) + 0.3 * np.sin(12.9898 * i * i), 360.0)
    big = 4096 if quick else 1_000_000
    inputs = np.fmod(np.arange(big, dtype=np.float64) * 137.50776405, 360.0)

    print(
        f"magcal_nn {magcal.__version__} from Python {sys.version.split()[0]}, "
        f"numpy {np.__version__}" + (", --quick: figures mean nothing" if quick else "")
    )
    cal = magcal.Calibrator(seed=42)
    cal.add_samples(compass, truth)
    times = []
    for _ in range(1 if quick else 11):
        t = time.perf_counter()
        report_ = cal.train()
        times.append(time.perf_counter() - t)
    report("Calibrator.train, 960 samples", times, 1e3, "ms")
    print(f"magcal: training RMS {report_.train_rms_deg:.3f} deg")

    calls = 1000 if quick else 100_000
    headings = [float(x) for x in inputs[:calls]]
    correct = cal.correct
    times = []
    for _ in range(3 if quick else 15):
        t = time.perf_counter()
        for x in headings:
            correct(x)
        times.append((time.perf_counter() - t) / calls)
    report("Calibrator.correct(float), a call", times, 1e6, "us")

    # The floor: magcal_correct through ctypes with nothing around it.
    lib = ctypes.CDLL(str(magcal._ffi.LIBRARY_PATH))
    bare = lib.magcal_correct
    bare.restype = ctypes.c_int32
    bare.argtypes = [magcal._ffi.CalPtr, ctypes.c_double, ctypes.POINTER(ctypes.c_double)]
    handle, out, byref = cal._ptr, ctypes.c_double(), ctypes.byref
    times = []
    for _ in range(3 if quick else 15):
        t = time.perf_counter()
        for x in headings:
            bare(handle, x, byref(out))
        times.append((time.perf_counter() - t) / calls)
    report("bare ctypes magcal_correct, a call", times, 1e6, "us")
    expected = cal.correct(inputs[:calls])
    assert math.isclose(out.value, expected[-1], abs_tol=0.0), "bare call disagrees"

    for n in (1024, big):
        x = inputs[:n]
        repeat = (4 if quick else 10_000) if n == 1024 else 1
        times = []
        for _ in range(3 if quick else (31 if n == 1024 else 21)):
            t = time.perf_counter()
            for _ in range(repeat):
                correct(x)
            times.append((time.perf_counter() - t) / (n * repeat))
        report(f"Calibrator.correct(ndarray), n = {n}, a heading", times, 1e9, "ns")
    print("benchmark done")


if __name__ == "__main__":
    main()
