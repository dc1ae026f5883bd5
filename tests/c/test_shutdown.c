/*
 * magcal called while a thread is being torn down, as C programs do: from a
 * pthread-key destructor (it runs after the thread's thread-local storage
 * is destroyed) and from an atexit handler (exit() destroys the main
 * thread's thread-local storage before it runs the handlers). Each trains,
 * saves, loads, corrects and fails on purpose, and checks every status; a
 * call that aborts the process fails the test by its exit status.
 *
 * Usage: test_shutdown TEMP_DIR   (an existing directory for model files)
 * Prints "N passed, M failed" last, from the atexit handler; exits
 * non-zero if anything failed.
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "magcal.h"

static int g_passed = 0;
static int g_failed = 0;
static const char *g_dir = ".";

#define CHECK(cond, where)                                                            \
    do {                                                                              \
        if (cond) {                                                                   \
            g_passed++;                                                               \
        } else {                                                                      \
            g_failed++;                                                               \
            fprintf(stderr, "%s: %s:%d: CHECK failed: %s\n", (where), __FILE__,      \
                    __LINE__, #cond);                                                 \
        }                                                                             \
    } while (0)

static const double PI = 3.14159265358979323846;

/* The whole workflow with every status checked; `name` names the caller
 * and the model file. */
static void workflow(const char *name) {
    char path[4096];
    snprintf(path, sizeof path, "%s/%s.json", g_dir, name);

    MagcalConfig cfg = magcal_config_default();
    /* The harmonic model trains in a blink, also under valgrind; which
     * model is trained does not matter here. */
    cfg.model = MAGCAL_MODEL_HARMONIC;
    MagcalCalibrator *cal = NULL;
    CHECK(magcal_new(&cfg, &cal) == MAGCAL_STATUS_OK && cal != NULL, name);
    if (cal == NULL) {
        return;
    }
    for (int i = 0; i < 720; i++) {
        double truth = i * 0.5;
        double compass = truth - 8.0 + 5.0 * sin(truth * PI / 180.0);
        CHECK(magcal_add_sample(cal, compass, truth) == MAGCAL_STATUS_OK, name);
    }
    MagcalReport report = MAGCAL_REPORT_INIT;
    CHECK(magcal_train(cal, &report) == MAGCAL_STATUS_OK, name);
    CHECK(report.samples_used == 720, name);

    double heading = -1.0;
    double compass = 100.0 - 8.0 + 5.0 * sin(100.0 * PI / 180.0);
    CHECK(magcal_correct(cal, compass, &heading) == MAGCAL_STATUS_OK, name);
    CHECK(fabs(heading - 100.0) < 0.5, name);

    /* A failure: a status, a message pointer that is never NULL. */
    double untouched = 7.0;
    CHECK(magcal_correct(cal, NAN, &untouched) == MAGCAL_STATUS_INVALID_ARGUMENT, name);
    CHECK(untouched == 7.0, name);
    CHECK(magcal_last_error_message() != NULL, name);
    CHECK(magcal_correct(NULL, 1.0, &untouched) == MAGCAL_STATUS_NULL_POINTER, name);
    CHECK(magcal_last_error_message() != NULL, name);

    CHECK(magcal_save(cal, path) == MAGCAL_STATUS_OK, name);
    MagcalCalibrator *loaded = NULL;
    CHECK(magcal_load(path, &loaded) == MAGCAL_STATUS_OK && loaded != NULL, name);
    if (loaded != NULL) {
        double again = -1.0;
        CHECK(magcal_correct(loaded, compass, &again) == MAGCAL_STATUS_OK, name);
        CHECK(again == heading, name);
        magcal_free(loaded);
    }
    MagcalCalibrator *bad = NULL;
    CHECK(magcal_load_from_buffer("not json", 8, &bad) == MAGCAL_STATUS_FORMAT, name);
    CHECK(bad == NULL, name);
    magcal_free(cal);
}

static pthread_key_t g_key;

static void key_destructor(void *value) {
    (void)value;
    workflow("pthread_key_destructor");
}

static void *thread_main(void *arg) {
    (void)arg;
    /* Use the library on this thread first, so that its thread-local is
     * alive and then torn down before the key's destructor runs. */
    MagcalCalibrator *cal = NULL;
    MagcalConfig cfg = magcal_config_default();
    CHECK(magcal_new(&cfg, &cal) == MAGCAL_STATUS_OK, "thread");
    double h = 0.0;
    CHECK(magcal_correct(NULL, 1.0, &h) == MAGCAL_STATUS_NULL_POINTER, "thread");
    CHECK(magcal_last_error_message()[0] != '\0', "thread");
    magcal_free(cal);
    pthread_setspecific(g_key, &g_key);
    return NULL;
}

/* A thread whose first magcal call is in the key destructor. */
static void *thread_idle(void *arg) {
    (void)arg;
    pthread_setspecific(g_key, &g_key);
    return NULL;
}

static void at_exit(void) {
    workflow("atexit");
    printf("%d passed, %d failed\n", g_passed, g_failed);
    fflush(stdout);
    fflush(stderr);
    /* exit() is already running: leave with the verdict. */
    _exit(g_failed == 0 ? 0 : 1);
}

int main(int argc, char **argv) {
    if (argc > 1) {
        g_dir = argv[1];
    }
    CHECK(pthread_key_create(&g_key, key_destructor) == 0, "main");
    /* One thread at a time: the counters are plain ints. */
    pthread_t thread;
    CHECK(pthread_create(&thread, NULL, thread_main, NULL) == 0, "main");
    CHECK(pthread_join(thread, NULL) == 0, "main");
    CHECK(pthread_create(&thread, NULL, thread_idle, NULL) == 0, "main");
    CHECK(pthread_join(thread, NULL) == 0, "main");

    /* The main thread uses the library too, then exits through exit(). */
    workflow("main");
    CHECK(atexit(at_exit) == 0, "main");
    return 0;
}
