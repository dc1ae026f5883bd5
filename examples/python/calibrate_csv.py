#!/usr/bin/env python3
"""Calibrate a compass from a CSV of heading pairs and plot the calibration.

    python examples/python/calibrate_csv.py samples.csv [calibration.png]
    python examples/python/calibrate_csv.py --demo      [demo.csv [demo.png]]

The CSV has two columns, compass_deg and reference_deg (the compass heading
and a reference heading from GPS/INS, degrees), with an optional header
line naming them (then in any order, other columns ignored); blank lines
and lines starting with '#' are skipped. The script trains a magcal
calibrator on the pairs, prints its report, and plots the calibration curve
(corrected heading against compass heading, with the training samples) and
the deviation curve (correction against compass heading) into a PNG.

--demo first writes a CSV of a simulated compass (hard and soft iron,
declination, heading noise, one magnetically disturbed stretch) and then
calibrates on it, as above.

Needs the magcal-nn package (pip install ./bindings/python) and, unless
--no-plot is given, matplotlib (pip install matplotlib).
"""

import argparse
import csv
import math
import random
import sys

import magcal_nn as magcal

COLUMNS = ("compass_deg", "reference_deg")


def wrap180(deg):
    return (deg + 180.0) % 360.0 - 180.0


# --- input -------------------------------------------------------------------


def _number(text):
    try:
        value = float(text)
    except ValueError:
        return None
    return value


def read_pairs(path):
    """(compass, reference) lists from the CSV at ``path``."""
    compass, reference = [], []
    columns = None  # (compass index, reference index), from a header or (0, 1)
    with open(path, newline="", encoding="utf-8") as f:
        for lineno, row in enumerate(csv.reader(f), start=1):
            cells = [c.strip() for c in row]
            if not any(cells) or cells[0].startswith("#"):
                continue
            if columns is None:
                columns = (0, 1)
                if _number(cells[0]) is None:  # a header line
                    names = [c.lower() for c in cells]
                    missing = [c for c in COLUMNS if c not in names]
                    if missing:
                        raise SystemExit(
                            f"{path}:{lineno}: header {cells} lacks {', '.join(missing)}"
                        )
                    columns = tuple(names.index(c) for c in COLUMNS)
                    continue
            try:
                c, r = (float(cells[i]) for i in columns)
            except (IndexError, ValueError):
                raise SystemExit(
                    f"{path}:{lineno}: expected numbers in columns "
                    f"{columns[0] + 1} and {columns[1] + 1}, got {row}"
                ) from None
            compass.append(c)
            reference.append(r)
    if not compass:
        raise SystemExit(f"{path}: no samples")
    return compass, reference


def write_demo_csv(path, n=960, seed=1):
    """A simulated compass: the paper's kind of errors plus a disturbance."""
    rng = random.Random(seed)
    bias = (0.25, -0.18)  # hard iron, in units of the Earth's horizontal field
    scale = (1.35, 0.85)  # soft iron / scale factors
    declination = 6.5
    noise = 0.02  # per axis
    disturbed = (200.0, 215.0)  # reference headings hit by a passing truck
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(COLUMNS)
        for _ in range(n):
            psi = rng.uniform(0.0, 360.0)  # true heading
            magnetic = math.radians(psi - declination)
            x, y = math.cos(magnetic), -math.sin(magnetic)  # field, body frame
            if disturbed[0] <= psi < disturbed[1]:
                x, y = x + 0.5, y + 0.3
            mx = scale[0] * x + bias[0] + rng.gauss(0.0, noise)
            my = scale[1] * y + bias[1] + rng.gauss(0.0, noise)
            heading = math.degrees(math.atan2(-my, mx)) % 360.0
            out.writerow([f"{heading:.4f}", f"{psi:.4f}"])
    print(f"wrote {n} simulated samples to {path}")


# --- output ------------------------------------------------------------------


def rms(values):
    return math.sqrt(sum(v * v for v in values) / len(values))


def print_report(report, compass, reference, corrected, rejected):
    print("training report:")
    for name in (
        "samples_used",
        "samples_rejected",
        "iterations",
        "train_rms_deg",
        "max_gap_deg",
        "noise_deg",
        "offset_deg",
        "cv_rms_deg",
    ):
        value = getattr(report, name)
        text = f"{value:.4f}" if isinstance(value, float) else str(value)
        print(f"  {name:17} {text}")
    before = [wrap180(c - r) for c, r in zip(compass, reference)]
    after = [wrap180(c - r) for c, r in zip(corrected, reference)]
    print(f"heading error on all samples, RMS: {rms(before):.3f} deg before, "
          f"{rms(after):.3f} deg after calibration")
    kept = [e for i, e in enumerate(after) if i not in rejected]
    if rejected and kept:
        print(f"  without the {len(rejected)} samples rejected as disturbed: "
              f"{rms(kept):.3f} deg after")


