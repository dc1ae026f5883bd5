"""examples/python/fleet_dask.py on a local Dask cluster of two worker
processes, run as a user would (skipped outside the repository, or where
Dask is not installed: the test venv of tests/python_bindings.rs installs
it, so CI runs this)."""

import importlib.util
import json
import math
import pathlib
import subprocess
import sys

import pytest

import magcal_nn as magcal

EXAMPLE = pathlib.Path(__file__).resolve().parents[3] / "examples" / "python" / "fleet_dask.py"

pytestmark = [
    pytest.mark.skipif(not EXAMPLE.is_file(), reason="needs the repository's examples"),
    pytest.mark.skipif(
        importlib.util.find_spec("distributed") is None,
        reason='needs Dask: pip install "dask[distributed]"',
    ),
]


def example_module():
    spec = importlib.util.spec_from_file_location("fleet_dask", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("fleet_dask", module)  # its dataclass looks itself up
    spec.loader.exec_module(module)
    return module


def wrap180(deg):
    return (deg + 180.0) % 360.0 - 180.0


def test_a_demo_fleet_calibrates_on_a_local_cluster(tmp_path):
    logs, out = tmp_path / "logs", tmp_path / "out"
    result = subprocess.run(
        [sys.executable, str(EXAMPLE), "--demo", str(logs), str(out),
         "--vehicles", "6", "--workers", "2"],
        capture_output=True, text=True, timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "6 calibrated, 3 failed" in result.stdout, result.stdout

    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["calibrated"]) == [f"car-{i:03d}" for i in range(6)]
    # The failures come back with their reasons, each of its own kind.
    failed = summary["failed"]
    assert sorted(failed) == ["broken-file", "cut-short", "straight-road"], failed
    assert failed["broken-file"]["status"] == "UNREADABLE"
    assert "broken-file.csv:3" in failed["broken-file"]["reason"]
    assert failed["cut-short"]["status"] == "INSUFFICIENT_DATA"
    assert failed["straight-road"]["status"] == "INSUFFICIENT_DATA"
    assert "turn through more headings" in failed["straight-road"]["reason"], failed

    # Each model, made in a worker process and carried back as bytes,
    # corrects its own car's fresh readings.
    fleet = example_module()
    for i in range(6):
        vehicle = f"car-{i:03d}"
        report = summary["calibrated"][vehicle]
        assert report["model"] == "field" and report["samples_used"] == 720, report
        assert report["cv_rms_deg"] < 1.5, report
        car = fleet.SimulatedCar(i)
        with magcal.Calibrator.load(out / f"{vehicle}.json") as cal:
            errors = [
                wrap180(cal.correct_mag(*car.reading(h, noise=0.0), 0.0, 0.0) - h)
                for h in range(0, 360, 15)
            ]
        rms = math.sqrt(sum(e * e for e in errors) / len(errors))
        assert rms < 1.0, (vehicle, errors)


def test_a_task_returns_a_failure_instead_of_raising(tmp_path):
    fleet = example_module()
    missing = fleet.calibrate_log(str(tmp_path / "no-such-car.csv"))
    assert missing["ok"] is False and missing["status"] == "UNREADABLE"
    assert missing["vehicle"] == "no-such-car"
    logs = fleet.write_demo_fleet(tmp_path / "logs", 1)
    ok = fleet.calibrate_log(str(logs[0]))
    assert ok["ok"] is True and ok["report"]["model"] == "field"
    with magcal.Calibrator.from_bytes(ok["model"]) as cal:
        assert cal.report.samples_used == 720
