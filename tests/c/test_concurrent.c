/*
 * One handle used from three threads at once, as a navigation program
 * does (issue 22): the main thread corrects, a second trains over and over
 * on a window that a third moves on with magcal_add_sample, and a second
 * handle refits in the background while the main thread adds to it and
 * corrects. Every correction must be the answer of a model that was in
 * use, bit for bit: the trainer records each model's answer (the only
 * trainer, so the model in use after its magcal_train is its own), the
 * corrector every answer it saw. Also the program that ThreadSanitizer,
 * helgrind and DRD run (docs/realtime.md).
 *
 * Usage: test_concurrent [ROUNDS]   (trainings; default 12)
 * Prints "N passed, M failed" last; exits non-zero if anything failed.
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "magcal.h"

/* The counts, from two threads: under a lock of their own. */
static int g_passed = 0;
static int g_failed = 0;
static pthread_mutex_t g_count_lock = PTHREAD_MUTEX_INITIALIZER;

static void count(int ok, int line, const char *what) {
    pthread_mutex_lock(&g_count_lock);
    if (ok) {
        g_passed++;
    } else {
        g_failed++;
        fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, line, what);
    }
    pthread_mutex_unlock(&g_count_lock);
}

#define CHECK(cond) count((cond) != 0, __LINE__, #cond)

static const double PI = 3.14159265358979323846;
#define WINDOW 1200
#define STEP 40
#define MAX_ANSWERS 4096

/* Sample i of a compass whose deviation drifts (each window trains a model
 * of its own): the compass heading and the reference, degrees. */
static void drifting(long i, double *compass, double *reference) {
    double truth = fmod((double)i * 0.3, 360.0);
    double t = truth * PI / 180.0;
    double swing = 5.0 + 2.0 * sin((double)i / 5000.0);
    *compass = truth - 8.0 + swing * sin(t) + 1.5 * cos(2.0 * t);
    *reference = truth;
}