def rejected_indices(cal, n):
    """Indices into the ``n`` samples added of those the training rejected
    as disturbed (the window holds the newest ones if ``n`` exceeds it)."""
    flags = cal.rejected()
    first = n - len(flags)
    return {first + i for i, flag in enumerate(flags) if flag}


def _broken_at_seam(xs, ys):
    """Curve points with NaN where the curve jumps across 0/360."""
    px, py = [xs[0]], [ys[0]]
    for x0, y0, x1, y1 in zip(xs, ys, xs[1:], ys[1:]):
        if abs(y1 - y0) > 180.0:
            px.append(float("nan"))
            py.append(float("nan"))
        px.append(x1)
        py.append(y1)
    return px, py


def plot(cal, compass, reference, png):
    try:
        import matplotlib
    except ImportError:
        raise SystemExit("plotting needs matplotlib: pip install matplotlib (or pass --no-plot)")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    grid = [i * 0.25 for i in range(1441)]
    curve = cal.correct(grid)
    compass_w = [c % 360.0 for c in compass]
    reference_w = [r % 360.0 for r in reference]

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 9), sharex=True,
                                      gridspec_kw={"height_ratios": [3, 2]})
    report = cal.report
    out = rejected_indices(cal, len(compass))
    kept = [i for i in range(len(compass)) if i not in out]
    rejected = sorted(out)

    def pick(values, which):
        return [values[i] for i in which]

    deviation = [wrap180(r - c) for c, r in zip(compass, reference)]
    top.scatter(pick(compass_w, kept), pick(reference_w, kept), s=6, color="tab:orange",
                alpha=0.6, label="training samples (reference heading)")
    if rejected:
        top.scatter(pick(compass_w, rejected), pick(reference_w, rejected), s=8, marker="x",
                    color="tab:red", alpha=0.7, label="rejected as disturbed")
    top.plot(*_broken_at_seam(grid, curve), color="tab:blue", lw=1.8,
             label="calibration: corrected heading")
    top.plot([0, 360], [0, 360], color="grey", lw=0.8, ls="--", label="no correction")
    top.set_ylabel("true heading (deg)")
    top.set_ylim(0, 360)
    top.set_yticks(range(0, 361, 45))
    top.legend(loc="upper left", fontsize=8)
    top.set_title(
        f"magcal {magcal.__version__}: {report.samples_used} samples, "
        f"{report.samples_rejected} rejected, CV RMS {report.cv_rms_deg:.2f} deg"
    )

    bottom.scatter(pick(compass_w, kept), pick(deviation, kept), s=6, color="tab:orange",
                   alpha=0.6, label="samples: reference - compass")
    if rejected:
        bottom.scatter(pick(compass_w, rejected), pick(deviation, rejected), s=8, marker="x",
                       color="tab:red", alpha=0.7, label="rejected as disturbed")
    bottom.plot(grid, [wrap180(t - c) for c, t in zip(grid, curve)], color="tab:blue",
                lw=1.8, label="correction: corrected - compass")
    bottom.set_xlabel("compass heading (deg)")
    bottom.set_ylabel("correction (deg)")
    bottom.set_xlim(0, 360)
    bottom.set_xticks(range(0, 361, 45))
    bottom.legend(loc="best", fontsize=8)
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
    print(f"plotted the calibration curve to {png}")


# --- main --------------------------------------------------------------------


def main(argv=None):
    parser = argparse.ArgumentParser(
        description="Train a magcal compass calibration on a CSV of "
        "(compass_deg, reference_deg) pairs and plot it."
    )
    parser.add_argument("csv", nargs="?", help="input CSV (with --demo: written first; default magcal_demo.csv)")
    parser.add_argument("png", nargs="?", default="calibration.png",
                        help="output plot (default calibration.png)")
    parser.add_argument("--demo", action="store_true", help="write a simulated CSV first")
    parser.add_argument("--no-plot", action="store_true", help="train and report only")
    parser.add_argument("--save", metavar="MODEL", help="also save the trained model (JSON)")
    parser.add_argument("--seed", type=int, default=1, help="training seed (default 1)")
    parser.add_argument("--model", default="network", choices=["network", "harmonic", "paper_network"])
    args = parser.parse_args(argv)

    if args.csv is None:
        if not args.demo:
            parser.error("give a CSV file, or --demo")
        args.csv = "magcal_demo.csv"
    if args.demo:
        write_demo_csv(args.csv)

    compass, reference = read_pairs(args.csv)
    with magcal.Calibrator(seed=args.seed, model=args.model) as cal:
        cal.add_samples(compass, reference)
        try:
            report = cal.train()
        except magcal.MagcalError as e:
            print(f"training failed ({e.status_name}): {e}", file=sys.stderr)
            return 1
        print(f"magcal {magcal.__version__}: trained on {len(cal)} samples from {args.csv}")
        print_report(report, compass, reference, cal.correct(compass),
                     rejected_indices(cal, len(compass)))
        if args.save:
            cal.save(args.save)
            print(f"saved the model to {args.save}")
        if not args.no_plot:
            plot(cal, compass, reference, args.png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
