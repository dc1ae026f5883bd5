"""Tests of the magcal Python bindings, against the installed package.

Run from the repository root after `pip install ./bindings/python`:

    python -m pytest -q bindings/python/tests

(`cargo test --test python_bindings` does all of it in a venv.) numpy is
used by the tests themselves; the bindings' no-numpy paths are tested by
hiding numpy from them.
"""

import ctypes
import dataclasses
import gc
import importlib.metadata
import math
import os
import pathlib
import pickle
import re
import threading
from array import array

import numpy as np
import pytest

import magcal_nn as magcal
from magcal_nn import _ffi
from magcal_nn._pep440 import pep440

REPO = pathlib.Path(__file__).resolve().parents[3]
HEADER = REPO / "include" / "magcal.h"
CARGO_TOML = REPO / "Cargo.toml"

# The simulated compass: scale factors, hard-iron biases, declination.
SF = (1.3, 0.8)
BIAS = (0.2, -0.15)
DECLINATION = 7.0


def wrap360(deg):
    return np.mod(deg, 360.0)


def angle_error(a, b):
    """a - b in (-180, 180] degrees."""
    return (np.asarray(a) - np.asarray(b) + 180.0) % 360.0 - 180.0


def simulated_compass(psi_deg):
    """Compass heading of a distorted 2-D compass at true heading psi."""
    psi = np.radians(psi_deg)
    x, y = np.cos(psi), -np.sin(psi)  # unit field in the body frame
    mx, my = SF[0] * x + BIAS[0], SF[1] * y + BIAS[1]
    return wrap360(wrap360(np.degrees(np.arctan2(-my, mx))) + DECLINATION)


def training_set(n=720):
    reference = np.arange(n) * (360.0 / n)
    return simulated_compass(reference), reference


@pytest.fixture(scope="module")
def trained():
    compass, reference = training_set()
    cal = magcal.Calibrator(seed=11)
    cal.add_samples(compass, reference)
    report = cal.train()
    yield cal, report
    cal.close()


def test_error_is_exception():
    assert issubclass(magcal.MagcalError, Exception)


# --- version, library, declarations ------------------------------------------


def test_version_matches_library_cargo_and_metadata():
    assert magcal.__version__ == _ffi.lib.magcal_version().decode()
    assert re.fullmatch(r"\d+\.\d+\.\d+\S*", magcal.__version__)
    if CARGO_TOML.is_file():
        text = CARGO_TOML.read_text()
        cargo = re.search(r'(?ms)^\[package\].*?^version\s*=\s*"([^"]+)"', text).group(1)
        assert magcal.__version__ == cargo
    # The package metadata is built from Cargo.toml: same version.
    assert importlib.metadata.version("magcal-nn") == pep440(magcal.__version__)


def test_pep440_conversion():
    assert pep440("0.1.0") == "0.1.0"
    assert pep440("1.2.3-rc.2") == "1.2.3rc2"
    assert pep440("1.2.3-alpha.1") == "1.2.3a1"
    assert pep440("1.2.3-beta") == "1.2.3b0"
    assert pep440("1.2.3-nightly.5") == "1.2.3.dev0"
    assert pep440("1.2.3+build.7") == "1.2.3+build.7"


@pytest.mark.skipif("MAGCAL_LIBRARY" in os.environ, reason="MAGCAL_LIBRARY overrides")
def test_library_ships_inside_the_package():
    package_dir = pathlib.Path(magcal.__file__).resolve().parent
    assert _ffi.LIBRARY_PATH.parent == package_dir / "_lib"
    assert _ffi.LIBRARY_PATH.is_file()
    # Not loaded from the source tree: the test runs against the install.
    assert package_dir != REPO / "bindings" / "python" / "magcal_nn"


def _header_functions():
    text = HEADER.read_text()
    body = text.split('extern "C" {', 1)[1]
    decls = re.findall(r"^([A-Za-z][\w \*]*?)\b(magcal_\w+)\(([^)]*)\);", body, re.M | re.S)
    return {name: (ret.strip(), args) for ret, name, args in decls}


_C_TYPES = {
    "uint8_t": "c_ubyte",
    "uint32_t": "c_uint",
    "uint64_t": "c_ulong",
    "double": "c_double",
    "size_t": "c_ulong",
    "MagcalStatus": "c_int",
    "int32_t": "c_int",
}


def _pointer_name(ctype):
    """The ctypes type name a C parameter type must be declared as."""
    depth = ctype.count("*")
    base = ctype.replace("*", "").strip()
    if base == "char" and depth == 1:
        return "c_char_p"  # NUL-terminated strings and byte buffers in
    if base == "char" and depth == 2:
        return "LP_c_char_p"  # a string the library hands out
    name = base if base.startswith("Magcal") and base != "MagcalStatus" else _C_TYPES[base]
    return "LP_" * depth + name


def _ctype_name(t):
    return t.__name__ if t is not None else "void"


@pytest.mark.skipif(not HEADER.is_file(), reason="needs the repository's header")
def test_every_header_function_is_declared():
    functions = _header_functions()
    assert len(functions) >= 20, functions
    for name, (ret, args) in functions.items():
        assert name in _ffi.DECLARED, f"{name} is in magcal.h but not declared"
        func = getattr(_ffi.lib, name)
        assert func.argtypes is not None, name
        params = [] if args.strip() == "void" else [a for a in args.split(",")]
        assert len(func.argtypes) == len(params), name
        if ret == "void":
            assert func.restype is None, name
        elif ret == "MagcalStatus":
            assert func.restype is _ffi.MagcalStatus and func.errcheck is _ffi._errcheck, name
        elif ret == "const char *":
            assert func.restype is _ffi.c_char_p, name
        elif ret == "size_t":
            assert func.restype is _ffi.c_size_t, name
        elif ret == "struct MagcalConfig":
            assert func.restype is _ffi.MagcalConfig, name
        else:
            pytest.fail(f"unexpected return type {ret!r} of {name}")
        for param, argtype in zip(params, func.argtypes):
            ctype = re.sub(r"\bconst\b|\bstruct\b", " ", param)
            ctype = " ".join(ctype.replace("*", " * ").split()[:-1])  # drop the name
            expected = _pointer_name(ctype)
            if ctype == "char *" and "const" not in param:
                expected = "LP_c_char"  # a buffer the library writes
            assert _ctype_name(argtype) == expected, (name, param, argtype)
    # Nothing declared that the header does not have.
    assert set(_ffi.DECLARED) == set(functions)


