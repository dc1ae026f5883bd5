/*
 * The whole magcal workflow from C:
 *
 *   create -> add samples -> train -> correct -> save -> load -> free
 *
 * The samples come from a simulated compass with hard iron (a bias) and soft
 * iron (unequal scale factors), read while a reference heading (GPS/INS) is
 * at hand. After training, the calibrator corrects the compass on its own.
 *
 * Build from the crate root after `cargo build`, and run:
 *   cc -std=c99 -Iinclude examples/c/workflow.c -o workflow \
 *      -Ltarget/debug -lmagcal -Wl,-rpath,"$PWD/target/debug" -lm
 *   ./workflow [MODEL_PATH]        (default "magcal_model.json")
 * (tests/c_programs.rs builds and runs it, shared and static.)
 */
#include <math.h>
#include <stdio.h>

#include "magcal.h"

static const double PI = 3.14159265358979323846;

/* Prints a failed call with the library's explanation; returns true if it failed. */
static int failed(const char *what, MagcalStatus status) {
    if (status == MAGCAL_STATUS_OK) {
        return 0;
    }
    fprintf(stderr, "%s failed: %s: %s\n", what, magcal_status_string(status),
            magcal_last_error_message());
    return 1;
}

/* Wraps degrees into [0, 360). */
static double wrap_360(double deg) {
    double r = fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

/* Wraps a difference of headings into [-180, 180). */
static double wrap_180(double deg) { return wrap_360(deg + 180.0) - 180.0; }

/*
 * What a distorted compass reads at true heading `truth_deg`: the horizontal
 * body field (cos psi, -sin psi) is scaled by (1.3, 1.1) and offset by
 * (0.2, -0.15), and the heading is off by a declination of 7 degrees.
 */
static double simulated_compass(double truth_deg) {
    double psi = truth_deg * PI / 180.0;
    double mx = 1.3 * cos(psi) + 0.2;
    double my = 1.1 * -sin(psi) - 0.15;
    return wrap_360(atan2(-my, mx) * 180.0 / PI + 7.0);
}

int main(int argc, char **argv) {
    const char *path = argc > 1 ? argv[1] : "magcal_model.json";
    MagcalConfig config = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    MagcalCalibrator *loaded = NULL;
    MagcalReport report = MAGCAL_REPORT_INIT;
    double headings[4] = {0.0, 90.0, 180.0, 270.0};
    int i, rc = 1;

    /* Start from the defaults and change what you need. */
    config.seed = 42;
    if (failed("magcal_new", magcal_new(&config, &cal))) {
        goto done;
    }

    /* One full turn while a reference heading is known, a sample every 0.5
     * degrees; a tiny deterministic "noise" stands in for sensor noise. */
    for (i = 0; i < 720; i++) {
        double truth = 0.5 * i;
        double noise = 0.02 * sin(12.9898 * i);
        if (failed("magcal_add_sample",
                   magcal_add_sample(cal, simulated_compass(truth) + noise, truth))) {
            goto done;
        }
    }

    if (failed("magcal_train", magcal_train(cal, &report))) {
        goto done;
    }
    printf("trained on %u samples (%u rejected) in %u iterations\n", report.samples_used,
           report.samples_rejected, report.iterations);
    printf("  rms %.4f deg, noise %.4f deg, largest gap %.2f deg, offset %.3f deg\n",
           report.train_rms_deg, report.noise_deg, report.max_gap_deg, report.offset_deg);

    /* Correct single headings. */
    printf("  truth   error before   error after\n");
    for (i = 0; i < 8; i++) {
        double truth = 45.0 * i + 10.0;
        double compass = simulated_compass(truth);
        double corrected;
        if (failed("magcal_correct", magcal_correct(cal, compass, &corrected))) {
            goto done;
        }
        printf("  %5.1f   %+12.3f   %+11.4f\n", truth, wrap_180(compass - truth),
               wrap_180(corrected - truth));
    }

    /* Correct many headings in one call; the output may be the input array. */
    if (failed("magcal_correct_batch", magcal_correct_batch(cal, headings, headings, 4))) {
        goto done;
    }
    printf("  compass 0, 90, 180, 270 -> %.3f, %.3f, %.3f, %.3f\n", headings[0], headings[1],
           headings[2], headings[3]);

    /* Save the model and load it back: the copy corrects bit-identically. */
    if (failed("magcal_save", magcal_save(cal, path)) ||
        failed("magcal_load", magcal_load(path, &loaded))) {
        goto done;
    }
    for (i = 0; i < 3600; i++) {
        double compass = 0.1 * i, a, b;
        if (failed("magcal_correct", magcal_correct(cal, compass, &a)) ||
            failed("magcal_correct", magcal_correct(loaded, compass, &b))) {
            goto done;
        }
        if (a != b) {
            fprintf(stderr, "loaded model differs at %.1f: %.17g vs %.17g\n", compass, a, b);
            goto done;
        }
    }
    printf("saved to %s and loaded back: identical corrections\n", path);
    rc = 0;

done:
    /* magcal_free(NULL) is a no-op, so one exit path frees whatever exists. */
    magcal_free(loaded);
    magcal_free(cal);
    return rc;
}