static uint64_t bits(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

/* A set of answers (as bits), written by one thread. */
typedef struct {
    uint64_t v[MAX_ANSWERS];
    int n;
} Answers;

static int contains(const Answers *a, uint64_t x) {
    for (int i = 0; i < a->n; i++) {
        if (a->v[i] == x) {
            return 1;
        }
    }
    return 0;
}

static void insert(Answers *a, uint64_t x) {
    if (!contains(a, x) && a->n < MAX_ANSWERS) {
        a->v[a->n++] = x;
    }
}

typedef struct {
    MagcalCalibrator *cal;
    int rounds;
    Answers models; /* the trainer's */
    int trained;
    pthread_mutex_t lock; /* guards done */
    int done;
} Shared;

static MagcalStatus add_range(MagcalCalibrator *cal, long from, long n) {
    for (long i = from; i < from + n; i++) {
        double c, r;
        drifting(i, &c, &r);
        MagcalStatus st = magcal_add_sample(cal, c, r);
        if (st != MAGCAL_STATUS_OK) {
            return st;
        }
    }
    return MAGCAL_STATUS_OK;
}

static void *trainer(void *arg) {
    Shared *s = arg;
    long next = WINDOW;
    for (int k = 0; k < s->rounds; k++) {
        CHECK(add_range(s->cal, next, STEP) == MAGCAL_STATUS_OK);
        next += STEP;
        MagcalReport report = MAGCAL_REPORT_INIT;
        MagcalStatus st = magcal_train(s->cal, &report);
        if (st == MAGCAL_STATUS_OK) {
            double h;
            CHECK(magcal_correct(s->cal, 200.0, &h) == MAGCAL_STATUS_OK);
            insert(&s->models, bits(h));
            s->trained++;
        } else {
            /* A refused window keeps the previous model in use. */
            CHECK(st == MAGCAL_STATUS_INSUFFICIENT_DATA || st == MAGCAL_STATUS_TRAINING_FAILED);
        }
    }
    pthread_mutex_lock(&s->lock);
    s->done = 1;
    pthread_mutex_unlock(&s->lock);
    return NULL;
}

static int finished(Shared *s) {
    pthread_mutex_lock(&s->lock);
    int d = s->done;
    pthread_mutex_unlock(&s->lock);
    return d;
}

/* Corrections beside continuous trainings: each one a model's answer. */
static void corrections_beside_trainings(int rounds) {
    static Shared s; /* large: not on the stack */
    memset(&s, 0, sizeof s);
    pthread_mutex_init(&s.lock, NULL);
    s.rounds = rounds;
    MagcalConfig config = magcal_config_default();
    config.max_samples = WINDOW;
    CHECK(magcal_new(&config, &s.cal) == MAGCAL_STATUS_OK);
    CHECK(add_range(s.cal, 0, WINDOW) == MAGCAL_STATUS_OK);
    CHECK(magcal_train(s.cal, NULL) == MAGCAL_STATUS_OK);
    double first;
    CHECK(magcal_correct(s.cal, 200.0, &first) == MAGCAL_STATUS_OK);
    insert(&s.models, bits(first));

    pthread_t t;
    CHECK(pthread_create(&t, NULL, trainer, &s) == 0);
    static Answers seen;
    memset(&seen, 0, sizeof seen);
    long calls = 0;
    uint64_t last = bits(first);
    insert(&seen, last);
    while (!finished(&s)) {
        double h, a;
        MagcalStatus st = magcal_correct(s.cal, 200.0, &h);
        if (st != MAGCAL_STATUS_OK) {
            CHECK(st == MAGCAL_STATUS_OK);
            break;
        }
        if (bits(h) != last) {
            last = bits(h);
            insert(&seen, last);
        }
        /* The other calls that may run beside a training. */
        if (calls % 64 == 0) {
            CHECK(magcal_correct_with_accuracy(s.cal, 100.0, &h, &a) == MAGCAL_STATUS_OK);
            MagcalReport report = MAGCAL_REPORT_INIT;
            CHECK(magcal_get_report(s.cal, &report) == MAGCAL_STATUS_OK);
            MagcalStatus status;
            const char *message;
            uint64_t trainings;
            CHECK(magcal_last_training(s.cal, &status, &message, &trainings) ==
                  MAGCAL_STATUS_OK);
            size_t need = 0;
            CHECK(magcal_save_to_buffer(s.cal, NULL, 0, &need) == MAGCAL_STATUS_OK);
        }
        calls++;
    }
    CHECK(pthread_join(t, NULL) == 0);
    int strangers = 0;
    for (int i = 0; i < seen.n; i++) {
        strangers += !contains(&s.models, seen.v[i]);
    }
    printf("%ld corrections beside %d trainings: %d distinct answers, %d models, %d no model's\n",
           calls, s.trained, seen.n, s.models.n, strangers);
    CHECK(strangers == 0);
    CHECK(s.trained > 0);
    magcal_free(s.cal);
    pthread_mutex_destroy(&s.lock);
}

/* Background refits while this thread adds and corrects; magcal_free joins
 * the refit thread (a refit may be in progress). */
static void background_refits(void) {
    MagcalConfig config = magcal_config_default();
    config.max_samples = WINDOW;
    config.retrain_every = STEP * 5;
    config.retrain_in_background = 1;
    MagcalCalibrator *cal = NULL;
    CHECK(magcal_new(&config, &cal) == MAGCAL_STATUS_OK);
    CHECK(add_range(cal, 0, WINDOW) == MAGCAL_STATUS_OK);
    uint64_t trainings = 0;
    long i = WINDOW;
    /* Until three refits have ended, or a minute (valgrind runs the
     * threads one at a time, and a refit there takes seconds): a pause
     * every 100 adds lets the refit thread run where there is one core. */
    time_t until = time(NULL) + 60;
    for (long round = 0; trainings < 3 && time(NULL) < until; round++) {
        double c, r, h;
        drifting(i, &c, &r);
        CHECK(magcal_add_sample(cal, c, r) == MAGCAL_STATUS_OK);
        i++;
        MagcalStatus st = magcal_correct(cal, c, &h);
        CHECK(st == MAGCAL_STATUS_OK || st == MAGCAL_STATUS_NOT_TRAINED);
        MagcalStatus status;
        CHECK(magcal_last_training(cal, &status, NULL, &trainings) == MAGCAL_STATUS_OK);
        if (round % 100 == 99) {
            struct timespec pause = {0, 1000000};
            nanosleep(&pause, NULL);
        }
    }
    printf("%llu background refits\n", (unsigned long long)trainings);
    CHECK(trainings >= 1);
    magcal_free(cal);
}

int main(int argc, char **argv) {
    int rounds = argc > 1 ? atoi(argv[1]) : 12;
    corrections_beside_trainings(rounds > 0 ? rounds : 12);
    background_refits();
    printf("%d passed, %d failed\n", g_passed, g_failed);
    return g_failed == 0 ? 0 : 1;
}