@pytest.mark.skipif(not HEADER.is_file(), reason="needs the repository's header")
@pytest.mark.parametrize("struct", [_ffi.MagcalConfig, _ffi.MagcalReport])
def test_struct_layouts_match_the_header(struct):
    text = HEADER.read_text()
    body = re.search(r"typedef struct %s \{(.*?)\} %s;" % (struct.__name__, struct.__name__), text, re.S)
    fields = re.findall(
        r"^\s*(\w+) (\w+)(?:\[(\d+)\])?;", re.sub(r"/\*.*?\*/", "", body.group(1), flags=re.S), re.M
    )
    # Arrays (the reserved space) as ctypes names them: c_ulong_Array_16.
    assert [(n, _C_TYPES[t] + (f"_Array_{k}" if k else "")) for t, n, k in fields] == [
        (n, t.__name__) for n, t in struct._fields_
    ]


def test_config_default_values_are_the_documented_ones():
    # By value through ctypes: a layout error would scramble these.
    c = _ffi.lib.magcal_config_default()
    assert (c.hidden_neurons, c.max_samples, c.restarts, c.max_iterations) == (12, 10000, 2, 100)
    assert (c.weight_decay, c.max_gap_deg) == (1.0, 45.0)
    assert (c.robust, c.model, c.harmonic_order) == (1, magcal.MODEL_AUTO, 4)
    assert c.retrain_every == 0 and c.warm_start == 0
    assert c.struct_size == ctypes.sizeof(_ffi.MagcalConfig) and not any(c.reserved)


def test_constants():
    assert magcal.Status.OK == magcal.STATUS_OK == 0
    assert magcal.STATUS_INVALID_ARGUMENT == 2
    assert magcal.STATUS_NOT_TRAINED == 3
    assert magcal.STATUS_INSUFFICIENT_DATA == 4
    assert magcal.STATUS_IO == 6
    assert magcal.STATUS_FORMAT == 7
    assert magcal.STATUS_PANIC == 9
    assert (magcal.MODEL_NETWORK, magcal.MODEL_HARMONIC, magcal.MODEL_PAPER_NETWORK) == (0, 1, 2)
    assert magcal.COVERAGE_BINS == 36
    if HEADER.is_file():
        defines = dict(re.findall(r"#define MAGCAL_(\w+) (\d+)", HEADER.read_text()))
        for s in magcal.Status:
            assert int(defines["STATUS_" + s.name]) == s
        for m in magcal.Model:
            assert int(defines["MODEL_" + m.name]) == m
        assert int(defines["COVERAGE_BINS"]) == magcal.COVERAGE_BINS
    for s in magcal.Status:
        assert _ffi.status_string(s) == "MAGCAL_STATUS_" + s.name


# --- training and correcting -------------------------------------------------


def test_corrections_within_half_a_degree_including_the_seam(trained):
    cal, _ = trained
    rng = np.random.default_rng(5)
    seam = np.array([0.0, 0.01, 0.1, 0.5, 359.5, 359.9, 359.99, 359.999999])
    truth = np.concatenate([rng.uniform(0, 360, 2000), seam])
    compass = simulated_compass(truth)
    # Some compass readings themselves straddle 0/360.
    assert (compass < 1).any() and (compass > 359).any()
    corrected = cal.correct(compass)
    assert isinstance(corrected, np.ndarray) and corrected.shape == compass.shape
    assert ((corrected >= 0) & (corrected < 360)).all()
    err = np.abs(angle_error(corrected, truth))
    assert err.max() < 0.5, err.max()
    near_seam = (compass < 2) | (compass > 358) | (truth < 2) | (truth > 358)
    assert near_seam.sum() >= 8 and err[near_seam].max() < 0.5
    # Before calibration the compass is off by far more.
    assert np.abs(angle_error(compass, truth)).max() > 10


def test_a_scheduled_retraining_trains_within_an_add_and_a_refusal_keeps_the_model():
    compass, reference = training_set()
    with magcal.Calibrator(retrain_every=240) as cal:
        assert (cal.trainings, cal.last_training_error) == (0, None)
        # A third of the circle: the scheduled training refuses (a gap);
        # the adds succeed and keep their samples.
        cal.add_samples(compass[:240], reference[:240])
        assert (len(cal), cal.trainings, cal.is_trained) == (240, 1, False)
        error = cal.last_training_error
        assert isinstance(error, magcal.MagcalError)
        assert error.status == magcal.Status.INSUFFICIENT_DATA and "gap" in str(error)
        # The whole circle: trained, train() never called.
        cal.add_samples(compass[240:], reference[240:])
        assert (cal.trainings, cal.last_training_error) == (3, None)
        assert cal.report.samples_used == 720
        err = angle_error(cal.correct(simulated_compass(123.0)), 123.0)
        assert abs(err) < 0.5
        # A refused scheduled training keeps the model in use.
        before = cal.report
        cal.clear_samples()
        for c, r in zip(compass[:240], reference[:240]):
            cal.add_sample(c, r)
        assert cal.trainings == 4 and cal.last_training_error is not None
        assert cal.report == before
    with pytest.raises(magcal.MagcalError, match="retrain_every"):
        magcal.Calibrator(retrain_every=10_000_001)


def test_warm_start_refits_from_the_model_in_use():
    compass, reference = training_set(720)
    # A window that moved on by a sixth: the newest samples round the circle.
    more_reference = np.arange(120) * 3.0 + 1.5
    more_compass = simulated_compass(more_reference)
    reports = []
    for warm in (False, True):
        with magcal.Calibrator(warm_start=warm, max_samples=720) as cal:
            cal.add_samples(compass, reference)
            cal.train()
            cal.add_samples(more_compass, more_reference)
            reports.append(cal.train())
    cold, warm_report = reports
    # The same window, a model as good, in fewer iterations.
    assert warm_report.iterations < cold.iterations, (warm_report, cold)
    assert abs(warm_report.train_rms_deg - cold.train_rms_deg) < 0.05
    with pytest.raises(magcal.MagcalError, match="warm_start"):
        magcal.Calibrator(warm_start=2)


