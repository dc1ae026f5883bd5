#!/usr/bin/env python3
"""Calibrate a fleet's logs at once on Dask: one task per vehicle's log.

    python examples/python/fleet_dask.py LOG_DIR OUT_DIR [--workers N] [--scheduler ADDRESS]
    python examples/python/fleet_dask.py --demo LOG_DIR OUT_DIR [--vehicles N] [--workers N]

Each log is one vehicle's CSV of magnetometer readings with GNSS course,
``<vehicle>.csv`` with a header naming the columns ``mx, my, mz, roll_deg,
pitch_deg, course_deg`` (other columns are ignored; add the course only
while it is good). ``--demo`` first writes a simulated fleet into LOG_DIR:
cars with their own hard and soft iron, and three logs that cannot
calibrate (a straight road, a log cut short, a broken file).

Each task trains one :class:`magcal_nn.Calibrator` on one log and returns
plain data: the model as bytes (``Calibrator.to_bytes``, which
``Calibrator.from_bytes`` loads in any process) with its report, or the
failure with its reason. A refusal is a result, not an exception, so one
bad log never stops the fleet. OUT_DIR gets ``<vehicle>.json`` for each
calibrated vehicle (the model file, as ``Calibrator.load`` reads it) and
``summary.json`` (every report and every failure).

Without ``--scheduler`` the script starts a local cluster of ``--workers``
processes (one thread each); with it, it submits to that cluster's
scheduler, whose workers need ``magcal-nn`` installed. magcal needs no
engine of its own for this: a calibrator is a plain object, its training
one thread, seeded and deterministic, and a model crosses processes as
bytes.

Needs magcal-nn (pip install ./bindings/python) and Dask
(pip install "dask[distributed]").
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import math
import pathlib
import random
import sys
from typing import Any

import magcal_nn as magcal

COLUMNS = ("mx", "my", "mz", "roll_deg", "pitch_deg", "course_deg")


# --- one task: one vehicle's log ----------------------------------------------


def read_log(path: pathlib.Path) -> list[tuple[float, ...]]:
    """The rows of a log, each ``(mx, my, mz, roll_deg, pitch_deg, course_deg)``.

    Raises ``ValueError`` naming the file and line of a missing column or a
    value that is not a number.
    """
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        missing = [c for c in COLUMNS if c not in (reader.fieldnames or [])]
        if missing:
            raise ValueError(f"{path.name}: no column {', '.join(missing)}")
        rows = []
        for line, row in enumerate(reader, start=2):
            try:
                rows.append(tuple(float(row[c]) for c in COLUMNS))
            except (TypeError, ValueError):
                raise ValueError(f"{path.name}:{line}: not a number in {row}") from None
    return rows


def calibrate_log(path: str) -> dict[str, Any]:
    """Trains one vehicle's calibrator on its log (the task each worker runs).

    Returns ``{"vehicle", "ok": True, "model": bytes, "report": dict}`` or,
    where the log cannot be read or training refuses,
    ``{"vehicle", "ok": False, "status": str, "reason": str}``: never raises
    for a bad log.
    """
    log = pathlib.Path(path)
    vehicle = log.stem
    try:
        rows = read_log(log)
    except (OSError, ValueError) as e:
        return {"vehicle": vehicle, "ok": False, "status": "UNREADABLE", "reason": str(e)}
    try:
        with magcal.Calibrator() as cal:
            for mx, my, mz, roll, pitch, course in rows:
                cal.add_mag_sample(mx, my, mz, roll, pitch, course)
            report = cal.train()
            model = cal.to_bytes()
    except magcal.MagcalError as e:
        return {"vehicle": vehicle, "ok": False, "status": e.status.name, "reason": str(e)}
    summary = dataclasses.asdict(report)
    summary["model"] = report.model.name.lower()
    return {"vehicle": vehicle, "ok": True, "model": model, "report": summary}


# --- the fleet ------------------------------------------------------------------


def calibrate_fleet(client: Any, logs: list[pathlib.Path]) -> list[dict[str, Any]]:
    """One task per log on the Dask ``client``; the results in the logs' order."""
    futures = client.map(calibrate_log, [str(p) for p in logs], pure=False)
    results: list[dict[str, Any]] = client.gather(futures)
    return results


def write_results(results: list[dict[str, Any]], out_dir: pathlib.Path) -> dict[str, Any]:
    """Each model to ``OUT_DIR/<vehicle>.json``; the reports and failures to
    ``OUT_DIR/summary.json``, which is returned."""
    out_dir.mkdir(parents=True, exist_ok=True)
    calibrated, failed = {}, {}
    for r in results:
        if r["ok"]:
            (out_dir / f"{r['vehicle']}.json").write_bytes(r["model"])
            calibrated[r["vehicle"]] = r["report"]
        else:
            failed[r["vehicle"]] = {"status": r["status"], "reason": r["reason"]}
    summary = {"calibrated": calibrated, "failed": failed}
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
    return summary


