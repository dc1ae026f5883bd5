/*
 * What a C program gets from magcal through the shared library: training
 * on 960 samples, magcal_correct one heading a call, magcal_correct_batch
 * on 1024 and on 10^6 headings, the field model (training on 960 car
 * readings, magcal_correct_mag one reading a call); and FANN beside it (a 2-12-1 network
 * trained with RPROP on the same samples, fann_run one heading a call) when
 * built with -DMAGCAL_BENCH_FANN and linked with -ldoublefann.
 *
 * Each figure is the median over repetitions after a warm-up, with the
 * fastest and slowest repetition beside it: on a shared machine the median
 * holds, the spread says how much to trust it.
 *
 *   ./benchmark            full run (about half a minute)
 *   ./benchmark --quick    a few iterations of each, to check it runs
 *
 * `cargo run --release --example benchmark` builds and runs it against the
 * release library (with FANN where libfann-dev is installed), beside the
 * Rust API and the Python binding; tests/c_programs.rs runs --quick.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "magcal.h"

#ifdef MAGCAL_BENCH_FANN
#include <doublefann.h>
#endif

static const double PI = 3.14159265358979323846;

#define SAMPLES 960
#define MAX_RUNS 31

static double now_s(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int by_value(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Prints the median, fastest and slowest of `runs` times, scaled. */
static void report(const char *what, double *times, int runs, double scale, const char *unit) {
    qsort(times, (size_t)runs, sizeof times[0], by_value);
    printf("%-50s %9.2f %s  (min %.2f, max %.2f, %d runs)\n", what, times[runs / 2] * scale,
           unit, times[0] * scale, times[runs - 1] * scale, runs);
}