def test_report_fields(trained):
    cal, report = trained
    names = [f.name for f in dataclasses.fields(magcal.Report)]
    c_names = [n for n, _ in _ffi.MagcalReport._fields_]
    assert c_names[0] == "struct_size" and c_names[-1] == "reserved"
    # Every field but the size and the reserved space (and its padding).
    assert names == [n for n in c_names[1:] if not n.startswith("reserved")]
    assert report.samples_used == 720
    assert report.samples_rejected == 0
    assert report.iterations > 0
    assert report.max_gap_deg == pytest.approx(0.5)
    for name in ("train_rms_deg", "noise_deg", "cv_rms_deg"):
        value = getattr(report, name)
        assert isinstance(value, float) and 0 <= value < 0.5, (name, value)
    # The constant part of the correction is about minus the declination.
    assert -180 <= report.offset_deg < 180
    assert abs(report.offset_deg + DECLINATION) < 3
    assert isinstance(report.samples_used, int)
    assert cal.report == report
    with pytest.raises(dataclasses.FrozenInstanceError):
        report.samples_used = 1


def test_array_correct_equals_scalar_correct(trained):
    cal, _ = trained
    compass = np.linspace(-720, 720, 997)
    batch = cal.correct(compass)
    scalar = np.array([cal.correct(float(c)) for c in compass])
    assert np.array_equal(batch, scalar)  # bit-identical
    assert isinstance(cal.correct(10), float)
    assert isinstance(cal.correct(np.float32(10)), float)
    assert isinstance(cal.correct(np.float64(10)), float)
    assert cal.correct(np.array(10.0)) == cal.correct(10.0)
    # Sequences give lists; numpy arrays keep their shape.
    as_list = cal.correct(list(compass[:5]))
    assert isinstance(as_list, list) and as_list == list(batch[:5])
    assert cal.correct(tuple(compass[:5])) == list(batch[:5])
    assert cal.correct(array("d", compass[:5])) == list(batch[:5])
    assert cal.correct(c for c in compass[:5]) == list(batch[:5])
    grid = cal.correct(compass[:6].reshape(2, 3))
    assert grid.shape == (2, 3) and np.array_equal(grid.ravel(), batch[:6])
    assert np.array_equal(cal.correct(compass[::3]), batch[::3])  # strided input
    assert np.array_equal(cal.correct(compass.astype(np.float32)), cal.correct(compass.astype(np.float32).astype(float)))
    assert cal.correct([]) == []
    assert cal.correct(np.array([])).shape == (0,)
    with pytest.raises(TypeError):
        cal.correct("12")


def test_import_without_numpy(tmp_path):
    """A Python without numpy: scalars, lists and array('d') all work."""
    script = """
import sys
sys.modules["numpy"] = None  # import numpy now raises ImportError
import math, magcal_nn as magcal
assert magcal._np is None
psi = [i * 0.5 for i in range(720)]
def compass(p):
    r = math.radians(p)
    mx, my = 1.3 * math.cos(r) + 0.2, -0.8 * math.sin(r) - 0.15
    return (math.degrees(math.atan2(-my, mx)) + 7.0) % 360.0
with magcal.Calibrator(seed=11) as cal:
    cal.add_samples([compass(p) for p in psi], psi)
    cal.train()
    out = cal.correct([compass(p) for p in (0.25, 359.75)])
    assert isinstance(out, list), out
    err = [abs((o - t + 180) % 360 - 180) for o, t in zip(out, (0.25, 359.75))]
    assert max(err) < 0.5, err
    assert isinstance(cal.correct(10), float)
print("ok")
"""
    import subprocess
    import sys

    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stdout + result.stderr


def test_without_numpy(trained, monkeypatch):
    cal, _ = trained
    compass, reference = training_set()
    expected = cal.correct(compass[:50])
    monkeypatch.setattr(magcal, "_np", None)
    got = cal.correct(list(compass[:50]))
    assert isinstance(got, list) and got == list(expected)
    assert cal.correct(array("d", compass[:50])) == list(expected)
    assert cal.correct([]) == []
    with magcal.Calibrator(seed=11) as other:
        other.add_samples(list(compass), list(reference))
        assert len(other) == 720
        other.train()
        assert other.to_bytes() == cal.to_bytes()
        with pytest.raises(magcal.MagcalError) as e:
            other.correct([1.0, math.nan])
        assert e.value.status == magcal.STATUS_INVALID_ARGUMENT


def test_add_samples_equals_add_sample_one_by_one():
    compass, reference = training_set()
    with magcal.Calibrator(seed=3) as batch, magcal.Calibrator(seed=3) as one_by_one:
        batch.add_samples(compass, reference)
        for c, r in zip(compass, reference):
            one_by_one.add_sample(c, r)
        assert len(batch) == len(one_by_one) == 720
        assert batch.coverage() == one_by_one.coverage()
        assert batch.train() == one_by_one.train()
        assert batch.to_bytes() == one_by_one.to_bytes()


def test_add_samples_is_all_or_nothing():
    with magcal.Calibrator() as cal:
        cal.add_samples([1.0, 2.0], [3.0, 4.0])
        for bad in (math.nan, math.inf, -math.inf):
            with pytest.raises(magcal.MagcalError) as e:
                cal.add_samples([1.0, 2.0, 3.0], [1.0, bad, 3.0])
            assert e.value.status == magcal.STATUS_INVALID_ARGUMENT
            assert str(e.value)
            assert len(cal) == 2
            with pytest.raises(magcal.MagcalError):
                cal.add_samples(np.array([bad, 1.0]), np.array([1.0, 2.0]))
            assert len(cal) == 2
        with pytest.raises(ValueError):
            cal.add_samples([1.0, 2.0], [1.0])
        with pytest.raises(ValueError):
            cal.add_samples(np.zeros((2, 2)), np.zeros((2, 2)))
        with pytest.raises((TypeError, ValueError)):
            cal.add_samples(["a"], [1.0])
        assert len(cal) == 2
        # Any 1-D float-convertible input, no per-sample Python loop.
        cal.add_samples([], [])
        cal.add_samples(np.array([5.0]), (6,))
        cal.add_samples((float(i) for i in range(3)), range(3))
        cal.add_samples(np.arange(4, dtype=np.float32), np.arange(8)[::2])
        cal.add_samples(array("d", [1.0]), array("d", [2.0]))
        assert len(cal) == 11


