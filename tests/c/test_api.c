/*
 * Tests of the magcal C API, as a C user calls it: real outcomes of real
 * calls, every status code, out-parameters left alone on failure, the error
 * message, the sample window, model files and buffers, the compass heading.
 *
 * Usage: test_api TEMP_DIR   (an existing, empty directory for model files)
 * Prints "N passed, M failed" last; exits non-zero if anything failed.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "magcal.h"

static int g_passed = 0;
static int g_failed = 0;

#define CHECK(cond)                                                                    \
    do {                                                                               \
        if (cond) {                                                                    \
            g_passed++;                                                                \
        } else {                                                                       \
            g_failed++;                                                                \
            fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);   \
        }                                                                              \
    } while (0)

/* Checks a call's status and the message that goes with it: "" after a
 * success, non-empty after a failure. */
#define CHECK_STATUS(call, want) check_status((call), (want), #call, __FILE__, __LINE__)

static void check_status(MagcalStatus got, MagcalStatus want, const char *call,
                         const char *file, int line) {
    const char *msg = magcal_last_error_message();
    int msg_ok = msg != NULL && (want == MAGCAL_STATUS_OK ? msg[0] == '\0' : msg[0] != '\0');
    if (got == want && msg_ok) {
        g_passed++;
        return;
    }
    g_failed++;
    fprintf(stderr, "%s:%d: %s returned %s, want %s; message \"%s\"\n", file, line, call,
            magcal_status_string(got), magcal_status_string(want), msg ? msg : "(NULL)");
}

/* The last error message contains `word`. */
#define CHECK_MESSAGE(word) check_message((word), __FILE__, __LINE__)

static void check_message(const char *word, const char *file, int line) {
    const char *msg = magcal_last_error_message();
    if (strstr(msg, word) != NULL) {
        g_passed++;
        return;
    }
    g_failed++;
    fprintf(stderr, "%s:%d: message \"%s\" does not mention \"%s\"\n", file, line, msg, word);
}

/* ---- helpers ------------------------------------------------------------ */

static const double PI = 3.14159265358979323846;

static double deg2rad(double d) { return d * PI / 180.0; }
static double rad2deg(double r) { return r * 180.0 / PI; }

static double wrap_360(double deg) {
    double r = fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

static double wrap_180(double deg) { return wrap_360(deg + 180.0) - 180.0; }

static int in_circle(double h) { return h >= 0.0 && h < 360.0; }

/* A distorted 2-D compass: body field (cos psi, -sin psi) scaled by
 * (1.3, 1.1), offset by (bias_x, -0.15), heading plus 7 degrees. */
static double compass_at(double truth_deg, double bias_x) {
    double psi = deg2rad(truth_deg);
    double mx = 1.3 * cos(psi) + bias_x;
    double my = 1.1 * -sin(psi) - 0.15;
    return wrap_360(rad2deg(atan2(-my, mx)) + 7.0);
}

/* Tiny deterministic pseudo-noise, about +-0.01 degrees. */
static double noise(int i) { return 0.01 * sin(12.9898 * i + 78.233); }

/* Adds the samples of one turn, truth 0..360 step 0.5, skipping reference
 * headings in [skip_from, skip_to); returns how many were added. */
static int add_turn(MagcalCalibrator *cal, double bias_x, double skip_from, double skip_to) {
    int i, added = 0;
    for (i = 0; i < 720; i++) {
        double truth = 0.5 * i;
        if (truth >= skip_from && truth < skip_to) {
            continue;
        }
        if (magcal_add_sample(cal, compass_at(truth, bias_x) + noise(i), truth) !=
            MAGCAL_STATUS_OK) {
            fprintf(stderr, "add_turn: magcal_add_sample failed: %s\n",
                    magcal_last_error_message());
            exit(2);
        }
        added++;
    }
    return added;
}

static MagcalCalibrator *new_or_die(const MagcalConfig *config) {
    MagcalCalibrator *cal = NULL;
    if (magcal_new(config, &cal) != MAGCAL_STATUS_OK || cal == NULL) {
        fprintf(stderr, "magcal_new failed: %s\n", magcal_last_error_message());
        exit(2);
    }
    return cal;
}

static int reports_equal(const MagcalReport *a, const MagcalReport *b) {
    return a->samples_used == b->samples_used && a->samples_rejected == b->samples_rejected &&
           a->iterations == b->iterations && a->train_rms_deg == b->train_rms_deg &&
           a->max_gap_deg == b->max_gap_deg && a->noise_deg == b->noise_deg &&
           a->offset_deg == b->offset_deg && a->cv_rms_deg == b->cv_rms_deg &&
           a->uncalibrated_rms_deg == b->uncalibrated_rms_deg &&
           a->samples_dropped == b->samples_dropped;
}

/* Both calibrators correct every compass heading of a fine grid to the
 * same bits. */
static int corrects_identically(const MagcalCalibrator *a, const MagcalCalibrator *b) {
    int i;
    for (i = 0; i < 3600; i++) {
        double x, y, c = 0.1 * i + 0.05;
        if (magcal_correct(a, c, &x) != MAGCAL_STATUS_OK ||
            magcal_correct(b, c, &y) != MAGCAL_STATUS_OK || x != y) {
            return 0;
        }
    }
    return 1;
}

static void path_in(char *out, size_t size, const char *dir, const char *name) {
    int n = snprintf(out, size, "%s/%s", dir, name);
    if (n < 0 || (size_t)n >= size) {
        fprintf(stderr, "path too long: %s/%s\n", dir, name);
        exit(2);
    }
}

/* Reads a whole file into a malloc'ed buffer. */
static char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    char *buf;
    long size;
    if (f == NULL) {
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    buf = malloc((size_t)size + 1);
    if (buf == NULL || fread(buf, 1, (size_t)size, f) != (size_t)size) {
        free(buf);
        fclose(f);
        return NULL;
    }
    fclose(f);
    *len = (size_t)size;
    return buf;
}

static int file_exists(const char *path) {
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        return 0;
    }
    fclose(f);
    return 1;
}

static int write_file(const char *path, const char *data, size_t len) {
    FILE *f = fopen(path, "wb");
    int ok;
    if (f == NULL) {
        return 0;
    }
    ok = fwrite(data, 1, len, f) == len;
    return fclose(f) == 0 && ok;
}

/* ---- the shared trained calibrator -------------------------------------- */

static MagcalCalibrator *g_trained; /* trained on one turn, default config */
static MagcalReport g_report = MAGCAL_REPORT_INIT; /* its training report */
static MagcalCalibrator *g_fresh;   /* never trained, no samples */
static const char *g_dir;           /* temporary directory for files */

/* ---- tests -------------------------------------------------------------- */

