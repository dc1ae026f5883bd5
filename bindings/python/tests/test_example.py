"""examples/python/calibrate_csv.py, run as a user would (skipped outside the
repository)."""

import importlib.util
import pathlib
import re
import subprocess
import sys

import pytest

import magcal_nn as magcal

EXAMPLE = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "calibrate_csv.py"

pytestmark = pytest.mark.skipif(not EXAMPLE.is_file(), reason="needs the repository's examples")


def run(*args, cwd):
    result = subprocess.run(
        [sys.executable, str(EXAMPLE), *args], cwd=cwd, capture_output=True, text=True, timeout=120
    )
    return result


def test_demo_trains_reports_and_saves(tmp_path):
    plot = importlib.util.find_spec("matplotlib") is not None
    args = ["--demo", "demo.csv", "demo.png", "--save", "model.json"]
    result = run(*args, *([] if plot else ["--no-plot"]), cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    out = result.stdout
    for field in ("samples_used", "samples_rejected", "cv_rms_deg", "offset_deg"):
        assert field in out, out
    assert int(re.search(r"samples_used\s+(\d+)", out).group(1)) == 960
    # The simulated disturbance is found and rejected.
    rejected = int(re.search(r"samples_rejected\s+(\d+)", out).group(1))
    assert rejected >= 20
    # The error without them is printed, over exactly the rejected samples.
    assert f"without the {rejected} samples rejected as disturbed" in out, out
    assert (tmp_path / "demo.csv").read_text().startswith("compass_deg,reference_deg\n")
    with magcal.Calibrator.load(tmp_path / "model.json") as cal:
        assert cal.report.samples_used == 960
    if plot:
        png = (tmp_path / "demo.png").read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 10000


def test_csv_forms(tmp_path):
    spec = importlib.util.spec_from_file_location("calibrate_csv", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    plain = tmp_path / "plain.csv"
    plain.write_text("# a comment\n10.5,20\n\n30,40.25\n")
    assert example.read_pairs(plain) == ([10.5, 30.0], [20.0, 40.25])
    swapped = tmp_path / "swapped.csv"
    swapped.write_text("time,reference_deg,Compass_Deg\n0,20,10.5\n1,40.25,30\n")
    assert example.read_pairs(swapped) == ([10.5, 30.0], [20.0, 40.25])
    bad = tmp_path / "bad.csv"
    bad.write_text("compass_deg,reference_deg\n1,2\n3,oops\n")
    with pytest.raises(SystemExit, match=r"bad.csv:3"):
        example.read_pairs(bad)


def test_too_few_samples_fails_cleanly(tmp_path):
    (tmp_path / "tiny.csv").write_text("10,20\n30,40\n")
    result = run("tiny.csv", "--no-plot", cwd=tmp_path)
    assert result.returncode == 1
    assert "MAGCAL_STATUS_INSUFFICIENT_DATA" in result.stderr


BENCHMARK = EXAMPLE.parent / "benchmark.py"


def test_benchmark_runs_quick(tmp_path):
    """examples/python/benchmark.py --quick: it runs and every figure is a
    positive time (no test asserts a speed)."""
    result = subprocess.run(
        [sys.executable, str(BENCHMARK), "--quick"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    lines = result.stdout.splitlines()
    assert lines[-1] == "benchmark done", result.stdout
    figures = [line for line in lines if line.endswith(" runs)")]
    assert len(figures) == 5, result.stdout
    for line in figures:
        median = float(line.split("  (min")[0].split()[-2])
        assert median > 0.0, line
    for what in ("Calibrator.correct(float)", "bare ctypes", "n = 1024"):
        assert what in result.stdout, result.stdout