def test_max_samples_window():
    with magcal.Calibrator(max_samples=100) as cal:
        compass, reference = training_set(150)
        cal.add_samples(compass, reference)
        assert len(cal) == 100
        for c, r in zip(compass[:20], reference[:20]):
            cal.add_sample(c, r)
        assert len(cal) == 100


def test_rejected_marks_the_disturbed_samples():
    compass, reference = training_set()
    compass = compass.copy()
    compass[300:340] += 15.0  # a disturbance over 20 degrees of the turn
    with magcal.Calibrator(seed=11) as cal:
        assert cal.rejected() == []
        cal.add_samples(compass, reference)
        assert cal.rejected() == [False] * 720  # not judged before training
        report = cal.train()
        flags = cal.rejected()
        assert len(flags) == 720 and sum(flags) == report.samples_rejected
        assert all(flags[300:340])
        assert sum(flags[:300]) + sum(flags[340:]) < 36
        cal.add_sample(10.0, 10.0)
        assert cal.rejected()[-1] is False and len(cal.rejected()) == 721


def test_coverage_and_clear_samples(trained):
    compass, reference = training_set()
    with magcal.Calibrator(seed=11) as cal:
        assert cal.coverage() == [0] * 36
        cal.add_samples(compass[:360], reference[:360])  # 0..180 degrees
        bins = cal.coverage()
        assert len(bins) == 36 and sum(bins) == len(cal) == 360
        assert bins[:18] == [20] * 18 and bins[18:] == [0] * 18
        cal.add_samples(compass[360:], reference[360:])
        assert cal.coverage() == [20] * 36
        cal.train()
        cal.clear_samples()
        assert len(cal) == 0 and cal.coverage() == [0] * 36
        # The model stays in use.
        assert cal.correct(100.0) == trained[0].correct(100.0)


def test_add_mag_sample_with_tilt():
    """Raw, tilted magnetometer readings of the distorted compass: the
    calibrator levels them (z down) and learns the heading correction."""
    rng = np.random.default_rng(2)
    with magcal.Calibrator(seed=4) as cal:
        for psi in np.arange(0, 360, 0.5):
            roll, pitch = rng.uniform(-20, 20, 2)
            m_level = _level_field(psi)
            mx, my, mz = _tilt(m_level, roll, pitch)
            cal.add_mag_sample(mx, my, mz, roll, pitch, psi)
        assert len(cal) == 720
        cal.train()
        truth = rng.uniform(0, 360, 200)
        # These readings carry no declination (it is in simulated_compass).
        compass = wrap360(simulated_compass(truth) - DECLINATION)
        err = angle_error(cal.correct(compass), truth)
        assert np.abs(err).max() < 0.5
        with pytest.raises(magcal.MagcalError) as e:
            cal.add_mag_sample(1, 0, 0, 0, 95, 0)  # pitch outside [-90, 90]
        assert e.value.status == magcal.STATUS_INVALID_ARGUMENT and str(e.value)
        with pytest.raises(magcal.MagcalError):
            cal.add_mag_sample(0, 0, 1, 0, 0, 0)  # no horizontal field
        assert len(cal) == 720


def test_add_mag_sample_with_the_references_stated_accuracy():
    """reference_accuracy= adds through magcal_add_mag_sample_with_accuracy:
    the samples train as before; beyond 15 degrees the reading is kept
    without its reference (the window grows, the referenced count does
    not); a negative accuracy is refused and adds nothing."""
    rng = np.random.default_rng(3)
    with magcal.Calibrator(seed=4) as cal:
        for psi in np.arange(0, 360, 0.5):
            roll, pitch = rng.uniform(-20, 20, 2)
            mx, my, mz = _tilt(_level_field(psi), roll, pitch)
            cal.add_mag_sample(mx, my, mz, roll, pitch, psi, reference_accuracy=0.5)
        cal.train()
        truth = rng.uniform(0, 360, 200)
        compass = wrap360(simulated_compass(truth) - DECLINATION)
        assert np.abs(angle_error(cal.correct(compass), truth)).max() < 0.5
        mx, my, mz = _tilt(_level_field(10.0), 0.0, 0.0)
        cal.add_mag_sample(mx, my, mz, 0.0, 0.0, 10.0, reference_accuracy=180.0)
        assert len(cal) == 721
        with pytest.raises(magcal.MagcalError) as e:
            cal.add_mag_sample(mx, my, mz, 0.0, 0.0, 10.0, reference_accuracy=-1.0)
        assert e.value.status == magcal.STATUS_INVALID_ARGUMENT
        assert "reference_accuracy_deg" in str(e.value)
        assert len(cal) == 721


