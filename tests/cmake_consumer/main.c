/*
 * A consumer of the installed magcal library (tests/install.rs builds it
 * with CMake's find_package, with pkg-config and through add_subdirectory,
 * linked shared and static, and runs it).
 *
 * It trains on a simulated 2-D compass and checks the corrected headings:
 * the horizontal unit field at true heading psi is (cos psi, -sin psi) in
 * the body frame, the sensor measures (SF_X * x + BIAS_X, SF_Y * y + BIAS_Y),
 * and the compass shows atan2(-my, mx) plus a declination. Exits with 0 when
 * every corrected heading is within 0.5 degrees of the truth.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "magcal.h"

#define SF_X 1.25
#define SF_Y 0.9
#define BIAS_X 0.2
#define BIAS_Y -0.1
#define DECLINATION_DEG 6.5
#define TOLERANCE_DEG 0.5

static const double PI = 3.14159265358979323846;

static double wrap_360(double deg) {
    double r = fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

/* What the compass shows at true heading `truth_deg`. */
static double compass(double truth_deg) {
    double psi = truth_deg * PI / 180.0;
    double mx = SF_X * cos(psi) + BIAS_X;
    double my = SF_Y * -sin(psi) + BIAS_Y;
    return wrap_360(atan2(-my, mx) * 180.0 / PI + DECLINATION_DEG);
}

static int failed(const char *what, MagcalStatus status) {
    if (status == MAGCAL_STATUS_OK) {
        return 0;
    }
    fprintf(stderr, "%s: %s: %s\n", what, magcal_status_string(status),
            magcal_last_error_message());
    return 1;
}

int main(void) {
    char expected[32];
    snprintf(expected, sizeof expected, "%d.%d.%d", MAGCAL_VERSION_MAJOR,
             MAGCAL_VERSION_MINOR, MAGCAL_VERSION_PATCH);
    if (strcmp(magcal_version(), expected) != 0) {
        fprintf(stderr, "library %s, header %s\n", magcal_version(), expected);
        return 1;
    }

    MagcalConfig config = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    if (failed("magcal_new", magcal_new(&config, &cal))) {
        return 1;
    }
    /* One turn, a sample every half degree, while the reference is there. */
    for (int i = 0; i < 720; i++) {
        double truth = i * 0.5;
        if (failed("magcal_add_sample", magcal_add_sample(cal, compass(truth), truth))) {
            magcal_free(cal);
            return 1;
        }
    }
    MagcalReport report = MAGCAL_REPORT_INIT;
    if (failed("magcal_train", magcal_train(cal, &report))) {
        magcal_free(cal);
        return 1;
    }

    /* Headings between the training ones. */
    double worst = 0.0;
    for (int i = 0; i < 360; i++) {
        double truth = i + 0.25;
        double corrected = 0.0;
        if (failed("magcal_correct", magcal_correct(cal, compass(truth), &corrected))) {
            magcal_free(cal);
            return 1;
        }
        double err = fabs(wrap_360(corrected - truth + 180.0) - 180.0);
        if (err > worst) {
            worst = err;
        }
    }
    magcal_free(cal);

    printf("magcal %s: %u samples, worst corrected heading error %.4f deg\n",
           magcal_version(), report.samples_used, worst);
    if (!(worst <= TOLERANCE_DEG)) {
        fprintf(stderr, "worst error %.4f deg exceeds %.1f deg\n", worst, TOLERANCE_DEG);
        return 1;
    }
    printf("magcal consumer ok\n");
    return 0;
}