static void test_version_and_status_names(void) {
    char want[64];
    static const char *const names[] = {
        "MAGCAL_STATUS_OK",
        "MAGCAL_STATUS_NULL_POINTER",
        "MAGCAL_STATUS_INVALID_ARGUMENT",
        "MAGCAL_STATUS_NOT_TRAINED",
        "MAGCAL_STATUS_INSUFFICIENT_DATA",
        "MAGCAL_STATUS_TRAINING_FAILED",
        "MAGCAL_STATUS_IO",
        "MAGCAL_STATUS_FORMAT",
        "MAGCAL_STATUS_BUFFER_TOO_SMALL",
        "MAGCAL_STATUS_PANIC",
    };
    int code;

    snprintf(want, sizeof want, "%d.%d.%d", MAGCAL_VERSION_MAJOR, MAGCAL_VERSION_MINOR,
             MAGCAL_VERSION_PATCH);
    CHECK(magcal_version() != NULL && strcmp(magcal_version(), want) == 0);

    /* The macros have the documented values, and each name matches. */
    CHECK(MAGCAL_STATUS_OK == 0 && MAGCAL_STATUS_NULL_POINTER == 1 &&
          MAGCAL_STATUS_INVALID_ARGUMENT == 2 && MAGCAL_STATUS_NOT_TRAINED == 3 &&
          MAGCAL_STATUS_INSUFFICIENT_DATA == 4 && MAGCAL_STATUS_TRAINING_FAILED == 5 &&
          MAGCAL_STATUS_IO == 6 && MAGCAL_STATUS_FORMAT == 7 &&
          MAGCAL_STATUS_BUFFER_TOO_SMALL == 8 && MAGCAL_STATUS_PANIC == 9);
    for (code = 0; code <= 9; code++) {
        const char *s = magcal_status_string(code);
        CHECK(s != NULL && strcmp(s, names[code]) == 0);
    }
    CHECK(strcmp(magcal_status_string(-1), "MAGCAL_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(magcal_status_string(10), "MAGCAL_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(magcal_status_string(12345), "MAGCAL_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(magcal_status_string(INT32_MIN), "MAGCAL_STATUS_UNKNOWN") == 0);
    CHECK(strcmp(magcal_status_string(INT32_MAX), "MAGCAL_STATUS_UNKNOWN") == 0);
    CHECK(MAGCAL_COVERAGE_BINS == 36);
}

static void test_config_and_new(void) {
    MagcalConfig def = magcal_config_default();
    MagcalConfig c;
    MagcalCalibrator *cal = NULL;
    MagcalCalibrator *out;

    /* The documented defaults. */
    CHECK(def.hidden_neurons == 12);
    CHECK(def.max_samples == 10000);
    CHECK(def.restarts == 2);
    CHECK(def.max_iterations == 100);
    CHECK(def.weight_decay == 1.0);
    CHECK(def.max_gap_deg == 45.0);
    CHECK(def.robust == 1);
    CHECK(def.retrain_every == 0);
    CHECK(def.warm_start == 0);
    CHECK(def.retrain_in_background == 0);
    CHECK(def.keep_per_sector == 0);

    /* NULL config means the defaults. */
    CHECK_STATUS(magcal_new(NULL, &cal), MAGCAL_STATUS_OK);
    CHECK(cal != NULL);
    CHECK(magcal_sample_count(cal) == 0);
    magcal_free(cal);
    cal = NULL;
    CHECK_STATUS(magcal_new(&def, &cal), MAGCAL_STATUS_OK);
    CHECK(cal != NULL);
    magcal_free(cal);

    CHECK_STATUS(magcal_new(&def, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_new(NULL, NULL), MAGCAL_STATUS_NULL_POINTER);

    /* Out-of-range fields; `out` holds a sentinel (a live handle, so nothing
     * invalid is ever held) that must survive. */
#define BAD_CONFIG(field, value)                                                    \
    do {                                                                            \
        c = def;                                                                    \
        c.field = (value);                                                          \
        out = g_fresh;                                                              \
        CHECK_STATUS(magcal_new(&c, &out), MAGCAL_STATUS_INVALID_ARGUMENT);         \
        CHECK(out == g_fresh);                                                      \
        CHECK_MESSAGE(#field);                                                      \
    } while (0)
    BAD_CONFIG(hidden_neurons, 0);
    BAD_CONFIG(hidden_neurons, 65);
    BAD_CONFIG(robust, 2);
    BAD_CONFIG(max_gap_deg, 0.0);
    BAD_CONFIG(max_gap_deg, -10.0);
    BAD_CONFIG(max_gap_deg, 180.5);
    BAD_CONFIG(max_gap_deg, NAN);
    BAD_CONFIG(max_samples, 0);
    BAD_CONFIG(max_samples, 10000001);
    BAD_CONFIG(restarts, 0);
    BAD_CONFIG(restarts, 65);
    BAD_CONFIG(max_iterations, 0);
    BAD_CONFIG(max_iterations, 10001);
    BAD_CONFIG(weight_decay, -1.0);
    BAD_CONFIG(weight_decay, NAN);
    BAD_CONFIG(weight_decay, INFINITY);
    BAD_CONFIG(retrain_every, 10000001);
    BAD_CONFIG(retrain_every, (uint64_t)1 << 32);
    BAD_CONFIG(warm_start, 2);
    BAD_CONFIG(retrain_in_background, 2);
    BAD_CONFIG(retrain_in_background, 1); /* without retrain_every */
    BAD_CONFIG(keep_per_sector, 100001);
    BAD_CONFIG(keep_per_sector, (uint64_t)1 << 32);
#undef BAD_CONFIG

    /* The range limits themselves are accepted. */
    c = def;
    c.hidden_neurons = 64;
    c.max_gap_deg = 180.0;
    c.robust = 0;
    c.weight_decay = 0.0;
    c.max_samples = 1;
    cal = NULL;
    CHECK_STATUS(magcal_new(&c, &cal), MAGCAL_STATUS_OK);
    magcal_free(cal);
}

static void test_null_handles_and_free(void) {
    MagcalReport r = MAGCAL_REPORT_INIT;
    double d = -12345.0;
    double arr[2] = {1.0, 2.0};
    size_t written = 77;
    uint32_t counts[MAGCAL_COVERAGE_BINS];
    char buf[16];
    char path[4096];

    path_in(path, sizeof path, g_dir, "null.json");
    magcal_free(NULL); /* a no-op */
    CHECK(magcal_sample_count(NULL) == 0);

    CHECK_STATUS(magcal_add_sample(NULL, 1.0, 2.0), MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("NULL");
    CHECK_STATUS(magcal_add_mag_sample(NULL, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_add_mag_sample_with_accuracy(NULL, 1.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_clear_samples(NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_train(NULL, &r), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_train(NULL, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_get_report(NULL, &r), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_get_report(g_trained, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct(NULL, 10.0, &d), MAGCAL_STATUS_NULL_POINTER);
    CHECK(d == -12345.0);
    CHECK_STATUS(magcal_correct(g_trained, 10.0, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_batch(NULL, arr, arr, 2), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_batch(NULL, NULL, NULL, 0), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_batch(g_trained, NULL, arr, 2), MAGCAL_STATUS_NULL_POINTER);
    CHECK(arr[0] == 1.0 && arr[1] == 2.0);
    CHECK_STATUS(magcal_correct_batch(g_trained, arr, NULL, 2), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_save(NULL, path), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_save(g_trained, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK(!file_exists(path)); /* nothing was written */
    CHECK_STATUS(magcal_save_to_buffer(NULL, buf, sizeof buf, &written),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK(written == 77);
    CHECK_STATUS(magcal_save_to_buffer(g_trained, buf, sizeof buf, NULL),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_save_to_buffer(g_trained, NULL, 0, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_coverage(NULL, counts, MAGCAL_COVERAGE_BINS),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_coverage(g_trained, NULL, MAGCAL_COVERAGE_BINS),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, 0.0, NULL),
                 MAGCAL_STATUS_NULL_POINTER);
    {
        MagcalCalibrator *out = g_fresh;
        CHECK_STATUS(magcal_load(NULL, &out), MAGCAL_STATUS_NULL_POINTER);
        CHECK(out == g_fresh);
        CHECK_STATUS(magcal_load(path, NULL), MAGCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(magcal_load_from_buffer(NULL, 10, &out), MAGCAL_STATUS_NULL_POINTER);
        CHECK(out == g_fresh);
        /* An empty array may be NULL with length 0: an empty model. */
        CHECK_STATUS(magcal_load_from_buffer(NULL, 0, &out), MAGCAL_STATUS_FORMAT);
        CHECK(strstr(magcal_last_error_message(), "empty model") != NULL);
        CHECK(out == g_fresh);
        CHECK_STATUS(magcal_load_from_buffer("{}", 2, NULL), MAGCAL_STATUS_NULL_POINTER);
    }
}

static void test_last_error_message(void) {
    double d;
    CHECK_STATUS(magcal_add_sample(NULL, 1.0, 2.0), MAGCAL_STATUS_NULL_POINTER);
    CHECK(magcal_last_error_message()[0] != '\0');
    /* Non-fallible calls leave the message alone. */
    magcal_free(NULL);
    CHECK(magcal_sample_count(NULL) == 0);
    (void)magcal_version();
    (void)magcal_status_string(3);
    CHECK(magcal_last_error_message()[0] != '\0');
    /* Any success clears it. */
    CHECK_STATUS(magcal_correct(g_trained, 10.0, &d), MAGCAL_STATUS_OK);
    CHECK(strcmp(magcal_last_error_message(), "") == 0);
    CHECK_STATUS(magcal_correct(g_fresh, 10.0, &d), MAGCAL_STATUS_NOT_TRAINED);
    CHECK_MESSAGE("not trained");
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.0, 0.0, 0.0, &d), MAGCAL_STATUS_OK);
    CHECK(strcmp(magcal_last_error_message(), "") == 0);
}

static void test_invalid_numbers(void) {
    MagcalCalibrator *cal = new_or_die(NULL);
    const double bad[3] = {NAN, INFINITY, -INFINITY};
    double d;
    int k;

    for (k = 0; k < 3; k++) {
        double x = bad[k];
        CHECK_STATUS(magcal_add_sample(cal, x, 10.0), MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_sample(cal, 10.0, x), MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, x, 0.0, 0.5, 0.0, 0.0, 10.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, x, 0.5, 0.0, 0.0, 10.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, x, 0.0, 0.0, 10.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, 0.5, x, 0.0, 10.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, 0.5, 0.0, x, 10.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, 0.5, 0.0, 0.0, x),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample_with_accuracy(cal, 1.0, 0.0, 0.5, 0.0, 0.0, x, 1.0),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_add_mag_sample_with_accuracy(cal, 1.0, 0.0, 0.5, 0.0, 0.0, 10.0, x),
                     MAGCAL_STATUS_INVALID_ARGUMENT);

        d = -12345.0;
        CHECK_STATUS(magcal_correct(g_trained, x, &d), MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK(d == -12345.0);
        CHECK_STATUS(magcal_compass_heading(x, 0.0, 0.5, 0.0, 0.0, &d),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_compass_heading(1.0, x, 0.5, 0.0, 0.0, &d),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_compass_heading(1.0, 0.0, x, 0.0, 0.0, &d),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, x, 0.0, &d),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, x, &d),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK(d == -12345.0);

        /* One bad input among good ones: nothing is written, separately or in place. */
        {
            double in[5] = {10.0, 100.0, 0.0, 200.0, 300.0};
            double out[5] = {-1.0, -2.0, -3.0, -4.0, -5.0};
            in[2] = x;
            CHECK_STATUS(magcal_correct_batch(g_trained, in, out, 5),
                         MAGCAL_STATUS_INVALID_ARGUMENT);
            CHECK(out[0] == -1.0 && out[1] == -2.0 && out[2] == -3.0 && out[3] == -4.0 &&
                  out[4] == -5.0);
            CHECK_STATUS(magcal_correct_batch(g_trained, in, in, 5),
                         MAGCAL_STATUS_INVALID_ARGUMENT);
            CHECK(in[0] == 10.0 && in[1] == 100.0 && in[3] == 200.0 && in[4] == 300.0);
            CHECK(in[2] != in[2] || in[2] == x); /* still NaN or the infinity */
        }
    }
    CHECK(magcal_sample_count(cal) == 0); /* nothing bad got in */

    /* Pitch outside [-90, 90]. */
    d = -12345.0;
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, 91.0, &d),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("pitch");
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, -91.0, &d),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(d == -12345.0);
    CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, 0.5, 0.0, 91.0, 10.0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, 90.0, &d), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, -90.0, &d), MAGCAL_STATUS_OK);

    /* Zero horizontal field: the sensor points along the field lines. */
    d = -12345.0;
    CHECK_STATUS(magcal_compass_heading(0.0, 0.0, 45.0, 0.0, 0.0, &d),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("horizontal");
    CHECK(d == -12345.0);
    CHECK_STATUS(magcal_add_mag_sample(cal, 0.0, 0.0, 45.0, 0.0, 0.0, 10.0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(magcal_sample_count(cal) == 0);

    /* Any finite value is accepted (and wrapped). */
    CHECK_STATUS(magcal_add_sample(cal, -1e6, 1e300), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_add_mag_sample(cal, 1.0, 0.0, 0.5, 720.0, 45.0, -30.0),
                 MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 2);
    /* A negative reference accuracy is refused; 0 and a standing
     * receiver's 180 (the reading then kept without its reference) are
     * not. */
    CHECK_STATUS(magcal_add_mag_sample_with_accuracy(cal, 1.0, 0.0, 0.5, 0.0, 0.0, 10.0, -0.5),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("reference_accuracy_deg");
    CHECK(magcal_sample_count(cal) == 2);
    CHECK_STATUS(magcal_add_mag_sample_with_accuracy(cal, 1.0, 0.0, 0.5, 0.0, 0.0, 10.0, 0.0),
                 MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_add_mag_sample_with_accuracy(cal, 1.0, 0.0, 0.5, 0.0, 0.0, 10.0, 180.0),
                 MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 4);
    magcal_free(cal);
}

static void test_not_trained(void) {
    MagcalReport r = MAGCAL_REPORT_INIT, sentinel = MAGCAL_REPORT_INIT;
    double d = -12345.0;
    double in[2] = {10.0, 20.0};
    double out[2] = {-1.0, -2.0};
    size_t written = 77;
    char buf[64];
    char path[4096];

    memset(&sentinel, 0xA5, sizeof sentinel);
    sentinel.struct_size = sizeof sentinel;
    r = sentinel;
    path_in(path, sizeof path, g_dir, "untrained.json");

    CHECK_STATUS(magcal_correct(g_fresh, 10.0, &d), MAGCAL_STATUS_NOT_TRAINED);
    CHECK(d == -12345.0);
    CHECK_STATUS(magcal_correct_batch(g_fresh, in, out, 2), MAGCAL_STATUS_NOT_TRAINED);
    CHECK(out[0] == -1.0 && out[1] == -2.0);
    CHECK_STATUS(magcal_correct_batch(g_fresh, NULL, NULL, 0), MAGCAL_STATUS_NOT_TRAINED);
    CHECK_STATUS(magcal_save(g_fresh, path), MAGCAL_STATUS_NOT_TRAINED);
    CHECK(!file_exists(path));
    CHECK_STATUS(magcal_save_to_buffer(g_fresh, buf, sizeof buf, &written),
                 MAGCAL_STATUS_NOT_TRAINED);
    CHECK(written == 77);
    CHECK_STATUS(magcal_save_to_buffer(g_fresh, NULL, 0, &written), MAGCAL_STATUS_NOT_TRAINED);
    CHECK(written == 77);
    CHECK_STATUS(magcal_get_report(g_fresh, &r), MAGCAL_STATUS_NOT_TRAINED);
    CHECK(memcmp(&r, &sentinel, sizeof r) == 0);
}

static void test_training_result(void) {
    const MagcalReport *r = &g_report;
    double truths[64];
    int n = 0, i, all_close = 1, all_in_range = 1, worst_i = 0;
    double worst = 0.0;

    CHECK(r->samples_used == 720);
    CHECK(r->samples_rejected == 0);
    CHECK(r->iterations > 0);
    CHECK(r->train_rms_deg >= 0.0 && r->train_rms_deg < 0.5);
    CHECK(r->max_gap_deg > 0.0 && r->max_gap_deg < 1.0);
    CHECK(r->noise_deg >= 0.0 && r->noise_deg < 0.5);
    /* The constant part is the -7 degrees plus the mean of the distortion. */
    CHECK(r->offset_deg >= -180.0 && r->offset_deg < 180.0);
    CHECK(fabs(r->offset_deg + 7.0) < 3.0);

    /* Many headings, including both sides of the 0/360 seam, in both the
     * compass and the true heading. */
    for (i = 0; i < 36; i++) {
        truths[n++] = 10.0 * i + 3.3;
    }
    truths[n++] = 0.0;
    truths[n++] = 0.01;
    truths[n++] = 0.25;
    truths[n++] = 359.99;
    truths[n++] = 359.75;
    truths[n++] = 359.5;
    truths[n++] = 7.0; /* near compass heading 0 */
    truths[n++] = 352.9;
    truths[n++] = 180.0;
    truths[n++] = 90.0;
    truths[n++] = 270.0;
    for (i = 0; i < n; i++) {
        double c = compass_at(truths[i], 0.2);
        double t = -1.0, err;
        CHECK_STATUS(magcal_correct(g_trained, c, &t), MAGCAL_STATUS_OK);
        err = fabs(wrap_180(t - truths[i]));
        if (err > worst) {
            worst = err;
            worst_i = i;
        }
        all_close &= err < 0.5;
        all_in_range &= in_circle(t);
    }
    CHECK(all_close);
    CHECK(all_in_range);
    if (!all_close) {
        fprintf(stderr, "  worst error %.4f deg at truth %.2f\n", worst, truths[worst_i]);
    }

    /* Every output is in [0, 360), for any finite input; inputs are
     * periodic. */
    {
        double t, t2;
        int all_ok = 1;
        all_in_range = 1;
        for (i = -3600; i <= 3600; i++) {
            all_ok &= magcal_correct(g_trained, 0.1 * i, &t) == MAGCAL_STATUS_OK;
            all_in_range &= in_circle(t);
        }
        CHECK(all_ok);
        CHECK(all_in_range);
        CHECK_STATUS(magcal_correct(g_trained, 1e300, &t), MAGCAL_STATUS_OK);
        CHECK(in_circle(t));
        CHECK_STATUS(magcal_correct(g_trained, -1e-300, &t), MAGCAL_STATUS_OK);
        CHECK(in_circle(t));
        CHECK_STATUS(magcal_correct(g_trained, 42.5, &t), MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct(g_trained, 42.5 + 720.0, &t2), MAGCAL_STATUS_OK);
        CHECK(fabs(wrap_180(t2 - t)) < 1e-9);
        CHECK_STATUS(magcal_correct(g_trained, 42.5 - 360.0, &t2), MAGCAL_STATUS_OK);
        CHECK(fabs(wrap_180(t2 - t)) < 1e-9);
    }

    /* get_report gives the report train filled. */
    {
        MagcalReport again = MAGCAL_REPORT_INIT;
        CHECK_STATUS(magcal_get_report(g_trained, &again), MAGCAL_STATUS_OK);
        CHECK(reports_equal(&again, &g_report));
    }
}

static void test_same_seed_same_model(void) {
    /* Same samples and seed, same model; the report pointer is optional. */
    MagcalCalibrator *cal = new_or_die(NULL);
    MagcalReport r = MAGCAL_REPORT_INIT;
    add_turn(cal, 0.2, 0.0, 0.0);
    CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_OK);
    CHECK(corrects_identically(cal, g_trained));
    CHECK_STATUS(magcal_get_report(cal, &r), MAGCAL_STATUS_OK);
    CHECK(reports_equal(&r, &g_report));
    magcal_free(cal);
}

static void test_correct_batch(void) {
    enum { N = 1000 };
    static double in[N], out[N], place[N];
    int i, same = 1, in_place_same = 1;

    for (i = 0; i < N; i++) {
        in[i] = -400.0 + 0.9 * i + 0.001 * i * i; /* outside [0, 360) too */
        place[i] = in[i];
        out[i] = -1.0;
    }
    CHECK_STATUS(magcal_correct_batch(g_trained, in, out, N), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_correct_batch(g_trained, place, place, N), MAGCAL_STATUS_OK);
    for (i = 0; i < N; i++) {
        double one;
        if (magcal_correct(g_trained, in[i], &one) != MAGCAL_STATUS_OK) {
            same = 0;
            break;
        }
        same &= one == out[i];
        in_place_same &= one == place[i];
    }
    CHECK(same);
    CHECK(in_place_same);

    /* Overlapping but shifted arrays also work (the input is read first). */
    {
        double buf[6] = {10.0, 20.0, 30.0, 40.0, 50.0, -1.0};
        double want[5];
        CHECK_STATUS(magcal_correct_batch(g_trained, buf, want, 5), MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct_batch(g_trained, buf, buf + 1, 5), MAGCAL_STATUS_OK);
        CHECK(buf[0] == 10.0);
        CHECK(buf[1] == want[0] && buf[2] == want[1] && buf[3] == want[2] &&
              buf[4] == want[3] && buf[5] == want[4]);
    }

    /* n == 0: nothing to do, NULL pointers allowed. */
    CHECK_STATUS(magcal_correct_batch(g_trained, NULL, NULL, 0), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_correct_batch(g_trained, in, NULL, 0), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_correct_batch(g_trained, NULL, out, 0), MAGCAL_STATUS_OK);
}

static void test_insufficient_data(void) {
    MagcalReport r = MAGCAL_REPORT_INIT, sentinel = MAGCAL_REPORT_INIT;
    memset(&sentinel, 0x5A, sizeof sentinel);
    sentinel.struct_size = sizeof sentinel;

    { /* Too few samples: 10. */
        MagcalCalibrator *cal = new_or_die(NULL);
        int i;
        for (i = 0; i < 10; i++) {
            CHECK_STATUS(magcal_add_sample(cal, compass_at(36.0 * i, 0.2), 36.0 * i),
                         MAGCAL_STATUS_OK);
        }
        r = sentinel;
        CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_INSUFFICIENT_DATA);
        CHECK_MESSAGE("samples");
        CHECK(memcmp(&r, &sentinel, sizeof r) == 0);
        CHECK_STATUS(magcal_get_report(cal, &r), MAGCAL_STATUS_NOT_TRAINED);
        magcal_free(cal);
    }
    { /* No samples at all. */
        MagcalCalibrator *cal = new_or_die(NULL);
        CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_INSUFFICIENT_DATA);
        magcal_free(cal);
    }
    { /* A 90-degree gap in reference headings (plenty of samples). */
        MagcalCalibrator *cal = new_or_die(NULL);
        double d = -12345.0;
        CHECK(add_turn(cal, 0.2, 100.0, 190.0) == 540);
        r = sentinel;
        CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_INSUFFICIENT_DATA);
        CHECK_MESSAGE("gap");
        CHECK_MESSAGE("90.5"); /* 99.5 to 190 */
        CHECK_MESSAGE("100-190"); /* the empty 10-degree bins */
        CHECK(memcmp(&r, &sentinel, sizeof r) == 0);
        CHECK_STATUS(magcal_correct(cal, 10.0, &d), MAGCAL_STATUS_NOT_TRAINED);
        magcal_free(cal);
    }
    { /* Hard iron stronger than the field: bias_x = 2 with a unit field. */
        MagcalCalibrator *cal = new_or_die(NULL);
        CHECK(add_turn(cal, 2.0, 0.0, 0.0) == 720);
        r = sentinel;
        CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_INSUFFICIENT_DATA);
        CHECK_MESSAGE("hard iron");
        CHECK(memcmp(&r, &sentinel, sizeof r) == 0);
        magcal_free(cal);
    }
    { /* A mirrored compass (turns the wrong way). */
        MagcalCalibrator *cal = new_or_die(NULL);
        int i;
        for (i = 0; i < 720; i++) {
            double truth = 0.5 * i;
            magcal_add_sample(cal, 360.0 - compass_at(truth, 0.2), truth);
        }
        CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_INSUFFICIENT_DATA);
        CHECK_MESSAGE("axis convention");
        magcal_free(cal);
    }
}

static void test_failed_train_keeps_model(void) {
    /* Train a calibrator of its own, then make training fail on it. */
    MagcalCalibrator *cal = new_or_die(NULL);
    MagcalCalibrator *copy = NULL;
    MagcalReport r = MAGCAL_REPORT_INIT, before = MAGCAL_REPORT_INIT;
    char *bytes;
    size_t need = 0, written = 0;

    add_turn(cal, 0.2, 0.0, 0.0);
    CHECK_STATUS(magcal_train(cal, &before), MAGCAL_STATUS_OK);
    /* Keep a copy of the model to compare with. */
    CHECK_STATUS(magcal_save_to_buffer(cal, NULL, 0, &need), MAGCAL_STATUS_OK);
    bytes = malloc(need);
    CHECK(bytes != NULL);
    if (bytes == NULL) {
        magcal_free(cal);
        return;
    }
    CHECK_STATUS(magcal_save_to_buffer(cal, bytes, need, &written), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_load_from_buffer(bytes, written, &copy), MAGCAL_STATUS_OK);

    CHECK_STATUS(magcal_clear_samples(cal), MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 0);
    add_turn(cal, 0.2, 100.0, 190.0); /* a 90-degree gap */
    memset(&r, 0x11, sizeof r);
    r.struct_size = sizeof r;
    CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_INSUFFICIENT_DATA);
    CHECK(magcal_sample_count(cal) == 540); /* samples stay too */

    /* The old model and its report are still in use. */
    CHECK(copy != NULL && corrects_identically(cal, copy));
    CHECK_STATUS(magcal_get_report(cal, &r), MAGCAL_STATUS_OK);
    CHECK(reports_equal(&r, &before));
    {
        double t;
        CHECK_STATUS(magcal_correct(cal, compass_at(123.0, 0.2), &t), MAGCAL_STATUS_OK);
        CHECK(fabs(wrap_180(t - 123.0)) < 0.5);
    }
    /* And it can still be saved. */
    CHECK_STATUS(magcal_save_to_buffer(cal, NULL, 0, &written), MAGCAL_STATUS_OK);
    CHECK(written == need);

    free(bytes);
    magcal_free(copy);
    magcal_free(cal);
}

static void test_window_and_coverage(void) {
    MagcalConfig c = magcal_config_default();
    MagcalCalibrator *cal;
    uint32_t counts[40];
    uint32_t sum;
    int i;

    c.max_samples = 100;
    cal = new_or_die(&c);
    for (i = 0; i < 250; i++) {
        CHECK_STATUS(magcal_add_sample(cal, 1.44 * i, 1.44 * i), MAGCAL_STATUS_OK);
        if (i == 49) {
            CHECK(magcal_sample_count(cal) == 50);
        }
    }
    CHECK(magcal_sample_count(cal) == 100);

    /* Coverage of the window: only the newest 100 samples count. They are
     * references 1.44 * (150..249) = 216 .. 358.56 degrees. */
    for (i = 0; i < 40; i++) {
        counts[i] = 0xFFFFFFFFu;
    }
    CHECK_STATUS(magcal_coverage(cal, counts, 40), MAGCAL_STATUS_OK);
    for (i = 0, sum = 0; i < MAGCAL_COVERAGE_BINS; i++) {
        sum += counts[i];
    }
    CHECK(sum == 100);
    CHECK(counts[0] == 0 && counts[20] == 0);
    CHECK(counts[21] > 0 && counts[35] > 0);
    CHECK(counts[36] == 0xFFFFFFFFu && counts[39] == 0xFFFFFFFFu); /* only 36 written */

    /* Too small an array: nothing written. */
    for (i = 0; i < 40; i++) {
        counts[i] = 0xFFFFFFFFu;
    }
    CHECK_STATUS(magcal_coverage(cal, counts, 35), MAGCAL_STATUS_BUFFER_TOO_SMALL);
    CHECK_MESSAGE("36");
    CHECK_STATUS(magcal_coverage(cal, counts, 0), MAGCAL_STATUS_BUFFER_TOO_SMALL);
    for (i = 0, sum = 0; i < 40; i++) {
        sum += counts[i] == 0xFFFFFFFFu;
    }
    CHECK(sum == 40);

    CHECK_STATUS(magcal_clear_samples(cal), MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 0);
    CHECK_STATUS(magcal_coverage(cal, counts, MAGCAL_COVERAGE_BINS), MAGCAL_STATUS_OK);
    for (i = 0, sum = 0; i < MAGCAL_COVERAGE_BINS; i++) {
        sum += counts[i];
    }
    CHECK(sum == 0);
    magcal_free(cal);

    /* A full turn: 20 samples in each 10-degree bin. */
    cal = new_or_die(NULL);
    add_turn(cal, 0.2, 0.0, 0.0);
    CHECK_STATUS(magcal_coverage(cal, counts, MAGCAL_COVERAGE_BINS), MAGCAL_STATUS_OK);
    for (i = 0, sum = 0; i < MAGCAL_COVERAGE_BINS; i++) {
        sum += counts[i];
        CHECK(counts[i] == 20);
    }
    CHECK(sum == magcal_sample_count(cal));
    magcal_free(cal);

    /* The bins of the shared trained calibrator too. */
    CHECK_STATUS(magcal_coverage(g_trained, counts, MAGCAL_COVERAGE_BINS), MAGCAL_STATUS_OK);
    for (i = 0, sum = 0; i < MAGCAL_COVERAGE_BINS; i++) {
        sum += counts[i];
    }
    CHECK(sum == magcal_sample_count(g_trained));
    CHECK(sum == 720);
}

/* Which samples the last training rejected: a turn with a 20-degree
 * stretch of headings pushed off by a disturbance. */
static void test_rejected(void) {
    MagcalCalibrator *cal = new_or_die(NULL);
    MagcalReport report = MAGCAL_REPORT_INIT;
    uint8_t flags[800];
    size_t written = 12345, i, ones = 0, outside = 0;
    int k;

    /* Empty window: zero flags. */
    CHECK_STATUS(magcal_rejected(cal, flags, 800, &written), MAGCAL_STATUS_OK);
    CHECK(written == 0);

    for (k = 0; k < 720; k++) {
        double truth = 0.5 * k;
        double disturbance = (k >= 300 && k < 340) ? 15.0 : 0.0;
        CHECK_STATUS(magcal_add_sample(cal, compass_at(truth, 0.2) + noise(k) + disturbance,
                                       truth),
                     MAGCAL_STATUS_OK);
    }
    /* Before training nothing is rejected. */
    memset(flags, 7, sizeof flags);
    CHECK_STATUS(magcal_rejected(cal, flags, 800, &written), MAGCAL_STATUS_OK);
    CHECK(written == 720);
    for (i = 0, ones = 0; i < 720; i++) {
        ones += flags[i];
    }
    CHECK(ones == 0);
    CHECK(flags[720] == 7);

    CHECK_STATUS(magcal_train(cal, &report), MAGCAL_STATUS_OK);
    CHECK(report.samples_rejected >= 40);

    /* A size query, then the flags. */
    written = 0;
    CHECK_STATUS(magcal_rejected(cal, NULL, 0, &written), MAGCAL_STATUS_OK);
    CHECK(written == 720);
    memset(flags, 7, sizeof flags);
    CHECK_STATUS(magcal_rejected(cal, flags, 800, &written), MAGCAL_STATUS_OK);
    CHECK(written == 720);
    for (i = 0, ones = 0, outside = 0; i < 720; i++) {
        CHECK(flags[i] == 0 || flags[i] == 1);
        ones += flags[i];
        if (i < 300 || i >= 340) {
            outside += flags[i];
        }
    }
    CHECK(ones == report.samples_rejected);
    for (i = 300; i < 340; i++) {
        CHECK(flags[i] == 1);
    }
    CHECK(outside * 20 < 720); /* few clean samples lost */
    CHECK(flags[720] == 7);

    /* Too small a buffer: the size needed, nothing written. */
    memset(flags, 7, sizeof flags);
    written = 0;
    CHECK_STATUS(magcal_rejected(cal, flags, 719, &written), MAGCAL_STATUS_BUFFER_TOO_SMALL);
    CHECK_MESSAGE("720");
    CHECK(written == 720);
    CHECK(flags[0] == 7 && flags[718] == 7);

    /* A sample added after training is not judged yet. */
    CHECK_STATUS(magcal_add_sample(cal, 10.0, 10.0), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_rejected(cal, flags, 800, &written), MAGCAL_STATUS_OK);
    CHECK(written == 721 && flags[720] == 0 && flags[310] == 1);

    /* NULL handle or count. */
    written = 99;
    CHECK_STATUS(magcal_rejected(NULL, flags, 800, &written), MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("cal");
    CHECK(written == 99);
    CHECK_STATUS(magcal_rejected(cal, flags, 800, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("written");
    magcal_free(cal);
}

static void test_clear_keeps_model(void) {
    /* Train in a small window, clear the samples: the model stays. */
    MagcalConfig c = magcal_config_default();
    MagcalCalibrator *cal;
    MagcalReport r = MAGCAL_REPORT_INIT;
    double before[8], after[8];
    int i, ok = 1;

    c.max_samples = 360;
    cal = new_or_die(&c);
    add_turn(cal, 0.2, 0.0, 0.0); /* 720 added, the newest 360 kept: 180..360 */
    CHECK(magcal_sample_count(cal) == 360);
    CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_INSUFFICIENT_DATA); /* half a turn */
    for (i = 0; i < 720; i += 2) {                                         /* a sparse turn */
        magcal_add_sample(cal, compass_at(0.5 * i, 0.2) + noise(i), 0.5 * i);
    }
    CHECK(magcal_sample_count(cal) == 360);
    CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_OK);
    CHECK(r.samples_used == 360);
    for (i = 0; i < 8; i++) {
        CHECK_STATUS(magcal_correct(cal, 45.0 * i + 1.0, &before[i]), MAGCAL_STATUS_OK);
    }
    CHECK_STATUS(magcal_clear_samples(cal), MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 0);
    for (i = 0; i < 8; i++) {
        CHECK_STATUS(magcal_correct(cal, 45.0 * i + 1.0, &after[i]), MAGCAL_STATUS_OK);
        ok &= before[i] == after[i];
    }
    CHECK(ok);
    {
        double t;
        CHECK_STATUS(magcal_correct(cal, compass_at(250.0, 0.2), &t), MAGCAL_STATUS_OK);
        CHECK(fabs(wrap_180(t - 250.0)) < 0.5);
    }
    magcal_free(cal);
}

static void test_file_round_trip(void) {
    char path[4096], missing[4096], nodir[4096], garbage[4096];
    MagcalCalibrator *loaded = NULL;
    MagcalCalibrator *out;
    MagcalReport r = MAGCAL_REPORT_INIT;
    double d;
    size_t len = 0;
    char *text;

    path_in(path, sizeof path, g_dir, "model.json");
    path_in(missing, sizeof missing, g_dir, "missing.json");
    path_in(nodir, sizeof nodir, g_dir, "no/such/dir/model.json");
    path_in(garbage, sizeof garbage, g_dir, "garbage.json");

    CHECK_STATUS(magcal_save(g_trained, path), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_load(path, &loaded), MAGCAL_STATUS_OK);
    CHECK(loaded != NULL);
    if (loaded == NULL) {
        return;
    }
    CHECK(magcal_sample_count(loaded) == 0);
    CHECK(corrects_identically(loaded, g_trained));
    CHECK_STATUS(magcal_get_report(loaded, &r), MAGCAL_STATUS_OK);
    CHECK(reports_equal(&r, &g_report));
    text = read_file(path, &len);
    CHECK(text != NULL && len > 0);
    if (text != NULL) {
        text[len] = '\0';
        CHECK(strstr(text, "\"magcal-model\"") != NULL);
        free(text);
    }

    /* A loaded model can take samples and be trained again. */
    add_turn(loaded, 0.2, 0.0, 0.0);
    CHECK_STATUS(magcal_train(loaded, &r), MAGCAL_STATUS_OK);
    CHECK(corrects_identically(loaded, g_trained)); /* same config, seed and samples */

    /* Saving over an existing file works. */
    CHECK_STATUS(magcal_save(loaded, path), MAGCAL_STATUS_OK);
    magcal_free(loaded);
    loaded = NULL;

    /* A failing save over a good file leaves it intact and loadable. */
    CHECK_STATUS(magcal_save(g_fresh, path), MAGCAL_STATUS_NOT_TRAINED);
    CHECK_STATUS(magcal_load(path, &loaded), MAGCAL_STATUS_OK);
    CHECK(loaded != NULL && corrects_identically(loaded, g_trained));
    magcal_free(loaded);
    loaded = NULL;

    /* I/O errors. */
    CHECK_STATUS(magcal_save(g_trained, nodir), MAGCAL_STATUS_IO);
    out = g_fresh;
    CHECK_STATUS(magcal_load(missing, &out), MAGCAL_STATUS_IO);
    CHECK(out == g_fresh);
    CHECK_STATUS(magcal_load(nodir, &out), MAGCAL_STATUS_IO);
    CHECK_STATUS(magcal_load(g_dir, &out), MAGCAL_STATUS_IO); /* a directory */
    CHECK(out == g_fresh);

    /* A file that is not a model. */
    CHECK(write_file(garbage, "not json", 8));
    CHECK_STATUS(magcal_load(garbage, &out), MAGCAL_STATUS_FORMAT);
    CHECK(out == g_fresh);

    /* Paths that are not UTF-8: POSIX paths are bytes. */
    {
        char bytes[4096];
        double a = -1.0, b = -2.0;
        path_in(bytes, sizeof bytes, g_dir, "\xff\xfe.json");
        CHECK_STATUS(magcal_save(g_trained, bytes), MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_load(bytes, &out), MAGCAL_STATUS_OK);
        CHECK(out != g_fresh);
        if (out != g_fresh) {
            CHECK_STATUS(magcal_correct(g_trained, 12.5, &a), MAGCAL_STATUS_OK);
            CHECK_STATUS(magcal_correct(out, 12.5, &b), MAGCAL_STATUS_OK);
            CHECK(a == b);
            magcal_free(out);
            out = g_fresh;
        }
        CHECK(remove(bytes) == 0);
    }
    /* A path with no file name. */
    CHECK_STATUS(magcal_save(g_trained, ""), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_correct(g_trained, 1.0, &d), MAGCAL_STATUS_OK);
}

/* Replaces the first `from` in `text` (NUL-terminated) with `to`, into a new
 * malloc'ed string. */
static char *replace_once(const char *text, const char *from, const char *to) {
    const char *at = strstr(text, from);
    size_t head, n;
    char *out;
    if (at == NULL) {
        return NULL;
    }
    head = (size_t)(at - text);
    n = strlen(text) - strlen(from) + strlen(to);
    out = malloc(n + 1);
    if (out == NULL) {
        return NULL;
    }
    memcpy(out, text, head);
    strcpy(out + head, to);
    strcat(out, at + strlen(from));
    return out;
}

static void test_buffer_round_trip(void) {
    MagcalCalibrator *loaded = NULL;
    MagcalCalibrator *out;
    MagcalReport r = MAGCAL_REPORT_INIT;
    size_t need = 0, written, i;
    char *buf, *again, *text, *changed;
    char small[10];
    int untouched = 1;

    /* Size query, then the exact capacity. */
    CHECK_STATUS(magcal_save_to_buffer(g_trained, NULL, 0, &need), MAGCAL_STATUS_OK);
    CHECK(need > 100);
    buf = malloc(need);
    again = malloc(need);
    text = malloc(need + 1);
    if (buf == NULL || again == NULL || text == NULL) {
        fprintf(stderr, "out of memory\n");
        exit(2);
    }
    CHECK_STATUS(magcal_save_to_buffer(g_trained, NULL, 12345, &need), MAGCAL_STATUS_OK);
    written = 0;
    CHECK_STATUS(magcal_save_to_buffer(g_trained, buf, need, &written), MAGCAL_STATUS_OK);
    CHECK(written == need);

    /* Too small: the size needed is reported, the buffer untouched. */
    memset(small, '#', sizeof small);
    written = 0;
    CHECK_STATUS(magcal_save_to_buffer(g_trained, small, sizeof small, &written),
                 MAGCAL_STATUS_BUFFER_TOO_SMALL);
    CHECK(written == need);
    for (i = 0; i < sizeof small; i++) {
        untouched &= small[i] == '#';
    }
    CHECK(untouched);
    written = 0;
    CHECK_STATUS(magcal_save_to_buffer(g_trained, again, need - 1, &written),
                 MAGCAL_STATUS_BUFFER_TOO_SMALL);
    CHECK(written == need);

    /* Load it back: bit-identical corrections, the same report. */
    CHECK_STATUS(magcal_load_from_buffer(buf, need, &loaded), MAGCAL_STATUS_OK);
    CHECK(loaded != NULL);
    if (loaded != NULL) {
        CHECK(corrects_identically(loaded, g_trained));
        CHECK_STATUS(magcal_get_report(loaded, &r), MAGCAL_STATUS_OK);
        CHECK(reports_equal(&r, &g_report));
        CHECK(magcal_sample_count(loaded) == 0);
        /* and it saves to the same bytes */
        CHECK_STATUS(magcal_save_to_buffer(loaded, again, need, &written), MAGCAL_STATUS_OK);
        CHECK(written == need && memcmp(buf, again, need) == 0);
        magcal_free(loaded);
    }

    /* The buffer holds JSON, not NUL-terminated; make a C string of it. */
    memcpy(text, buf, need);
    text[need] = '\0';

    /* Not a model. */
    out = g_fresh;
    CHECK_STATUS(magcal_load_from_buffer("not json", 8, &out), MAGCAL_STATUS_FORMAT);
    CHECK_MESSAGE("JSON");
    CHECK_STATUS(magcal_load_from_buffer("", 0, &out), MAGCAL_STATUS_FORMAT);
    CHECK_STATUS(magcal_load_from_buffer("{\"a\": 1}", 8, &out), MAGCAL_STATUS_FORMAT);
    CHECK_STATUS(magcal_load_from_buffer("[1, 2, 3]", 9, &out), MAGCAL_STATUS_FORMAT);
    CHECK_STATUS(magcal_load_from_buffer("\"magcal-model\"", 14, &out), MAGCAL_STATUS_FORMAT);
    CHECK_STATUS(magcal_load_from_buffer(text, need / 2, &out), MAGCAL_STATUS_FORMAT);
    CHECK(out == g_fresh);

    /* A model of an unsupported version. */
    changed = replace_once(text, "\"version\": 1", "\"version\": 999");
    CHECK(changed != NULL);
    if (changed != NULL) {
        CHECK_STATUS(magcal_load_from_buffer(changed, strlen(changed), &out),
                     MAGCAL_STATUS_FORMAT);
        CHECK_MESSAGE("999");
        CHECK(out == g_fresh);
        free(changed);
    }
    /* The wrong format tag. */
    changed = replace_once(text, "\"magcal-model\"", "\"other-model\"");
    CHECK(changed != NULL);
    if (changed != NULL) {
        CHECK_STATUS(magcal_load_from_buffer(changed, strlen(changed), &out),
                     MAGCAL_STATUS_FORMAT);
        CHECK(out == g_fresh);
        free(changed);
    }
    /* An out-of-range config inside the model. */
    changed = replace_once(text, "\"hidden_neurons\": 12", "\"hidden_neurons\": 0");
    CHECK(changed != NULL);
    if (changed != NULL) {
        CHECK_STATUS(magcal_load_from_buffer(changed, strlen(changed), &out),
                     MAGCAL_STATUS_FORMAT);
        CHECK(out == g_fresh);
        free(changed);
    }
    /* The unchanged text still loads (the edits above were the only fault). */
    loaded = NULL;
    CHECK_STATUS(magcal_load_from_buffer(text, need, &loaded), MAGCAL_STATUS_OK);
    magcal_free(loaded);

    free(text);
    free(again);
    free(buf);
}

/* Rotates a navigation-frame field (north, east, down) into the body frame
 * (x forward, y right, z down) of a vehicle with the given attitude:
 * m = Rx(roll)^T Ry(pitch)^T Rz(heading)^T n. */
static void body_field(const double n[3], double heading, double pitch, double roll,
                       double m[3]) {
    double cp = cos(deg2rad(heading)), sp = sin(deg2rad(heading));
    double ct = cos(deg2rad(pitch)), st = sin(deg2rad(pitch));
    double cr = cos(deg2rad(roll)), sr = sin(deg2rad(roll));
    double x1 = cp * n[0] + sp * n[1], y1 = -sp * n[0] + cp * n[1], z1 = n[2];
    double x2 = ct * x1 - st * z1, y2 = y1, z2 = st * x1 + ct * z1;
    m[0] = x2;
    m[1] = cr * y2 + sr * z2;
    m[2] = -sr * y2 + cr * z2;
}

/* A tilted magnetometer with hard iron (4, -3, 1) in the body frame, on a
 * vehicle whose pitch and roll follow its heading. */
static void distorted_reading(const double n[3], double heading, double m[3], double *pitch,
                              double *roll) {
    *pitch = 15.0 * sin(deg2rad(3.0 * heading));
    *roll = -10.0 * cos(deg2rad(2.0 * heading));
    body_field(n, heading, *pitch, *roll, m);
    m[0] += 4.0;
    m[1] -= 3.0;
    m[2] += 1.0;
}

/* MagcalConfig and MagcalReport can grow: hand-made structs of an older
 * program (ending before `reserved`) and of a newer one (more fields). */
static void test_structs_can_grow(void) {
    MagcalConfig def = magcal_config_default();
    MagcalConfig c;
    MagcalCalibrator *cal = NULL;
    MagcalCalibrator *out;
    struct {
        MagcalConfig base;
        uint64_t future[4];
    } newer_config;
    struct {
        MagcalReport base;
        unsigned char future[64];
    } newer_report;
    MagcalReport older, sentinel;
    size_t k;
    int all_zero;
    int i;

    CHECK(def.struct_size == sizeof(MagcalConfig));
    all_zero = 1;
    for (k = 0; k < sizeof def.reserved / sizeof def.reserved[0]; k++) {
        all_zero = all_zero && def.reserved[k] == 0;
    }
    CHECK(all_zero);

    /* An older program's config ends before `reserved`; what lies beyond
     * its struct_size is not read. Its values are used: a harmonic series
     * of order 3 asks for 7 samples. */
    {
        union {
            MagcalConfig config;
            unsigned char bytes[sizeof(MagcalConfig)];
        } older_config;
        memset(older_config.bytes, 0xEE, sizeof older_config.bytes);
        c = def;
        c.model = MAGCAL_MODEL_HARMONIC;
        c.harmonic_order = 3;
        c.struct_size = offsetof(MagcalConfig, reserved);
        memcpy(older_config.bytes, &c, offsetof(MagcalConfig, reserved));
        CHECK_STATUS(magcal_new(&older_config.config, &cal), MAGCAL_STATUS_OK);
        for (i = 0; i < 5; i++) {
            magcal_add_sample(cal, 72.0 * i, 72.0 * i);
        }
        CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_INSUFFICIENT_DATA);
        CHECK_MESSAGE("need at least 7 for a harmonic series of order 3");
        magcal_free(cal);
        cal = NULL;
    }

    /* Sizes no MagcalConfig has: refused, `out` untouched. */
    c = def;
    c.struct_size = 0;
    out = g_fresh;
    CHECK_STATUS(magcal_new(&c, &out), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("struct_size");
    CHECK(out == g_fresh);
    c.struct_size = offsetof(MagcalConfig, harmonic_order);
    CHECK_STATUS(magcal_new(&c, &out), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("magcal_config_default");
    CHECK(out == g_fresh);

    /* A newer program's bigger config: its unknown fields at zero mean the
     * defaults; set, they are refused, never ignored. */
    memset(&newer_config, 0, sizeof newer_config);
    newer_config.base = def;
    newer_config.base.struct_size = sizeof newer_config;
    CHECK_STATUS(magcal_new(&newer_config.base, &cal), MAGCAL_STATUS_OK);
    magcal_free(cal);
    cal = NULL;
    newer_config.future[2] = 1;
    CHECK_STATUS(magcal_new(&newer_config.base, &out), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("newer");
    CHECK(out == g_fresh);
    /* ...and so is a field of a newer version in the reserved space. */
    c = def;
    c.reserved[3] = 42;
    CHECK_STATUS(magcal_new(&c, &out), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("does not know");
    CHECK(out == g_fresh);

    /* An older program's report: filled as far as its struct_size, not a
     * byte further. */
    memset(&older, 0xA5, sizeof older);
    older.struct_size = offsetof(MagcalReport, reserved);
    CHECK_STATUS(magcal_get_report(g_trained, &older), MAGCAL_STATUS_OK);
    CHECK(older.struct_size == offsetof(MagcalReport, reserved));
    CHECK(older.samples_used == g_report.samples_used);
    CHECK(older.cv_rms_deg == g_report.cv_rms_deg);
    CHECK(older.samples_dropped == g_report.samples_dropped);
    CHECK(((const unsigned char *)&older)[offsetof(MagcalReport, reserved)] == 0xA5);
    /* 0.2.0's report ended where aux_inputs begins. */
    memset(&older, 0xA5, sizeof older);
    older.struct_size = offsetof(MagcalReport, aux_inputs);
    CHECK_STATUS(magcal_get_report(g_trained, &older), MAGCAL_STATUS_OK);
    CHECK(older.struct_size == offsetof(MagcalReport, aux_inputs));
    CHECK(older.signature_change_sample == g_report.signature_change_sample);
    CHECK(((const unsigned char *)&older)[offsetof(MagcalReport, aux_inputs)] == 0xA5);
    CHECK(((const unsigned char *)&older)[sizeof older - 1] == 0xA5);

    /* A newer program's report: this library fills what it knows, zeroes
     * the rest, and says how much it filled. */
    memset(&newer_report, 0xA5, sizeof newer_report);
    newer_report.base.struct_size = sizeof newer_report;
    CHECK_STATUS(magcal_get_report(g_trained, &newer_report.base), MAGCAL_STATUS_OK);
    CHECK(newer_report.base.struct_size == sizeof(MagcalReport));
    CHECK(reports_equal(&newer_report.base, &g_report));
    all_zero = 1;
    for (k = 0; k < sizeof newer_report.future; k++) {
        all_zero = all_zero && newer_report.future[k] == 0;
    }
    for (k = 0; k < sizeof newer_report.base.reserved / sizeof newer_report.base.reserved[0];
         k++) {
        all_zero = all_zero && newer_report.base.reserved[k] == 0;
    }
    CHECK(all_zero);

    /* A report whose struct_size was never set: refused before training,
     * so no model is left behind an error, and the report untouched. */
    memset(&sentinel, 0, sizeof sentinel);
    cal = new_or_die(NULL);
    add_turn(cal, 0.2, 0.0, 0.0);
    older = sentinel;
    CHECK_STATUS(magcal_train(cal, &older), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("MAGCAL_REPORT_INIT");
    CHECK(memcmp(&older, &sentinel, sizeof older) == 0);
    {
        double d = -1.0;
        CHECK_STATUS(magcal_correct(cal, 10.0, &d), MAGCAL_STATUS_NOT_TRAINED);
    }
    CHECK_STATUS(magcal_get_report(g_trained, &older), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(memcmp(&older, &sentinel, sizeof older) == 0);
    magcal_free(cal);
}

/* A level car whose hard iron (3 times the horizontal field) outweighs the
 * Earth's: heading models are refused, the field model calibrates it, and
 * magcal_correct_mag corrects its readings. */
static void car_reading(double truth_deg, double *m) {
    double psi = (truth_deg + 14.0) * PI / 180.0; /* declination -14 */
    m[0] = 1.1 * cos(psi) + 0.1 * sin(psi) + 2.4;
    m[1] = -0.9 * sin(psi) + 0.05 * cos(psi) - 1.8;
    m[2] = 2.2 + 0.7;
}

static void test_field_model(void) {
    MagcalConfig c = magcal_config_default();
    MagcalConfig hc = magcal_config_default();
    MagcalCalibrator *field = NULL;
    MagcalCalibrator *heading = NULL;
    MagcalCalibrator *automatic = NULL;
    MagcalCalibrator *free_cal = NULL;
    MagcalReport r = MAGCAL_REPORT_INIT;
    MagcalReport ra = MAGCAL_REPORT_INIT;
    double mx[360], my[360], mz[360], roll[360], pitch[360], out[360];
    double m[3], d = -1.0, worst = 0.0;
    int i;

    CHECK(c.model == MAGCAL_MODEL_AUTO); /* the default: the samples choose */
    c.model = MAGCAL_MODEL_FIELD;
    hc.model = MAGCAL_MODEL_NETWORK;
    CHECK_STATUS(magcal_new(&c, &field), MAGCAL_STATUS_OK);
    heading = new_or_die(&hc);
    automatic = new_or_die(NULL);
    free_cal = new_or_die(NULL);
    for (i = 0; i < 720; i++) {
        double truth = 0.5 * i;
        car_reading(truth, m);
        CHECK_STATUS(magcal_add_mag_sample(field, m[0], m[1], m[2], 0.0, 0.0, truth),
                     MAGCAL_STATUS_OK);
        magcal_add_mag_sample(heading, m[0], m[1], m[2], 0.0, 0.0, truth);
        magcal_add_mag_sample(automatic, m[0], m[1], m[2], 0.0, 0.0, truth);
        CHECK_STATUS(magcal_add_field_sample(free_cal, m[0], m[1], m[2], 0.0, 0.0),
                     MAGCAL_STATUS_OK);
    }
    CHECK_STATUS(magcal_train(heading, NULL), MAGCAL_STATUS_INSUFFICIENT_DATA);
    CHECK_MESSAGE("magcal_add_mag_sample");
    CHECK_MESSAGE("MAGCAL_MODEL_FIELD");
    /* The default trains the field model on field samples. */
    CHECK_STATUS(magcal_train(automatic, &ra), MAGCAL_STATUS_OK);
    CHECK(ra.model == MAGCAL_MODEL_FIELD && ra.field_reference_free == 0);
    CHECK(ra.field_coverage == 1.0 && ra.field_residual_deg < 0.01);
    /* Each correction can come with its accuracy: the calibration's own
     * error, and more for a reading whose field is off the fitted one. */
    {
        double h = -1.0, h2 = -1.0, acc = -1.0, acc_off = -1.0, same = -1.0;
        car_reading(100.0, m);
        CHECK_STATUS(magcal_correct_mag_with_accuracy(automatic, m[0], m[1], m[2], 0.0, 0.0,
                                                      &h, &acc),
                     MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct_mag(automatic, m[0], m[1], m[2], 0.0, 0.0, &h2),
                     MAGCAL_STATUS_OK);
        CHECK(h == h2 && acc > 0.0 && acc < 1.0);
        CHECK_STATUS(magcal_correct_mag_with_accuracy(automatic, m[0] + 0.3, m[1], m[2], 0.0,
                                                      0.0, &h, &acc_off),
                     MAGCAL_STATUS_OK);
        CHECK(acc_off > 10.0 * acc);
        CHECK_STATUS(magcal_correct_mag_with_accuracy(automatic, m[0], m[1], m[2], 0.0, 0.0,
                                                      &same, &same),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK(same == -1.0);
        CHECK_STATUS(magcal_correct_mag_with_accuracy(automatic, m[0], m[1], m[2], 0.0, 0.0,
                                                      &h, NULL),
                     MAGCAL_STATUS_NULL_POINTER);
        CHECK_STATUS(magcal_correct_mag_with_accuracy(automatic, NAN, m[1], m[2], 0.0, 0.0, &h,
                                                      &acc),
                     MAGCAL_STATUS_INVALID_ARGUMENT);
        CHECK_STATUS(magcal_correct_with_accuracy(g_trained, 100.0, &h, &acc), MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct(g_trained, 100.0, &h2), MAGCAL_STATUS_OK);
        CHECK(h == h2 && acc == g_report.cv_rms_deg);
        CHECK_STATUS(magcal_correct_with_accuracy(g_fresh, 100.0, &h, &acc),
                     MAGCAL_STATUS_NOT_TRAINED);
        CHECK_STATUS(magcal_correct_with_accuracy(NULL, 100.0, &h, &acc),
                     MAGCAL_STATUS_NULL_POINTER);
    }
    /* Without a reference: the ellipse of the readings, magnetic heading. */
    CHECK_STATUS(magcal_train(free_cal, &ra), MAGCAL_STATUS_OK);
    CHECK(ra.model == MAGCAL_MODEL_HARD_SOFT_IRON && ra.field_reference_free == 1);
    CHECK(fabs(ra.hard_iron[0] - 2.4) < 1e-3 && fabs(ra.hard_iron[1] + 1.8) < 1e-3);
    CHECK(ra.offset_deg == 0.0);
    {
        /* One constant offset (declination and the soft iron's rotation)
         * from the true heading, the same at every heading. */
        double first = 0.0, spread = 0.0, h = -1.0;
        for (i = 0; i < 360; i++) {
            double e;
            car_reading(i + 0.5, m);
            CHECK_STATUS(magcal_correct_mag(free_cal, m[0], m[1], m[2], 0.0, 0.0, &h),
                         MAGCAL_STATUS_OK);
            e = wrap_180(h - (i + 0.5));
            if (i == 0) {
                first = e;
            }
            if (fabs(wrap_180(e - first)) > spread) {
                spread = fabs(wrap_180(e - first));
            }
        }
        CHECK(spread < 1e-6);
        CHECK(fabs(first) > 5.0);
    }
    CHECK_STATUS(magcal_add_field_sample(free_cal, NAN, 0.0, 0.0, 0.0, 0.0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("mx");
    CHECK_STATUS(magcal_add_field_sample(free_cal, 1.0, 0.0, 0.0, 0.0, 91.0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_add_field_sample(NULL, 1.0, 0.0, 0.0, 0.0, 0.0),
                 MAGCAL_STATUS_NULL_POINTER);
    magcal_free(automatic);
    magcal_free(free_cal);
    CHECK_STATUS(magcal_train(field, &r), MAGCAL_STATUS_OK);
    CHECK(r.samples_used == 720 && r.samples_rejected == 0);
    /* The report says what the field model learnt of the sensor. */
    CHECK(r.model == MAGCAL_MODEL_FIELD);
    CHECK(fabs(r.hard_iron[0] - 2.4) < 1e-3 && fabs(r.hard_iron[1] + 1.8) < 1e-3);
    CHECK(fabs(r.field_strength - sqrt(0.995)) < 1e-3);
    CHECK(r.field_variant == MAGCAL_FIELD_LEVELLED); /* a level car */
    CHECK(r.hard_iron[2] == 0.0 && r.soft_iron[2] == 0.0 && r.soft_iron[8] == 0.0);
    CHECK(r.field_residual < 1e-3);
    CHECK(g_report.model == MAGCAL_MODEL_NETWORK && g_report.field_strength == 0.0);
    CHECK(g_report.field_variant == MAGCAL_FIELD_NONE);

    /* A field model corrects readings, not compass headings. */
    CHECK_STATUS(magcal_correct(field, 100.0, &d), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("magcal_correct_mag");
    CHECK(d == -1.0);
    for (i = 0; i < 360; i++) {
        double truth = i + 0.25, h = -1.0;
        car_reading(truth, m);
        mx[i] = m[0];
        my[i] = m[1];
        mz[i] = m[2];
        roll[i] = 0.0;
        pitch[i] = 0.0;
        CHECK_STATUS(magcal_correct_mag(field, m[0], m[1], m[2], 0.0, 0.0, &h),
                     MAGCAL_STATUS_OK);
        if (fabs(wrap_180(h - truth)) > worst) {
            worst = fabs(wrap_180(h - truth));
        }
        out[i] = -1.0;
    }
    CHECK(worst < 0.05);
    CHECK_STATUS(magcal_correct_mag_batch(field, mx, my, mz, roll, pitch, out, 360),
                 MAGCAL_STATUS_OK);
    {
        int same = 1;
        for (i = 0; i < 360; i++) {
            double h = -1.0;
            magcal_correct_mag(field, mx[i], my[i], mz[i], 0.0, 0.0, &h);
            same = same && h == out[i];
        }
        CHECK(same);
    }
    /* All or nothing; NULLs; the empty batch. */
    pitch[7] = NAN;
    for (i = 0; i < 360; i++) {
        out[i] = -1.0;
    }
    CHECK_STATUS(magcal_correct_mag_batch(field, mx, my, mz, roll, pitch, out, 360),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("reading 7");
    CHECK(out[0] == -1.0 && out[359] == -1.0);
    CHECK_STATUS(magcal_correct_mag_batch(field, mx, NULL, mz, roll, pitch, out, 360),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("my");
    CHECK_STATUS(magcal_correct_mag_batch(field, NULL, NULL, NULL, NULL, NULL, NULL, 0),
                 MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_correct_mag(field, NAN, 0.0, 0.0, 0.0, 0.0, &d),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_correct_mag(field, 1.0, 0.0, 0.0, 0.0, 0.0, NULL),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_mag(NULL, 1.0, 0.0, 0.0, 0.0, 0.0, &d),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_mag(g_fresh, 1.0, 0.0, 0.0, 0.0, 0.0, &d),
                 MAGCAL_STATUS_NOT_TRAINED);
    /* A heading model corrects a reading's compass heading. */
    {
        double h = -1.0, c_deg = -1.0, t = -2.0;
        CHECK_STATUS(magcal_compass_heading(0.3, -0.2, 0.5, 4.0, -3.0, &c_deg), MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct_mag(g_trained, 0.3, -0.2, 0.5, 4.0, -3.0, &h),
                     MAGCAL_STATUS_OK);
        CHECK_STATUS(magcal_correct(g_trained, c_deg, &t), MAGCAL_STATUS_OK);
        CHECK(h == t);
    }
    magcal_free(field);
    magcal_free(heading);
}

/* The car of test_field_model with a field that follows a current: 0.004
 * of the field per amp forward, -0.002 to the right, 0.003 down. */
static double aux_current(int i) { return 40.0 + 35.0 * sin(0.37 * i) + 20.0 * cos(0.011 * i); }

static void aux_reading(double truth_deg, double amps, double *m) {
    car_reading(truth_deg, m);
    m[0] += 0.004 * amps;
    m[1] -= 0.002 * amps;
    m[2] += 0.003 * amps;
}

static void test_aux_inputs(void) {
    enum { N = 720 };
    static double mx[N], my[N], mz[N], roll[N], pitch[N], ref[N], amps[N], out[N];
    MagcalConfig c = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    MagcalCalibrator *plain = NULL;
    MagcalCalibrator *loaded = NULL;
    MagcalReport r = MAGCAL_REPORT_INIT;
    double m[3], h = -1.0, acc = -1.0, worst = 0.0, saved;
    static char buf[1 << 20];
    size_t written = 0;
    int i;

    CHECK(c.aux_inputs == 0);
    c.aux_inputs = 5;
    CHECK_STATUS(magcal_new(&c, &cal), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("aux_inputs");
    c.aux_inputs = 1;
    c.model = MAGCAL_MODEL_NETWORK;
    CHECK_STATUS(magcal_new(&c, &cal), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("field model");
    c.model = MAGCAL_MODEL_AUTO;
    cal = new_or_die(&c);
    for (i = 0; i < N; i++) {
        ref[i] = 0.5 * i;
        amps[i] = aux_current(i);
        aux_reading(ref[i], amps[i], m);
        mx[i] = m[0];
        my[i] = m[1];
        mz[i] = m[2];
        roll[i] = 0.0;
        pitch[i] = 0.0;
    }
    /* Every element is checked before any sample is added. */
    saved = amps[5];
    amps[5] = NAN;
    CHECK_STATUS(magcal_add_mag_samples_aux(cal, mx, my, mz, roll, pitch, ref, amps, 1, N),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("sample 5");
    CHECK(magcal_sample_count(cal) == 0);
    amps[5] = saved;
    CHECK_STATUS(magcal_add_mag_samples_aux(cal, mx, my, mz, roll, pitch, ref, amps, 2, N),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("n_aux");
    CHECK_STATUS(magcal_add_mag_samples_aux(cal, mx, my, mz, roll, pitch, ref, NULL, 1, N),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_add_mag_sample(cal, mx[0], my[0], mz[0], 0.0, 0.0, 0.0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("auxiliary inputs");
    CHECK_STATUS(magcal_add_mag_sample_aux(cal, mx[0], my[0], mz[0], 0.0, 0.0, 0.0, amps, 0),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(magcal_sample_count(cal) == 0);
    CHECK_STATUS(magcal_add_mag_samples_aux(cal, mx, my, mz, roll, pitch, ref, amps, 1, N),
                 MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == N);
    CHECK_STATUS(magcal_train(cal, &r), MAGCAL_STATUS_OK);
    CHECK(r.struct_size == sizeof r);
    CHECK(r.aux_inputs == 1 && r.aux_state[0] == MAGCAL_AUX_FITTED && r.aux_state[1] == 0);
    /* Level: the horizontal offset per amp, the vertical one not observable. */
    CHECK(fabs(r.aux_per_unit[0] - 0.004) < 2e-4 && fabs(r.aux_per_unit[1] + 0.002) < 2e-4);
    CHECK(r.aux_per_unit[2] == 0.0 && r.aux_per_unit[3] == 0.0);
    CHECK(r.aux_heading_error_deg[0] > 1.0 && r.aux_spread[0] > 10.0);
    /* Corrections take the current again, and only with the right count. */
    for (i = 0; i < N; i += 7) {
        double truth = 0.5 * i + 0.25, a = aux_current(3 * i + 1);
        aux_reading(truth, a, m);
        CHECK_STATUS(magcal_correct_mag_aux(cal, m[0], m[1], m[2], 0.0, 0.0, &a, 1, &h),
                     MAGCAL_STATUS_OK);
        if (fabs(wrap_180(h - truth)) > worst) {
            worst = fabs(wrap_180(h - truth));
        }
    }
    CHECK(worst < 0.5);
    h = -1.0;
    CHECK_STATUS(magcal_correct_mag_aux(cal, m[0], m[1], m[2], 0.0, 0.0, NULL, 0, &h),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("takes 1");
    CHECK(h == -1.0);
    CHECK_STATUS(magcal_correct_mag(cal, m[0], m[1], m[2], 0.0, 0.0, &h),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_correct_mag_aux(cal, m[0], m[1], m[2], 0.0, 0.0, NULL, 1, &h),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_correct_mag_with_accuracy_aux(cal, mx[9], my[9], mz[9], 0.0, 0.0,
                                                      &amps[9], 1, &h, &acc),
                 MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(h - ref[9])) < 0.5 && acc > 0.0 && acc < 2.0);
    /* The batch form gives each reading's single correction, to the bit. */
    CHECK_STATUS(magcal_correct_mag_batch_aux(cal, mx, my, mz, roll, pitch, amps, 1, out, N),
                 MAGCAL_STATUS_OK);
    for (i = 0; i < N; i += 31) {
        magcal_correct_mag_aux(cal, mx[i], my[i], mz[i], 0.0, 0.0, &amps[i], 1, &h);
        CHECK(h == out[i]);
    }
    /* The offsets go into the model file, and out again. */
    CHECK_STATUS(magcal_save_to_buffer(cal, buf, sizeof buf, &written), MAGCAL_STATUS_OK);
    CHECK(strstr(buf, "\"aux\"") != NULL);
    CHECK_STATUS(magcal_load_from_buffer(buf, written, &loaded), MAGCAL_STATUS_OK);
    magcal_correct_mag_aux(loaded, mx[3], my[3], mz[3], 0.0, 0.0, &amps[3], 1, &h);
    CHECK(h == out[3]);
    /* The C export writes the inputs' forms (tests/export_c.rs runs them). */
    CHECK_STATUS(magcal_export_c(cal, "car", buf, sizeof buf, &written), MAGCAL_STATUS_OK);
    CHECK(strstr(buf, "car_correct_mag_aux(") != NULL);
    CHECK(strstr(buf, "#define CAR_AUX_INPUTS 1") != NULL);

    /* Batch adds of field samples without inputs: all or nothing. */
    plain = new_or_die(NULL);
    pitch[3] = 95.0;
    CHECK_STATUS(magcal_add_field_samples(plain, mx, my, mz, roll, pitch, N),
                 MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_MESSAGE("sample 3");
    CHECK(magcal_sample_count(plain) == 0);
    pitch[3] = 0.0;
    CHECK_STATUS(magcal_add_field_samples(plain, mx, my, mz, roll, pitch, N), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_add_mag_samples(plain, mx, my, mz, roll, pitch, ref, N),
                 MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(plain) == 2 * N);
    CHECK_STATUS(magcal_add_mag_samples(plain, NULL, NULL, NULL, NULL, NULL, NULL, 0),
                 MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_add_mag_samples(plain, mx, NULL, mz, roll, pitch, ref, N),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_add_mag_samples(NULL, mx, my, mz, roll, pitch, ref, N),
                 MAGCAL_STATUS_NULL_POINTER);
    magcal_free(plain);
    magcal_free(loaded);
    magcal_free(cal);
}

static void test_compass_heading(void) {
    double h;
    const double field[3] = {20.0, 0.0, 45.0}; /* horizontal 20 north, 45 down */
    double m[3];
    int i, ok;

    /* Level, the four cardinal directions. */
    CHECK_STATUS(magcal_compass_heading(1.0, 0.0, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h) < 1e-12 && in_circle(h));
    CHECK_STATUS(magcal_compass_heading(0.0, -1.0, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h - 90.0) < 1e-12);
    CHECK_STATUS(magcal_compass_heading(-1.0, 0.0, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h - 180.0) < 1e-12);
    CHECK_STATUS(magcal_compass_heading(0.0, 1.0, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h - 270.0) < 1e-12);
    CHECK_STATUS(magcal_compass_heading(1.0, -1.0, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h - 45.0) < 1e-12);
    /* Just west of north stays below 360. */
    CHECK_STATUS(magcal_compass_heading(1.0, 1e-17, 0.5, 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(in_circle(h));

    /* Tilted: the given attitude comes back. */
    body_field(field, 30.0, 10.0, -20.0, m);
    CHECK_STATUS(magcal_compass_heading(m[0], m[1], m[2], -20.0, 10.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(h - 30.0) < 1e-9);
    /* Without the tilt the heading would be wrong: the tilt is used. */
    CHECK_STATUS(magcal_compass_heading(m[0], m[1], m[2], 0.0, 0.0, &h), MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(h - 30.0)) > 1.0);

    /* Many attitudes, across the seam. */
    ok = 1;
    for (i = 0; i < 200; i++) {
        double heading = 1.8 * i + 0.3 * (i % 3) - 0.3;
        double pitch = -80.0 + 0.8 * i;
        double roll = 170.0 - 1.7 * i;
        double want = wrap_360(heading);
        body_field(field, heading, pitch, roll, m);
        if (magcal_compass_heading(m[0], m[1], m[2], roll, pitch, &h) != MAGCAL_STATUS_OK ||
            !in_circle(h) || fabs(wrap_180(h - want)) > 1e-9) {
            ok = 0;
            fprintf(stderr, "  heading %.3f pitch %.3f roll %.3f: got %.12f\n", heading, pitch,
                    roll, h);
        }
    }
    CHECK(ok);

    /* add_mag_sample takes the same heading: one turn of tilted readings
     * from a distorted magnetometer trains like heading samples do. */
    {
        MagcalCalibrator *cal = new_or_die(NULL);
        double corrected;
        uint32_t counts[MAGCAL_COVERAGE_BINS];
        ok = 1;
        for (i = 0; i < 720; i++) {
            double truth = 0.5 * i, pitch, roll;
            distorted_reading(field, truth, m, &pitch, &roll);
            ok &= magcal_add_mag_sample(cal, m[0], m[1], m[2], roll, pitch, truth) ==
                  MAGCAL_STATUS_OK;
        }
        CHECK(ok);
        CHECK(magcal_sample_count(cal) == 720);
        CHECK_STATUS(magcal_coverage(cal, counts, MAGCAL_COVERAGE_BINS), MAGCAL_STATUS_OK);
        CHECK(counts[0] == 20 && counts[35] == 20);
        CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_OK);
        /* A reading between the samples, at heading 200.25. */
        {
            double pitch, roll;
            distorted_reading(field, 200.25, m, &pitch, &roll);
            CHECK_STATUS(magcal_compass_heading(m[0], m[1], m[2], roll, pitch, &h),
                         MAGCAL_STATUS_OK);
        }
        CHECK(fabs(wrap_180(h - 200.25)) > 1.0); /* the raw compass is off */
        CHECK_STATUS(magcal_correct(cal, h, &corrected), MAGCAL_STATUS_OK);
        CHECK(fabs(wrap_180(corrected - 200.25)) < 0.5);
        magcal_free(cal);
    }
}

/* magcal_add_samples: many pairs at once, all or nothing. */
static void test_add_samples(void) {
    MagcalCalibrator *cal = new_or_die(NULL);
    double compass[3] = {1.0, 2.0, 370.0};
    double reference[3] = {3.0, 4.0, -5.0};
    double bad[2] = {1.0, 0.0};
    uint32_t counts[MAGCAL_COVERAGE_BINS];
    bad[1] = NAN;
    CHECK_STATUS(magcal_add_samples(cal, compass, reference, 3), MAGCAL_STATUS_OK);
    CHECK(magcal_sample_count(cal) == 3);
    CHECK_STATUS(magcal_add_samples(cal, bad, reference, 2), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK_STATUS(magcal_add_samples(cal, compass, bad, 2), MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(magcal_sample_count(cal) == 3); /* nothing added by the failed calls */
    CHECK_STATUS(magcal_add_samples(cal, NULL, NULL, 0), MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_add_samples(cal, NULL, reference, 1), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_add_samples(cal, compass, NULL, 1), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_add_samples(NULL, compass, reference, 1), MAGCAL_STATUS_NULL_POINTER);
    CHECK_STATUS(magcal_coverage(cal, counts, MAGCAL_COVERAGE_BINS), MAGCAL_STATUS_OK);
    /* references 3, 4 and 355 (from -5) */
    CHECK(counts[0] == 2 && counts[35] == 1);
    magcal_free(cal);
}

/* Adds the samples of truth [from, to) degrees, step 0.5, of the compass
 * with `bias_x`; 1 if every add succeeded. */
static int add_arc(MagcalCalibrator *cal, double bias_x, int from, int to) {
    int i, ok = 1;
    for (i = 2 * from; i < 2 * to; i++) {
        double truth = 0.5 * i;
        ok = ok && magcal_add_sample(cal, compass_at(truth, bias_x) + noise(i), truth) ==
                       MAGCAL_STATUS_OK;
    }
    return ok;
}

static void test_retrain_every(void) {
    MagcalConfig def = magcal_config_default();
    MagcalConfig c = def;
    MagcalCalibrator *cal;
    MagcalStatus status = -1;
    const char *message = NULL;
    uint64_t trainings = 99;
    MagcalReport r = MAGCAL_REPORT_INIT, trained = MAGCAL_REPORT_INIT;
    double t;

    /* The library trains itself every 240 samples. */
    c.retrain_every = 240;
    cal = new_or_die(&c);
    CHECK_STATUS(magcal_last_training(cal, &status, &message, &trainings), MAGCAL_STATUS_OK);
    CHECK(status == MAGCAL_STATUS_OK && message != NULL && message[0] == '\0');
    CHECK(trainings == 0);

    /* A third of a turn: the training the 240th add set off refuses (a
     * gap); the add itself succeeded and kept its sample. */
    CHECK(add_arc(cal, 0.2, 0, 120));
    CHECK(magcal_sample_count(cal) == 240);
    CHECK_STATUS(magcal_last_training(cal, &status, &message, &trainings), MAGCAL_STATUS_OK);
    CHECK(status == MAGCAL_STATUS_INSUFFICIENT_DATA);
    CHECK(message != NULL && strstr(message, "gap") != NULL);
    CHECK(trainings == 1);
    CHECK_STATUS(magcal_get_report(cal, &r), MAGCAL_STATUS_NOT_TRAINED);

    /* The whole turn: trained by the 720th add, magcal_train never called. */
    CHECK(add_arc(cal, 0.2, 120, 360));
    CHECK_STATUS(magcal_last_training(cal, &status, &message, &trainings), MAGCAL_STATUS_OK);
    CHECK(status == MAGCAL_STATUS_OK && message[0] == '\0' && trainings == 3);
    CHECK_STATUS(magcal_get_report(cal, &trained), MAGCAL_STATUS_OK);
    CHECK(trained.samples_used == 720);
    CHECK_STATUS(magcal_correct(cal, compass_at(123.0, 0.2), &t), MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(t - 123.0)) < 0.5);

    /* A refused scheduled training keeps the model in use. */
    CHECK_STATUS(magcal_clear_samples(cal), MAGCAL_STATUS_OK);
    CHECK(add_arc(cal, 0.2, 200, 320));
    CHECK_STATUS(magcal_last_training(cal, &status, &message, &trainings), MAGCAL_STATUS_OK);
    CHECK(status == MAGCAL_STATUS_INSUFFICIENT_DATA && trainings == 4);
    CHECK_STATUS(magcal_get_report(cal, &r), MAGCAL_STATUS_OK);
    CHECK(reports_equal(&r, &trained));
    CHECK_STATUS(magcal_correct(cal, compass_at(123.0, 0.2), &t), MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(t - 123.0)) < 0.5);
    /* A called training is recorded too, and restarts the count. */
    CHECK_STATUS(magcal_train(cal, NULL), MAGCAL_STATUS_INSUFFICIENT_DATA);
    CHECK_STATUS(magcal_last_training(cal, &status, NULL, &trainings), MAGCAL_STATUS_OK);
    CHECK(status == MAGCAL_STATUS_INSUFFICIENT_DATA && trainings == 5);
    CHECK(add_arc(cal, 0.2, 0, 119));
    CHECK_STATUS(magcal_last_training(cal, &status, NULL, &trainings), MAGCAL_STATUS_OK);
    CHECK(trainings == 5);

    /* Only `cal` and `status` are required. */
    CHECK_STATUS(magcal_last_training(NULL, &status, NULL, NULL), MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("cal");
    CHECK_STATUS(magcal_last_training(cal, NULL, &message, &trainings),
                 MAGCAL_STATUS_NULL_POINTER);
    CHECK_MESSAGE("status");
    magcal_free(cal);

    /* A program built against 0.2.0 has no retrain_every: its struct ends
     * where the field begins, and it gets no scheduled training. */
    {
        union {
            MagcalConfig config;
            unsigned char bytes[sizeof(MagcalConfig)];
        } older;
        memset(older.bytes, 0xEE, sizeof older.bytes);
        c = def;
        c.struct_size = offsetof(MagcalConfig, retrain_every);
        memcpy(older.bytes, &c, offsetof(MagcalConfig, retrain_every));
        CHECK_STATUS(magcal_new(&older.config, &cal), MAGCAL_STATUS_OK);
        CHECK(add_arc(cal, 0.2, 0, 360));
        CHECK_STATUS(magcal_last_training(cal, &status, NULL, &trainings), MAGCAL_STATUS_OK);
        CHECK(trainings == 0);
        magcal_free(cal);
    }
}

/* Background refits: the adds return, the library's thread trains, and
 * magcal_last_training tells each outcome. */
static void test_background_refits(void) {
    MagcalConfig c = magcal_config_default();
    MagcalCalibrator *cal;
    MagcalStatus status = -1;
    uint64_t trainings = 0;
    time_t deadline;
    double t;

    c.retrain_every = 720;
    c.retrain_in_background = 1;
    cal = new_or_die(&c);
    CHECK(add_arc(cal, 0.2, 0, 360));
    CHECK(magcal_sample_count(cal) == 720);
    /* The refit runs on the library's thread; wait for its outcome. */
    deadline = time(NULL) + 120;
    while (trainings == 0 && time(NULL) < deadline) {
        CHECK(magcal_last_training(cal, &status, NULL, &trainings) == MAGCAL_STATUS_OK);
    }
    CHECK(trainings == 1);
    CHECK(status == MAGCAL_STATUS_OK);
    CHECK_STATUS(magcal_correct(cal, compass_at(123.0, 0.2), &t), MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(t - 123.0)) < 0.5);
    /* A refit that refuses keeps the model, and says why. */
    CHECK_STATUS(magcal_clear_samples(cal), MAGCAL_STATUS_OK);
    CHECK(add_arc(cal, 0.2, 200, 320));
    CHECK(add_arc(cal, 0.2, 200, 320));
    CHECK(add_arc(cal, 0.2, 200, 320)); /* the 720th add */
    deadline = time(NULL) + 120;
    while (trainings == 1 && time(NULL) < deadline) {
        CHECK(magcal_last_training(cal, &status, NULL, &trainings) == MAGCAL_STATUS_OK);
    }
    CHECK(trainings == 2);
    CHECK(status == MAGCAL_STATUS_INSUFFICIENT_DATA);
    CHECK_STATUS(magcal_correct(cal, compass_at(123.0, 0.2), &t), MAGCAL_STATUS_OK);
    CHECK(fabs(wrap_180(t - 123.0)) < 0.5);
    /* Freed with its thread (which may be training again). */
    CHECK(add_arc(cal, 0.2, 0, 360));
    magcal_free(cal);
}

int main(int argc, char **argv) {
    MagcalStatus st;

    if (argc < 2) {
        fprintf(stderr, "usage: %s TEMP_DIR\n", argv[0]);
        return 2;
    }
    g_dir = argv[1];

    g_fresh = new_or_die(NULL);
    g_trained = new_or_die(NULL);
    CHECK(add_turn(g_trained, 0.2, 0.0, 0.0) == 720);
    CHECK(magcal_sample_count(g_trained) == 720);
    st = magcal_train(g_trained, &g_report);
    CHECK_STATUS(st, MAGCAL_STATUS_OK);
    if (st != MAGCAL_STATUS_OK) {
        printf("%d passed, %d failed\n", g_passed, g_failed);
        return 1;
    }
    printf("trained: %u samples, %u rejected, %u iterations, rms %.4f, gap %.2f, noise %.4f, "
           "offset %.3f\n",
           g_report.samples_used, g_report.samples_rejected, g_report.iterations,
           g_report.train_rms_deg, g_report.max_gap_deg, g_report.noise_deg,
           g_report.offset_deg);

    test_version_and_status_names();
    test_background_refits();
    test_add_samples();
    test_config_and_new();
    test_null_handles_and_free();
    test_last_error_message();
    test_invalid_numbers();
    test_not_trained();
    test_training_result();
    test_same_seed_same_model();
    test_correct_batch();
    test_insufficient_data();
    test_failed_train_keeps_model();
    test_window_and_coverage();
    test_rejected();
    test_clear_keeps_model();
    test_file_round_trip();
    test_buffer_round_trip();
    test_compass_heading();
    test_structs_can_grow();
    test_field_model();
    test_aux_inputs();
    test_retrain_every();

    magcal_free(g_trained);
    magcal_free(g_fresh);
    printf("%d passed, %d failed\n", g_passed, g_failed);
    return g_failed == 0 ? 0 : 1;
}