def test_field_model_corrects_readings_where_the_hard_iron_outweighs_the_field():
    """Hard iron three times the horizontal field: the compass heading does
    not sweep the circle, heading models are refused, the field model
    calibrates the readings themselves."""
    rng = np.random.default_rng(3)

    def reading(psi_deg, roll, pitch):
        psi = math.radians(psi_deg)
        return _tilt((1.1 * math.cos(psi) + 2.5, -0.9 * math.sin(psi) - 1.7, 2.0), roll, pitch)

    heading = magcal.Calibrator(model="network")
    field = magcal.Calibrator(model="field")
    for psi in np.arange(0, 720, 0.75):
        roll, pitch = rng.uniform(-3, 3, 2)
        mx, my, mz = reading(psi, roll, pitch)
        for cal in (heading, field):
            cal.add_mag_sample(mx, my, mz, roll, pitch, psi % 360)
    with pytest.raises(magcal.MagcalError) as e:
        heading.train()
    assert e.value.status == magcal.STATUS_INSUFFICIENT_DATA
    assert "magcal_add_mag_sample" in str(e.value)
    report = field.train()
    assert report.model == magcal.Model.FIELD
    assert report.hard_iron[:2] == pytest.approx((2.5, -1.7), abs=0.01)
    assert report.field_strength == pytest.approx((1.1 * 0.9) ** 0.5, rel=0.01)
    assert report.field_variant == 2  # levelled with tilt terms: +-3 degrees
    with pytest.raises(magcal.MagcalError) as e:
        field.correct(100.0)
    assert "magcal_correct_mag" in str(e.value)
    truth = rng.uniform(0, 360, 300)
    tilts = rng.uniform(-3, 3, (300, 2))
    m = np.array([reading(t, r, p) for t, (r, p) in zip(truth, tilts)])
    batch = field.correct_mag(m[:, 0], m[:, 1], m[:, 2], tilts[:, 0], tilts[:, 1])
    assert isinstance(batch, np.ndarray) and batch.shape == (300,)
    assert np.abs(angle_error(batch, truth)).max() < 0.2
    one = field.correct_mag(*m[5], *tilts[5])
    assert isinstance(one, float) and one == batch[5]
    with pytest.raises(ValueError):
        field.correct_mag(m[:, 0], m[:5, 1], m[:, 2], tilts[:, 0], tilts[:, 1])
    bad = tilts[:, 1].copy()
    bad[9] = np.nan
    with pytest.raises(magcal.MagcalError) as e:
        field.correct_mag(m[:, 0], m[:, 1], m[:, 2], tilts[:, 0], bad)
    assert "reading 9" in str(e.value)
    heading.close()
    field.close()


def test_the_default_picks_the_field_model_and_field_samples_need_no_reference():
    """Field samples train the field model by default; readings without a
    reference calibrate to magnetic heading from their ellipse."""

    def reading(psi_deg):
        psi = math.radians(psi_deg)
        return (1.1 * math.cos(psi) + 2.5, -0.9 * math.sin(psi) - 1.7, 2.0)

    with magcal.Calibrator(model="auto") as auto, magcal.Calibrator() as free:
        for psi in np.arange(0, 360, 0.5):
            auto.add_mag_sample(*reading(psi), 0.0, 0.0, psi)
            free.add_field_sample(*reading(psi), 0.0, 0.0)
        assert auto.train().model == magcal.MODEL_FIELD
        report = free.train()
        assert report.model == magcal.MODEL_HARD_SOFT_IRON
        assert report.field_reference_free == 1 and report.field_coverage == 1.0
        assert report.hard_iron[:2] == pytest.approx((2.5, -1.7), abs=1e-6)
        truth = np.arange(0.25, 360, 5.0)
        m = np.array([reading(t) for t in truth])
        zeros = np.zeros(len(truth))
        err = angle_error(free.correct_mag(m[:, 0], m[:, 1], m[:, 2], zeros, zeros), truth)
        # One constant offset from true heading: no reference fixed it.
        assert np.ptp(err) < 1e-6
        # A heading with its accuracy; a reading off the field gets more.
        heading, accuracy = auto.correct_mag_with_accuracy(*reading(40.0), 0.0, 0.0)
        assert heading == auto.correct_mag(*reading(40.0), 0.0, 0.0)
        assert 0.0 < accuracy < 1.0
        mx, my, mz = reading(40.0)
        assert auto.correct_mag_with_accuracy(mx + 0.3, my, mz, 0.0, 0.0)[1] > 10 * accuracy
        with pytest.raises(magcal.MagcalError):
            auto.correct_mag_with_accuracy(math.nan, 0, 0, 0, 0)
        with pytest.raises(magcal.MagcalError) as e:
            free.add_field_sample(math.nan, 0, 0, 0, 0)
        assert e.value.status == magcal.STATUS_INVALID_ARGUMENT
        with pytest.raises(TypeError):
            free.add_field_sample("1", 0, 0, 0, 0)


def _level_field(psi_deg):
    """Levelled, distorted field whose compass heading is simulated_compass(psi) - declination."""
    psi = math.radians(psi_deg)
    return (SF[0] * math.cos(psi) + BIAS[0], -(SF[1] * math.sin(psi)) + BIAS[1], 0.4)


def _tilt(m_level, roll_deg, pitch_deg):
    """Body-frame field of a level field seen with roll and pitch (z down):
    the inverse of the levelling of eq. (1), m_level = Ry(pitch) Rx(roll) m_body."""
    p, r = math.radians(pitch_deg), math.radians(roll_deg)
    x, y, z = m_level
    # Ry(pitch)^T
    x, z = math.cos(p) * x - math.sin(p) * z, math.sin(p) * x + math.cos(p) * z
    # Rx(roll)^T
    y, z = math.cos(r) * y + math.sin(r) * z, -math.sin(r) * y + math.cos(r) * z
    return x, y, z


def test_compass_heading():
    assert magcal.compass_heading(1, 0, 0.5, 0, 0) == pytest.approx(0.0, abs=1e-12)
    assert magcal.compass_heading(0, -1, 0.5, 0, 0) == pytest.approx(90.0)
    assert magcal.compass_heading(-1, 0, 0.5, 0, 0) == pytest.approx(180.0)
    assert magcal.compass_heading(0, 1, 0.5, 0, 0) == pytest.approx(270.0)
    # Tilt compensation: the heading of a tilted sensor is the level one.
    for roll, pitch in [(10, 0), (0, 15), (-25, 30), (40, -60)]:
        body = _tilt((0.3, -0.3, 0.5), roll, pitch)
        assert magcal.compass_heading(*body, roll, pitch) == pytest.approx(45.0)
    for args in [(math.nan, 0, 0, 0, 0), (1, 0, 0, 0, 91), (0, 0, 1, 0, 0)]:
        with pytest.raises(magcal.MagcalError) as e:
            magcal.compass_heading(*args)
        assert e.value.status == magcal.STATUS_INVALID_ARGUMENT and str(e.value)


# --- configuration -----------------------------------------------------------