static double wrap_360(double deg) {
    double r = fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

/* A compass with hard and soft iron and 7 degrees of declination, read at
 * true heading `truth_deg` (as in examples/c/workflow.c). */
static double simulated_compass(double truth_deg) {
    double psi = truth_deg * PI / 180.0;
    double mx = 1.3 * cos(psi) + 0.2;
    double my = 1.1 * -sin(psi) - 0.15;
    return wrap_360(atan2(-my, mx) * 180.0 / PI + 7.0);
}

static int check(const char *what, MagcalStatus status) {
    if (status == MAGCAL_STATUS_OK) {
        return 0;
    }
    fprintf(stderr, "%s failed: %s: %s\n", what, magcal_status_string(status),
            magcal_last_error_message());
    return 1;
}

static double compass[SAMPLES], truth[SAMPLES];

/* The training samples: one turn, a deterministic noise of ~0.3 degrees. */
static void make_samples(void) {
    int i;
    for (i = 0; i < SAMPLES; i++) {
        truth[i] = 360.0 * i / SAMPLES;
        compass[i] = wrap_360(simulated_compass(truth[i]) + 0.3 * sin(12.9898 * i * i));
    }
}

#define READINGS 720

/* A car's magnetometer (hard iron three times the horizontal field, soft
 * iron, 60 degrees of dip, 7 of declination), read at true heading
 * `truth_deg` with roll and pitch within 3 degrees: the body field, x
 * forward, y right, z down. */
static void simulated_reading(double truth_deg, double roll_deg, double pitch_deg, double m[3]) {
    double psi = (truth_deg - 7.0) * PI / 180.0, dip = 60.0 * PI / 180.0;
    double phi = roll_deg * PI / 180.0, theta = pitch_deg * PI / 180.0;
    /* Earth field in the level frame, then rotated into the body by yaw,
     * pitch and roll. */
    double n = cos(dip), d = sin(dip);
    double x1 = n * cos(psi), y1 = -n * sin(psi), z1 = d;
    double x2 = x1 * cos(theta) - z1 * sin(theta), z2 = x1 * sin(theta) + z1 * cos(theta);
    double y3 = y1 * cos(phi) + z2 * sin(phi), z3 = -y1 * sin(phi) + z2 * cos(phi);
    m[0] = 1.10 * x2 + 0.05 * y3 + 0.02 * z3 + 1.5;
    m[1] = 0.04 * x2 + 0.92 * y3 - 0.03 * z3 - 0.6;
    m[2] = 0.01 * x2 + 0.02 * y3 + 1.05 * z3 + 0.4;
}

static double mag[READINGS][3], roll[READINGS], pitch[READINGS];

/* Inputs that cover the circle in an order no branch predictor learns. */
static void make_inputs(double *x, size_t n) {
    size_t i;
    for (i = 0; i < n; i++) {
        x[i] = fmod((double)i * 137.50776405, 360.0);
    }
}

#ifdef MAGCAL_BENCH_FANN
/* FANN 2-12-1 (sigmoid hidden, linear output) on (cos c, sin c) -> the
 * correction in units of 90 degrees, RPROP for `epochs` epochs. */
static int bench_fann(int quick, const double *inputs, size_t n_inputs) {
    double times[MAX_RUNS];
    int runs = quick ? 1 : 5, r, i;
    unsigned int epochs = quick ? 10 : 1000;
    struct fann *ann = NULL;
    struct fann_train_data *data = fann_create_train(SAMPLES, 2, 1);
    double rms = 0.0, sink = 0.0;
    char label[64];
    if (!data) {
        return 1;
    }
    for (i = 0; i < SAMPLES; i++) {
        double c = compass[i] * PI / 180.0;
        double d = wrap_360(truth[i] - compass[i] + 180.0) - 180.0;
        data->input[i][0] = cos(c);
        data->input[i][1] = sin(c);
        data->output[i][0] = d / 90.0;
    }
    for (r = 0; r < runs; r++) {
        double t;
        if (ann) {
            fann_destroy(ann);
        }
        ann = fann_create_standard(3, 2, 12, 1);
        if (!ann) {
            fann_destroy_train(data);
            return 1;
        }
        fann_set_activation_function_hidden(ann, FANN_SIGMOID);
        fann_set_activation_function_output(ann, FANN_LINEAR);
        fann_set_training_algorithm(ann, FANN_TRAIN_RPROP);
        srand(7);
        fann_randomize_weights(ann, -0.5, 0.5);
        t = now_s();
        fann_train_on_data(ann, data, epochs, 0, 0.0);
        times[r] = now_s() - t;
    }
    snprintf(label, sizeof label, "FANN: train 960, RPROP %u epochs", epochs);
    report(label, times, runs, 1e3, "ms");
    for (i = 0; i < SAMPLES; i++) {
        double c = compass[i] * PI / 180.0;
        double in[2];
        double d;
        in[0] = cos(c);
        in[1] = sin(c);
        d = wrap_360(compass[i] + 90.0 * fann_run(ann, in)[0] - truth[i] + 180.0) - 180.0;
        rms += d * d;
    }
    printf("FANN: training RMS %.3f deg\n", sqrt(rms / SAMPLES));
    runs = quick ? 3 : 15;
    for (r = 0; r < runs; r++) {
        size_t k, n = quick ? 1000 : n_inputs;
        double t = now_s();
        for (k = 0; k < n; k++) {
            double c = inputs[k] * PI / 180.0, in[2];
            in[0] = cos(c);
            in[1] = sin(c);
            sink += wrap_360(inputs[k] + 90.0 * fann_run(ann, in)[0]);
        }
        times[r] = (now_s() - t) / (double)n;
    }
    report("FANN: fann_run (+ cos, sin, wrap), a heading", times, runs, 1e9, "ns");
    if (sink == 1.0) {
        printf(" ");
    }
    fann_destroy(ann);
    fann_destroy_train(data);
    return 0;
}
#endif

/* The field model: training on 960 car readings with their reference
 * heading, then magcal_correct_mag one reading a call. */
static int bench_field(int quick, size_t n_calls, double *sink) {
    double times[MAX_RUNS];
    MagcalConfig config = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    MagcalReport rep = MAGCAL_REPORT_INIT;
    int runs, r, i, rc = 1;

    if (check("magcal_new", magcal_new(&config, &cal))) {
        return 1;
    }
    for (i = 0; i < SAMPLES; i++) {
        double truth_deg = 360.0 * i / SAMPLES, m[3];
        double phi = 3.0 * sin(0.05 * i), theta = 2.0 * cos(0.031 * i);
        simulated_reading(truth_deg, phi, theta, m);
        if (check("magcal_add_mag_sample",
                  magcal_add_mag_sample(cal, m[0], m[1], m[2], phi, theta,
                                        wrap_360(truth_deg + 0.3 * sin(12.9898 * i * i))))) {
            goto done;
        }
    }
    for (i = 0; i < READINGS; i++) {
        /* A walk round the circle no branch predictor learns. */
        roll[i] = 3.0 * sin(0.7 * i);
        pitch[i] = 2.0 * cos(1.3 * i);
        simulated_reading(fmod(i * 137.50776405, 360.0), roll[i], pitch[i], mag[i]);
    }
    runs = quick ? 1 : 11;
    for (r = 0; r < runs; r++) {
        double t = now_s();
        if (check("magcal_train (field model)", magcal_train(cal, &rep))) {
            goto done;
        }
        times[r] = now_s() - t;
    }
    report("field model: magcal_train, 960 car readings", times, runs, 1e3, "ms");
    printf("field model: %s, training RMS %.3f deg\n",
           rep.field_variant == MAGCAL_FIELD_BODY ? "3-D" : rep.field_variant == MAGCAL_FIELD_LEVELLED_TILT ? "levelled with tilt terms" : "levelled", rep.train_rms_deg);
    runs = quick ? 3 : 31;
    for (r = 0; r < runs; r++) {
        size_t k, j = 0;
        double t = now_s();
        for (k = 0; k < n_calls; k++) {
            const double *m = mag[j];
            double out;
            if (magcal_correct_mag(cal, m[0], m[1], m[2], roll[j], pitch[j], &out) !=
                MAGCAL_STATUS_OK) {
                check("magcal_correct_mag", MAGCAL_STATUS_INVALID_ARGUMENT);
                goto done;
            }
            *sink += out;
            j = j + 1 == READINGS ? 0 : j + 1;
        }
        times[r] = (now_s() - t) / (double)n_calls;
    }
    report("field model: magcal_correct_mag, one reading a call", times, runs, 1e9, "ns");
    rc = 0;
done:
    magcal_free(cal);
    return rc;
}

int main(int argc, char **argv) {
    int quick = argc > 1 && strcmp(argv[1], "--quick") == 0;
    size_t big = quick ? 4096 : 1000000, n_calls = quick ? 1000 : 100000;
    double times[MAX_RUNS], sink = 0.0;
    double *inputs = malloc(big * sizeof *inputs);
    double *outputs = malloc(big * sizeof *outputs);
    MagcalConfig config = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    MagcalReport rep = MAGCAL_REPORT_INIT;
    int runs, r, rc = 1;
    size_t sizes[2];
    int s;

    if (!inputs || !outputs) {
        fprintf(stderr, "out of memory\n");
        return 1;
    }
    make_samples();
    make_inputs(inputs, big);
    printf("magcal %s from C (shared library)%s\n", magcal_version(),
           quick ? ", --quick: figures mean nothing" : "");
    config.seed = 42;
    if (check("magcal_new", magcal_new(&config, &cal)) ||
        check("magcal_add_samples", magcal_add_samples(cal, compass, truth, SAMPLES))) {
        goto done;
    }

    runs = quick ? 1 : 11;
    for (r = 0; r < runs; r++) {
        double t = now_s();
        if (check("magcal_train", magcal_train(cal, &rep))) {
            goto done;
        }
        times[r] = now_s() - t;
    }
    report("magcal_train, 960 samples", times, runs, 1e3, "ms");
    printf("magcal: training RMS %.3f deg\n", rep.train_rms_deg);

    runs = quick ? 3 : 31;
    for (r = 0; r < runs; r++) {
        size_t k;
        double t = now_s();
        for (k = 0; k < n_calls; k++) {
            double out;
            if (magcal_correct(cal, inputs[k], &out) != MAGCAL_STATUS_OK) {
                check("magcal_correct", MAGCAL_STATUS_INVALID_ARGUMENT);
                goto done;
            }
            sink += out;
        }
        times[r] = (now_s() - t) / (double)n_calls;
    }
    report("magcal_correct, one heading a call", times, runs, 1e9, "ns");

    sizes[0] = 1024;
    sizes[1] = big;
    for (s = 0; s < 2; s++) {
        size_t n = sizes[s];
        /* About 10^7 headings per repetition of the small batch. */
        size_t repeat = s == 0 ? (quick ? 4 : 10000) : 1;
        char label[64];
        runs = quick ? 3 : (s == 0 ? 31 : 21);
        for (r = 0; r < runs; r++) {
            size_t k;
            double t = now_s();
            for (k = 0; k < repeat; k++) {
                if (check("magcal_correct_batch", magcal_correct_batch(cal, inputs, outputs, n))) {
                    goto done;
                }
            }
            times[r] = (now_s() - t) / (double)(n * repeat);
            sink += outputs[n / 2];
        }
        snprintf(label, sizeof label, "magcal_correct_batch, n = %lu, a heading",
                 (unsigned long)n);
        report(label, times, runs, 1e9, "ns");
    }

    if (bench_field(quick, n_calls, &sink)) {
        goto done;
    }

#ifdef MAGCAL_BENCH_FANN
    if (bench_fann(quick, inputs, n_calls)) {
        fprintf(stderr, "FANN failed\n");
        goto done;
    }
#else
    printf("FANN: not built in (-DMAGCAL_BENCH_FANN -ldoublefann)\n");
#endif
    /* Keeps the corrections alive, so no call is optimised away. */
    if (sink == 1.0) {
        printf(" ");
    }
    printf("benchmark done\n");
    rc = 0;
done:
    magcal_free(cal);
    free(inputs);
    free(outputs);
    return rc;
}