# --- a simulated fleet ------------------------------------------------------------


@dataclasses.dataclass
class SimulatedCar:
    """A level car's magnetometer (x forward, y right, z down, uT): hard iron
    larger than the Earth's horizontal field (20 uT), some soft iron, noise."""

    seed: int

    def __post_init__(self) -> None:
        rng = random.Random(self.seed)
        self.declination = rng.uniform(-15.0, 15.0)
        self.hard_iron = (rng.uniform(-40, 40), rng.uniform(-40, 40), rng.uniform(30, 60))
        self.soft_iron = [[1.0 + rng.uniform(-0.1, 0.1), rng.uniform(-0.05, 0.05)],
                          [rng.uniform(-0.05, 0.05), 1.0 + rng.uniform(-0.1, 0.1)]]
        self._noise = random.Random(self.seed + 1_000_000)

    def reading(self, heading_deg: float, noise: float = 0.2) -> tuple[float, float, float]:
        """The magnetometer at true heading ``heading_deg``."""
        magnetic = math.radians(heading_deg + self.declination)
        north, east = 20.0 * math.cos(magnetic), -20.0 * math.sin(magnetic)
        (a, b), (c, d) = self.soft_iron
        bx, by, bz = self.hard_iron
        n = lambda: self._noise.gauss(0.0, noise)  # noqa: E731
        return a * north + b * east + bx + n(), c * north + d * east + by + n(), bz + n()


def write_demo_fleet(log_dir: pathlib.Path, vehicles: int) -> list[pathlib.Path]:
    """``vehicles`` cars driving circles (720 one-degree steps, course noise
    0.5 deg), then three logs that cannot calibrate; returns their paths."""
    log_dir.mkdir(parents=True, exist_ok=True)
    course_noise = random.Random(7)

    def write(name: str, car: SimulatedCar, headings: list[float]) -> pathlib.Path:
        path = log_dir / f"{name}.csv"
        with open(path, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(COLUMNS)
            for h in headings:
                course = (h + course_noise.gauss(0.0, 0.5)) % 360.0
                w.writerow([f"{v:.4f}" for v in (*car.reading(h), 0.0, 0.0, course)])
        return path

    logs = [write(f"car-{i:03d}", SimulatedCar(i), [i % 360.0 for i in range(720)])
            for i in range(vehicles)]
    # A straight road: 20 degrees of heading, no turn to calibrate on.
    logs.append(write("straight-road", SimulatedCar(900), [80.0 + 0.02 * i for i in range(1000)]))
    # A log cut short: a dozen readings.
    logs.append(write("cut-short", SimulatedCar(901), [30.0 * i for i in range(12)]))
    broken = log_dir / "broken-file.csv"
    broken.write_text(",".join(COLUMNS) + "\n1,2,3,0,0,10\n4,5,oops,0,0,20\n")
    logs.append(broken)
    return logs


# --- command line -----------------------------------------------------------------


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("log_dir", type=pathlib.Path, help="a directory of <vehicle>.csv logs")
    parser.add_argument("out_dir", type=pathlib.Path, help="where the models and summary.json go")
    parser.add_argument("--demo", action="store_true", help="first write a simulated fleet to LOG_DIR")
    parser.add_argument("--vehicles", type=int, default=12, help="cars in the demo fleet (12)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (2)")
    parser.add_argument("--scheduler", help="address of a running Dask scheduler")
    args = parser.parse_args(argv)

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        sys.exit('needs Dask: pip install "dask[distributed]"')

    logs = write_demo_fleet(args.log_dir, args.vehicles) if args.demo else sorted(
        args.log_dir.glob("*.csv"))
    if not logs:
        sys.exit(f"no *.csv logs in {args.log_dir}")
    if args.scheduler:
        with Client(args.scheduler) as client:
            results = calibrate_fleet(client, logs)
    else:
        with LocalCluster(n_workers=args.workers, threads_per_worker=1,
                          dashboard_address=None) as cluster, Client(cluster) as client:
            results = calibrate_fleet(client, logs)
    summary = write_results(results, args.out_dir)

    for vehicle, report in summary["calibrated"].items():
        print(f"{vehicle:16s} {report['model']:8s} expected error {report['cv_rms_deg']:5.2f} deg, "
              f"{report['samples_rejected']} of {report['samples_used']} samples rejected")
    for vehicle, failure in summary["failed"].items():
        print(f"{vehicle:16s} failed   {failure['status']}: {failure['reason']}")
    print(f"{len(summary['calibrated'])} calibrated, {len(summary['failed'])} failed; "
          f"models and summary.json in {args.out_dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