def test_every_config_keyword():
    compass, reference = training_set(360)
    kwargs = dict(
        hidden_neurons=6,
        seed=2**64 - 1,
        max_samples=5000,
        restarts=2,
        max_iterations=50,
        weight_decay=0.5,
        max_gap_deg=30,
        robust=False,
        model="network",
        harmonic_order=3,
    )
    with magcal.Calibrator(**kwargs) as cal:
        cal.add_samples(compass, reference)
        report = cal.train()
        assert report.samples_used == 360 and report.samples_rejected == 0
    # The paper's network (scalar input) breaks at the 0/360 seam: its
    # robust loss rejects the seam's samples, so it is trained plainly.
    for model in ["network", "harmonic", "paper_network", "HARMONIC", magcal.MODEL_HARMONIC, 1, magcal.Model.PAPER_NETWORK]:
        with magcal.Calibrator(model=model, seed=1, robust=False) as cal:
            cal.add_samples(compass, reference)
            cal.train()


def test_config_defaults_are_kept():
    compass, reference = training_set()
    with magcal.Calibrator() as a, magcal.Calibrator(
        hidden_neurons=12, max_samples=10000, restarts=2, max_iterations=100,
        weight_decay=1.0, max_gap_deg=45.0, robust=True, model="auto", harmonic_order=4,
    ) as b:
        for cal in (a, b):
            cal.add_samples(compass, reference)
            cal.train()
        assert a.to_bytes() == b.to_bytes()


def test_harmonic_model_needs_fewer_samples():
    compass, reference = training_set(36)
    with magcal.Calibrator() as net:
        net.add_samples(compass, reference)
        with pytest.raises(magcal.MagcalError) as e:
            net.train()
        assert e.value.status == magcal.STATUS_INSUFFICIENT_DATA
    with magcal.Calibrator(model="harmonic", harmonic_order=8) as harm:
        harm.add_samples(compass, reference)
        harm.train()
        truth = np.linspace(0, 359, 500)
        assert np.abs(angle_error(harm.correct(simulated_compass(truth)), truth)).max() < 0.5


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(hidden_neurons=0),
        dict(hidden_neurons=65),
        dict(hidden_neurons=2**32 + 12),  # ctypes would wrap it to 12
        dict(hidden_neurons=-1),
        dict(seed=-1),
        dict(seed=2**64),
        dict(max_samples=0),
        dict(restarts=0),
        dict(max_iterations=0),
        dict(weight_decay=-1.0),
        dict(weight_decay=math.nan),
        dict(max_gap_deg=0.0),
        dict(max_gap_deg=181.0),
        dict(robust=2),
        dict(model="bogus"),
        dict(model=7),
        dict(harmonic_order=0),
        dict(harmonic_order=33),
    ],
)
def test_invalid_config_values(kwargs):
    with pytest.raises(magcal.MagcalError) as e:
        magcal.Calibrator(**kwargs)
    assert e.value.status == magcal.STATUS_INVALID_ARGUMENT
    assert e.value.status_name == "MAGCAL_STATUS_INVALID_ARGUMENT"
    assert str(e.value)


def test_config_type_errors():
    with pytest.raises(TypeError):
        magcal.Calibrator(hidden_neurons="12")
    with pytest.raises(TypeError):
        magcal.Calibrator(hidden_neurons=12.0)
    with pytest.raises(TypeError):
        magcal.Calibrator(weight_decay="1")
    with pytest.raises(TypeError):
        magcal.Calibrator(hiden_neurons=12)  # misspelt
    with pytest.raises(TypeError):
        magcal.Calibrator(12)  # keywords only


# --- errors ------------------------------------------------------------------


def _raises(status, func, *args):
    with pytest.raises(magcal.MagcalError) as e:
        func(*args)
    err = e.value
    assert err.status == status and isinstance(err.status, int)
    assert err.status_name == "MAGCAL_STATUS_" + magcal.Status(status).name
    assert str(err) and str(err) == err.message
    assert "MagcalError" in repr(err)
    return err


def test_errors(trained, tmp_path):
    cal, _ = trained
    with magcal.Calibrator() as fresh:
        err = _raises(magcal.STATUS_INVALID_ARGUMENT, fresh.add_sample, math.nan, 1.0)
        assert "finite" in str(err) or "NaN" in str(err)
        _raises(magcal.STATUS_INVALID_ARGUMENT, fresh.add_sample, 1.0, math.inf)
        assert len(fresh) == 0
        err = _raises(magcal.STATUS_NOT_TRAINED, fresh.correct, 10.0)
        assert "train" in str(err)
        _raises(magcal.STATUS_NOT_TRAINED, fresh.correct, [10.0, 20.0])
        _raises(magcal.STATUS_NOT_TRAINED, lambda: fresh.report)
        _raises(magcal.STATUS_NOT_TRAINED, fresh.save, tmp_path / "m.json")
        _raises(magcal.STATUS_NOT_TRAINED, fresh.to_bytes)
        assert not fresh.is_trained
        for c, r in zip(*training_set(5)):
            fresh.add_sample(c, r)
        err = _raises(magcal.STATUS_INSUFFICIENT_DATA, fresh.train)
        assert "sample" in str(err)
    assert cal.is_trained
    _raises(magcal.STATUS_INVALID_ARGUMENT, cal.correct, math.nan)
    _raises(magcal.STATUS_INVALID_ARGUMENT, cal.correct, np.array([1.0, math.nan]))
    err = _raises(magcal.STATUS_IO, magcal.Calibrator.load, tmp_path / "missing.json")
    assert "missing.json" in str(err)
    _raises(magcal.STATUS_FORMAT, magcal.Calibrator.from_bytes, b"junk")
    _raises(magcal.STATUS_FORMAT, magcal.Calibrator.from_bytes, b"")
    (tmp_path / "junk.json").write_bytes(b"{}")
    _raises(magcal.STATUS_FORMAT, magcal.Calibrator.load, tmp_path / "junk.json")
    _raises(magcal.STATUS_INVALID_ARGUMENT, cal.save, "")
    _raises(magcal.STATUS_INVALID_ARGUMENT, cal.save, str(tmp_path / "a\0b.json"))
    _raises(magcal.STATUS_IO, cal.save, tmp_path / "no" / "such" / "dir.json")
    # A failed training keeps the previous model.
    before = cal.correct(123.0)
    with pytest.raises(magcal.MagcalError):
        magcal.Calibrator().train()
    assert cal.correct(123.0) == before


def test_error_message_is_this_calls(trained):
    cal, _ = trained
    try:
        cal.correct(math.inf)
    except magcal.MagcalError as e:
        first = str(e)
    cal.correct(1.0)  # a success clears the library's message...
    assert _ffi.last_error_message() == ""
    assert "finite" in first or "inf" in first.lower()  # ...but the error kept it


def test_error_pickles():
    err = magcal.MagcalError(magcal.STATUS_IO, "disk on fire")
    back = pickle.loads(pickle.dumps(err))
    assert (back.status, back.status_name, str(back)) == (6, "MAGCAL_STATUS_IO", "disk on fire")
    unknown = magcal.MagcalError(1234, "")
    assert unknown.status == 1234 and unknown.status_name == "MAGCAL_STATUS_UNKNOWN"


# --- persistence -------------------------------------------------------------


def _grid():
    return np.linspace(0, 360, 3601)


def test_save_load_round_trip(trained, tmp_path):
    cal, report = trained
    expected = cal.correct(_grid())
    as_str = str(tmp_path / "model-str.json")
    as_path = tmp_path / "model-path.json"
    as_bytes = os.fsencode(tmp_path / "model-bytes.json")
    unicode = tmp_path / "kompaß-模型.json"
    cal.save(as_str)
    cal.save(as_path)
    cal.save(as_bytes)
    cal.save(unicode)
    contents = {pathlib.Path(os.fsdecode(p)).read_bytes() for p in (as_str, as_path, as_bytes, unicode)}
    assert len(contents) == 1 and contents == {cal.to_bytes()}
    for path in (as_str, as_path, as_bytes, unicode):
        loaded = magcal.Calibrator.load(path)
        assert isinstance(loaded, magcal.Calibrator)
        assert np.array_equal(loaded.correct(_grid()), expected)  # bit-identical
        assert loaded.report == report
        assert len(loaded) == 0
        loaded.close()
    # Saving over an existing file replaces it.
    cal.save(as_path)
    assert as_path.read_bytes() == cal.to_bytes()


def test_to_bytes_from_bytes(trained):
    cal, report = trained
    blob = cal.to_bytes()
    assert isinstance(blob, bytes) and blob.startswith(b"{") and b"magcal-model" in blob
    for data in (blob, bytearray(blob), memoryview(blob)):
        with magcal.Calibrator.from_bytes(data) as back:
            assert np.array_equal(back.correct(_grid()), cal.correct(_grid()))
            assert back.report == report
            assert back.to_bytes() == blob
    with pytest.raises(TypeError):
        magcal.Calibrator.from_bytes(blob.decode())


def test_export_c(trained, tmp_path):
    cal, report = trained
    path = tmp_path / "compass.h"
    cal.export_c(path)
    text = path.read_text()
    assert "static inline compass_real compass_correct(compass_real compass_deg)" in text
    assert f"{report.samples_used} samples used" in text
    cal.export_c(str(tmp_path / "other.h"), prefix="nav")
    assert "nav_correct_mag(" in (tmp_path / "other.h").read_text()
    with pytest.raises(magcal.MagcalError, match="C identifier"):
        cal.export_c(tmp_path / "9lives.h")
    with magcal.Calibrator() as untrained:
        with pytest.raises(magcal.MagcalError):
            untrained.export_c(tmp_path / "none.h")


def test_retrain_after_load(trained):
    cal, _ = trained
    compass, reference = training_set()
    with magcal.Calibrator.from_bytes(cal.to_bytes()) as loaded:
        loaded.add_samples(compass, reference)
        assert len(loaded) == 720
        loaded.train()
        assert loaded.is_trained


# --- lifetime ----------------------------------------------------------------


def test_close_is_idempotent_and_use_after_close_raises(tmp_path):
    cal = magcal.Calibrator()
    assert not cal.closed
    cal.close()
    cal.close()
    assert cal.closed
    assert "closed" in repr(cal)
    calls = [
        lambda: cal.add_sample(1, 2),
        lambda: cal.add_samples([1.0], [2.0]),
        lambda: cal.add_mag_sample(1, 0, 0, 0, 0, 0),
        lambda: cal.clear_samples(),
        lambda: len(cal),
        lambda: cal.coverage(),
        lambda: cal.train(),
        lambda: cal.report,
        lambda: cal.is_trained,
        lambda: cal.correct(1.0),
        lambda: cal.correct([1.0]),
        lambda: cal.save(tmp_path / "x.json"),
        lambda: cal.to_bytes(),
    ]
    for call in calls:
        with pytest.raises(magcal.MagcalError) as e:
            call()
        assert e.value.status == magcal.STATUS_NULL_POINTER
        assert "closed" in str(e.value)
    with pytest.raises(magcal.MagcalError):
        with cal:
            pass


def test_with_and_len():
    with magcal.Calibrator() as cal:
        assert len(cal) == 0
        cal.add_sample(10, 20)
        cal.add_sample(370, -340)  # wrapped: any finite degrees
        assert len(cal) == 2
        assert repr(cal) == "<magcal_nn.Calibrator 2 samples, untrained>"
    assert cal.closed
    # The block's exception propagates and the calibrator is closed.
    with pytest.raises(ZeroDivisionError):
        with magcal.Calibrator() as other:
            1 / 0
    assert other.closed


def test_garbage_collection_frees():
    for _ in range(200):
        cal = magcal.Calibrator()
        cal.add_sample(1, 2)
        del cal
    gc.collect()


def test_cannot_pickle(trained):
    with pytest.raises(TypeError, match="to_bytes"):
        pickle.dumps(trained[0])


def test_threads_share_a_calibrator(trained):
    """Parallel readers and a writer on one handle: serialised as the C API
    requires, with the same answers as alone."""
    cal = magcal.Calibrator.from_bytes(trained[0].to_bytes())
    grid = _grid()
    expected = cal.correct(grid)
    failures = []

    def reader():
        for _ in range(50):
            if not np.array_equal(cal.correct(grid), expected):
                failures.append("mismatch")

    def scalar_reader():
        # correct(float) takes the lock's reader path spelled out inline.
        for k in range(5000):
            i = k % len(grid)
            if cal.correct(float(grid[i])) != expected[i]:
                failures.append(f"scalar mismatch at {grid[i]}")

    def writer():
        for i in range(2000):
            cal.add_sample(i % 360, i % 360)

    threads = (
        [threading.Thread(target=reader) for _ in range(3)]
        + [threading.Thread(target=scalar_reader) for _ in range(2)]
        + [threading.Thread(target=writer)]
    )
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not failures
    assert len(cal) == 2000
    # close() waits for calls in flight; afterwards calls raise.
    outcomes = []

    def reader_until_closed():
        try:
            for k in range(200):
                outcomes.append(np.array_equal(cal.correct(grid), expected))
                outcomes.append(bool(cal.correct(float(grid[k % len(grid)])) == expected[k % len(grid)]))
        except magcal.MagcalError as e:
            outcomes.append(e.status)

    closer = threading.Thread(target=cal.close)
    reading = threading.Thread(target=reader_until_closed)
    reading.start()
    closer.start()
    reading.join()
    closer.join()
    assert cal.closed
    assert all(o is True for o in outcomes[:-1])
    assert outcomes[-1] in (True, magcal.STATUS_NULL_POINTER)


def test_keep_per_sector_keeps_an_old_turn_for_a_field_fit():
    def trained(keep):
        with magcal.Calibrator(keep_per_sector=keep, max_samples=100) as cal:
            for k in range(400):
                h = k * 0.9
                r = math.radians(h)
                cal.add_mag_sample(50.0 + 20.0 * math.cos(r), -20.0 * math.sin(r), 45.0,
                                   0.0, 0.0, h)
            assert len(cal) == 100
            try:
                cal.train()
                return True
            except magcal.MagcalError as e:
                assert "determine the hard and soft iron" in str(e)
                return False

    # The window's last 100 samples cover 90 degrees: refused alone, and
    # trained with the turn's older samples kept by heading.
    assert not trained(0)
    assert trained(30)
    with pytest.raises(magcal.MagcalError, match="keep_per_sector"):
        magcal.Calibrator(keep_per_sector=100_001)


def _car_with_current(n=720, per_amp=(0.004, -0.002, 0.003)):
    """A level car whose reading follows a current (amps), numpy arrays."""
    k = np.arange(n)
    truth = 0.5 * k
    amps = 40.0 + 35.0 * np.sin(0.37 * k) + 20.0 * np.cos(0.011 * k)
    psi = np.radians(truth + 14.0)
    mx = 1.1 * np.cos(psi) + 0.1 * np.sin(psi) + 2.4 + per_amp[0] * amps
    my = -0.9 * np.sin(psi) + 0.05 * np.cos(psi) - 1.8 + per_amp[1] * amps
    mz = np.full(n, 2.9) + per_amp[2] * amps
    return mx, my, mz, truth, amps


def test_aux_inputs_fit_an_offset_per_amp_and_correct_with_it():
    mx, my, mz, truth, amps = _car_with_current()
    zeros = np.zeros_like(mx)
    with magcal.Calibrator(aux_inputs=1) as cal:
        # All or nothing, the bad element's index named.
        bad = amps.copy()
        bad[7] = np.nan
        with pytest.raises(magcal.MagcalError, match="sample 7"):
            cal.add_mag_samples_aux(mx, my, mz, zeros, zeros, truth, bad)
        assert len(cal) == 0
        with pytest.raises(magcal.MagcalError, match="n_aux"):
            cal.add_mag_samples_aux(mx, my, mz, zeros, zeros, truth, np.stack([amps, amps], 1))
        with pytest.raises(magcal.MagcalError, match="auxiliary inputs"):
            cal.add_mag_sample(mx[0], my[0], mz[0], 0.0, 0.0, truth[0])
        cal.add_mag_samples_aux(mx, my, mz, zeros, zeros, truth, amps.reshape(-1, 1))
        assert len(cal) == len(mx)
        report = cal.train()
        assert report.aux_inputs == 1 and report.aux_state[:2] == (1, 0)
        assert abs(report.aux_per_unit[0] - 0.004) < 2e-4
        assert abs(report.aux_per_unit[1] + 0.002) < 2e-4
        assert report.aux_heading_error_deg[0] > 1.0
        # Arrays in, an array out; one reading, a float.
        headings = cal.correct_mag_aux(mx, my, mz, zeros, zeros, amps)
        errors = (headings - truth + 180.0) % 360.0 - 180.0
        assert np.abs(errors).max() < 0.5
        one = cal.correct_mag_aux(mx[5], my[5], mz[5], 0.0, 0.0, [amps[5]])
        assert one == headings[5]
        h, acc = cal.correct_mag_with_accuracy_aux(mx[5], my[5], mz[5], 0.0, 0.0, [amps[5]])
        assert h == one and 0.0 < acc < 2.0
        with pytest.raises(magcal.MagcalError, match="takes 1"):
            cal.correct_mag_aux(mx[5], my[5], mz[5], 0.0, 0.0, [])


def test_batch_adds_of_field_samples_are_all_or_nothing():
    mx, my, mz, truth, _ = _car_with_current(per_amp=(0.0, 0.0, 0.0))
    zeros = np.zeros_like(mx)
    with magcal.Calibrator() as cal:
        pitch = zeros.copy()
        pitch[3] = 95.0
        with pytest.raises(magcal.MagcalError, match="sample 3"):
            cal.add_field_samples(mx, my, mz, zeros, pitch)
        assert len(cal) == 0
        with pytest.raises(ValueError, match="reference"):
            cal.add_mag_samples(mx, my, mz, zeros, zeros, truth[:-1])
        cal.add_mag_samples(list(mx), list(my), list(mz), list(zeros), list(zeros), list(truth))
        cal.add_field_samples(mx, my, mz, zeros, zeros)
        assert len(cal) == 2 * len(mx)
    with magcal.Calibrator() as one_by_one, magcal.Calibrator() as batched:
        for i in range(len(mx)):
            one_by_one.add_mag_sample(mx[i], my[i], mz[i], 0.0, 0.0, truth[i])
        batched.add_mag_samples(mx, my, mz, zeros, zeros, truth)
        assert one_by_one.train() == batched.train()
        assert np.array_equal(
            one_by_one.correct_mag(mx, my, mz, zeros, zeros),
            batched.correct_mag_aux(mx, my, mz, zeros, zeros, np.zeros((len(mx), 0))),
        )
