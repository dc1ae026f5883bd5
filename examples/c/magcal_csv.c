/*
 * magcal_csv: calibrate a compass from logged data, from the command line.
 *
 *   magcal_csv train <samples.csv> <model.json> [--hidden N] [--max-samples N] [--seed N]
 *   magcal_csv correct <model.json> <input.csv> [<output.csv>]
 *
 * train   reads (compass, reference) samples, trains a calibration, prints
 *         its report on stdout and saves the model to <model.json>. The
 *         model is written only when training succeeds.
 *         --hidden N       hidden neurons, 1..64 (library default 12)
 *         --max-samples N  keep only the last N samples of the file
 *                          (default: every sample, up to 10000000)
 *         --seed N         seed of the training restarts (library default)
 * correct loads <model.json>, corrects every heading of <input.csv> and
 *         writes the result as CSV to <output.csv>, or to stdout without it.
 *         When the input has a reference column, the RMS heading error before
 *         and after correction is printed on stderr.
 * A file name "-" reads from stdin.
 *
 * CSV format (all angles in degrees, headings clockwise from north):
 *   - Comma-separated numbers, one record per line. Spaces and tabs around a
 *     field are allowed; "\n" and "\r\n" line endings are both accepted.
 *   - Blank lines and lines whose first non-blank character is '#' are
 *     ignored.
 *   - The first remaining line is a header, and is skipped, if its first
 *     field is not a number (e.g. "compass_deg,reference_deg"). Any later
 *     non-numeric line is an error.
 *   - The first data line fixes the number of columns for the whole file:
 *       train:   2 columns  compass_deg,reference_deg
 *                6 columns  mx,my,mz,roll_deg,pitch_deg,reference_deg
 *                5 columns  mx,my,mz,roll_deg,pitch_deg: readings without a
 *                           reference (magcal_add_field_sample): the field
 *                           model calibrates from their shape alone, to
 *                           magnetic heading
 *       correct: 1 column   compass_deg
 *                5 columns  mx,my,mz,roll_deg,pitch_deg (corrected with
 *                           magcal_correct_mag: a field model needs them)
 *                either one plus a last column reference_deg
 *     mx, my, mz are the magnetometer's body-frame field (x forward, y right,
 *     z down; any unit); the compass heading is computed from them with
 *     roll and pitch as magcal_compass_heading() does.
 *   - Every field must be a finite decimal number as strtod() reads it
 *     ("nan", "inf", "1e999", "12abc" and empty fields are errors).
 *   - A line may be at most 1024 characters long (without its line ending).
 * A malformed line is never skipped: the tool stops with "file:line: reason"
 * on stderr. A magnetometer line the library refuses (pitch outside
 * [-90, 90], zero horizontal field) is reported the same way.
 *
 * Output of correct: a header line and one line per input record,
 *   compass_deg,true_deg,accuracy_deg                        (no reference column)
 *   compass_deg,true_deg,reference_deg,error_deg,accuracy_deg
 * with six decimals; compass_deg is the heading as read (or as computed from
 * the field), true_deg the corrected heading in [0, 360), error_deg
 * true_deg - reference_deg wrapped into [-180, 180), and accuracy_deg the
 * heading's estimated accuracy (magcal_correct_mag_with_accuracy: a
 * standard deviation of its error, larger for a reading off the fitted
 * field).
 *
 * Exit status: 0 success; 1 a library error (its status name and message are
 * printed, e.g. MAGCAL_STATUS_INSUFFICIENT_DATA) or a file that cannot be
 * opened, read or written; 2 malformed input data; 64 wrong usage.
 *
 * Build from the crate root after `cargo build`:
 *   cc -std=c99 -Iinclude examples/c/magcal_csv.c -o magcal_csv \
 *      -Ltarget/debug -lmagcal -Wl,-rpath,"$PWD/target/debug" -lm
 * (tests/csv_tool.rs builds it and runs it on simulated logs.)
 */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "magcal.h"

enum {
    EXIT_LIBRARY = 1, /* a library call failed, or a file could not be used */
    EXIT_DATA = 2,    /* malformed input */
    EXIT_USAGE = 64   /* wrong command line (EX_USAGE of sysexits.h) */
};

/* Longest accepted line, without its "\n" or "\r\n". */
#define LINE_MAX_CHARS 1024
/* Most columns any input may have: six, and four auxiliary inputs. */
#define MAX_FIELDS 10
/* Most auxiliary inputs (MagcalConfig.aux_inputs). */
#define MAX_AUX 4
/* The library's largest sample window (MagcalConfig.max_samples). */
#define WINDOW_LIMIT 10000000UL

static const char *const USAGE =
    "usage:\n"
    "  magcal_csv train <samples.csv> <model.json> [--model NAME] [--hidden N] [--max-samples N]\n"
    "                  [--seed N] [--keep-per-sector N] [--export-c FILE.h]\n"
    "                  [--aux NAME[,NAME...]]\n"
    "  magcal_csv correct <model.json> <input.csv> [<output.csv>] [--aux NAME[,NAME...]]\n"
    "\n"
    "samples.csv: compass_deg,reference_deg\n"
    "         or  mx,my,mz,roll_deg,pitch_deg,reference_deg\n"
    "         or  mx,my,mz,roll_deg,pitch_deg (no reference: magnetic heading)\n"
    "input.csv:   compass_deg  or  mx,my,mz,roll_deg,pitch_deg\n"
    "             optionally followed by reference_deg\n"
    "--model: auto (default: field for mx,my,mz columns, else network), network,\n"
    "         harmonic, paper_network, field (the magnetometer field itself: for hard\n"
    "         iron stronger than the Earth's field; needs the mx,my,mz columns),\n"
    "         hard_soft_iron.\n"
    "--keep-per-sector: also keep, of the field samples the window lets go, up\n"
    "         to N in each 10-degree sector of heading (default 0: off).\n"
    "--export-c: also write the model as a dependency-free C99 header for a\n"
    "         microcontroller, its names prefixed with the file's stem.\n"
    "--aux:   the header's columns of that name (up to 4: a battery current, a\n"
    "         throttle) are auxiliary inputs the interfering field is linear in\n"
    "         (MagcalConfig.aux_inputs); give the same names to correct.\n"
    "Optional header line, '#' comments and blank lines are skipped; \"-\" is stdin.\n"
    "Exit status: 0 ok, 1 library or file error, 2 malformed data, 64 usage.\n";

static int library_error(const char *what, MagcalStatus status);

/* Writes the model as a C99 header (magcal_export_c) to path, its prefix
 * the file's stem ("compass.h": compass). Returns 0 or an exit status. */
static int export_c(const MagcalCalibrator *cal, const char *path) {
    char prefix[64];
    const char *base = strrchr(path, '/');
    size_t n = 0, need = 0, written = 0;
    char *text;
    FILE *f;
    MagcalStatus status;
    base = base ? base + 1 : path;
    while (base[n] != '\0' && base[n] != '.' && n + 1 < sizeof prefix) {
        prefix[n] = base[n];
        n++;
    }
    prefix[n] = '\0';
    status = magcal_export_c(cal, prefix, NULL, 0, &need);
    if (status != MAGCAL_STATUS_OK) {
        return library_error("exporting C", status);
    }
    text = (char *)malloc(need);
    if (text == NULL) {
        fprintf(stderr, "magcal_csv: out of memory\n");
        return EXIT_LIBRARY;
    }
    status = magcal_export_c(cal, prefix, text, need, &written);
    if (status != MAGCAL_STATUS_OK) {
        free(text);
        return library_error("exporting C", status);
    }
    f = fopen(path, "wb");
    if (f != NULL) {
        int ok = fwrite(text, 1, written, f) == written;
        if (fclose(f) != 0) {
            ok = 0;
        }
        if (ok) {
            free(text);
            return 0;
        }
    }
    fprintf(stderr, "magcal_csv: cannot write %s\n", path);
    free(text);
    return EXIT_LIBRARY;
}

/* The name of a MAGCAL_MODEL_* code, as --model takes it. */
static const char *model_name(uint32_t model) {
    switch (model) {
    case MAGCAL_MODEL_NETWORK: return "network";
    case MAGCAL_MODEL_HARMONIC: return "harmonic";
    case MAGCAL_MODEL_PAPER_NETWORK: return "paper_network";
    case MAGCAL_MODEL_FIELD: return "field";
    case MAGCAL_MODEL_HARD_SOFT_IRON: return "hard_soft_iron";
    default: return "unknown";
    }
}

/* A parsed CSV file: `rows` records of `cols` numbers, with their line numbers. */
typedef struct {
    const char *name; /* for messages */
    int cols;         /* 0 until the first data line (without the aux columns) */
    size_t rows;
    size_t capacity;
    double *values;       /* rows * cols */
    unsigned long *lines; /* line number of each row */
    /* The auxiliary inputs: the header's columns named aux_names. */
    int n_aux;
    const char *aux_names[MAX_AUX];
    int aux_column[MAX_AUX];
    double *aux; /* rows * n_aux */
} Table;

static void table_free(Table *t) {
    free(t->values);
    free(t->lines);
    free(t->aux);
    t->values = NULL;
    t->lines = NULL;
    t->aux = NULL;
    t->rows = t->capacity = 0;
}

/* Prints "magcal_csv: <message>" and the usage text; returns EXIT_USAGE. */
static int usage_error(const char *fmt, ...) {
    va_list ap;
    fprintf(stderr, "magcal_csv: ");
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fprintf(stderr, "\n%s", USAGE);
    return EXIT_USAGE;
}

/* Reports a failed library call; returns the exit status for it. */
static int library_error(const char *what, MagcalStatus status) {
    fprintf(stderr, "magcal_csv: %s failed: %s: %s\n", what, magcal_status_string(status),
            magcal_last_error_message());
    return EXIT_LIBRARY;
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

static int is_blank(char c) { return c == ' ' || c == '\t'; }

/* Trims spaces and tabs around [*begin, *end) in place. */
static void trim(char **begin, char **end) {
    while (*begin < *end && is_blank(**begin)) {
        (*begin)++;
    }
    while (*end > *begin && is_blank((*end)[-1])) {
        (*end)--;
    }
}

/* Parses the whole of a trimmed field; 1 if it is a number (finite or not). */
static int parse_number(char *field, double *out) {
    char *end;
    if (*field == '\0') {
        return 0;
    }
    errno = 0;
    *out = strtod(field, &end);
    /* ERANGE: overflow gives +-HUGE_VAL (rejected as not finite below);
     * underflow gives a tiny number, which is accepted. */
    return end != field && *end == '\0';
}

/*
 * Splits a line (no line ending) at commas into at most MAX_FIELDS trimmed,
 * NUL-terminated fields. Returns the number of fields, which may exceed
 * MAX_FIELDS (only the first MAX_FIELDS are stored then).
 */
static int split_fields(char *line, char **fields) {
    int n = 0;
    char *p = line;
    for (;;) {
        char *begin = p, *end;
        while (*p != '\0' && *p != ',') {
            p++;
        }
        end = p;
        trim(&begin, &end);
        if (n < MAX_FIELDS) {
            fields[n] = begin;
        }
        n++;
        if (*p == '\0') {
            *end = '\0';
            return n;
        }
        p++;
        *end = '\0';
    }
}

static void describe_allowed(const int *allowed, int n_allowed, char *buf, size_t size) {
    int i;
    size_t used = 0;
    buf[0] = '\0';
    for (i = 0; i < n_allowed && used < size; i++) {
        const char *sep = i == 0 ? "" : (i == n_allowed - 1 ? " or " : ", ");
        int k = snprintf(buf + used, size - used, "%s%d", sep, allowed[i]);
        if (k < 0) {
            break;
        }
        used += (size_t)k;
    }
}

enum { LINE_OK, LINE_EOF, LINE_TOO_LONG, LINE_NUL };

/*
 * Reads one line into buf (without its '\n', NUL-terminated) and its length
 * into *len. The whole line is consumed even when it does not fit. Returns
 * LINE_EOF at the end of the input (or a read error: check ferror),
 * LINE_TOO_LONG when it does not fit, LINE_NUL when it holds a NUL byte.
 */
static int read_line(FILE *f, char *buf, size_t size, size_t *len) {
    size_t n = 0;
    int c, too_long = 0, nul = 0;
    while ((c = getc(f)) != EOF && c != '\n') {
        if (c == '\0') {
            nul = 1;
        }
        if (n + 1 < size) {
            buf[n++] = (char)c;
        } else {
            too_long = 1;
        }
    }
    buf[n] = '\0';
    *len = n;
    if (c == EOF && n == 0 && !too_long) {
        return LINE_EOF;
    }
    return too_long ? LINE_TOO_LONG : nul ? LINE_NUL : LINE_OK;
}

static int table_push(Table *t, const double *row, const double *aux, unsigned long line) {
    if (t->rows == t->capacity) {
        size_t cap = t->capacity ? 2 * t->capacity : 1024;
        double *v = realloc(t->values, cap * (size_t)t->cols * sizeof *v);
        unsigned long *l;
        if (v == NULL) {
            return 0;
        }
        t->values = v;
        if (t->n_aux > 0) {
            double *a = realloc(t->aux, cap * (size_t)t->n_aux * sizeof *a);
            if (a == NULL) {
                return 0;
            }
            t->aux = a;
        }
        l = realloc(t->lines, cap * sizeof *l);
        if (l == NULL) {
            return 0;
        }
        t->lines = l;
        t->capacity = cap;
    }
    memcpy(t->values + t->rows * (size_t)t->cols, row, (size_t)t->cols * sizeof *row);
    if (t->n_aux > 0) {
        memcpy(t->aux + t->rows * (size_t)t->n_aux, aux, (size_t)t->n_aux * sizeof *aux);
    }
    t->lines[t->rows] = line;
    t->rows++;
    return 1;
}

/*
 * Reads a whole CSV file into `t`. The first data line must have one of the
 * `allowed` column counts and every later one the same count. Returns 0, or
 * the exit status after printing why.
 */
static int read_table(const char *path, const int *allowed, int n_allowed, Table *t) {
    char buf[LINE_MAX_CHARS + 2]; /* the line, a "\r" and the NUL */
    FILE *f;
    unsigned long line = 0, first_data_line = 0;
    int seen_first = 0, rc = 0;
    int from_stdin = strcmp(path, "-") == 0;

    t->name = from_stdin ? "<stdin>" : path;
    if (from_stdin) {
        f = stdin;
    } else {
        f = fopen(path, "r");
        if (f == NULL) {
            fprintf(stderr, "magcal_csv: cannot open %s: %s\n", path, strerror(errno));
            return EXIT_LIBRARY;
        }
    }

    for (;;) {
        char *fields[MAX_FIELDS];
        double row[MAX_FIELDS], aux[MAX_AUX], parsed[MAX_FIELDS];
        char *p;
        int n, i, k, kept;
        size_t len;
        int got = read_line(f, buf, sizeof buf, &len);

        if (got == LINE_EOF) {
            break;
        }
        line++;
        if (got == LINE_TOO_LONG) {
            fprintf(stderr, "%s:%lu: line longer than %d characters\n", t->name, line,
                    LINE_MAX_CHARS);
            rc = EXIT_DATA;
            break;
        }
        if (got == LINE_NUL) {
            fprintf(stderr, "%s:%lu: line contains a NUL byte\n", t->name, line);
            rc = EXIT_DATA;
            break;
        }
        if (len > 0 && buf[len - 1] == '\r') {
            buf[--len] = '\0';
        }
        if (len > LINE_MAX_CHARS) {
            fprintf(stderr, "%s:%lu: line longer than %d characters\n", t->name, line,
                    LINE_MAX_CHARS);
            rc = EXIT_DATA;
            break;
        }

        for (p = buf; is_blank(*p); p++) {
        }
        if (*p == '\0' || *p == '#') {
            continue; /* blank line or comment */
        }

        n = split_fields(buf, fields);
        if (!seen_first) {
            double ignored;
            int header;
            seen_first = 1;
            header = *fields[0] != '\0' && !parse_number(fields[0], &ignored);
            /* The auxiliary inputs are the header's columns of their names. */
            for (k = 0; k < t->n_aux; k++) {
                t->aux_column[k] = -1;
                for (i = 0; header && i < n && i < MAX_FIELDS; i++) {
                    if (strcmp(fields[i], t->aux_names[k]) == 0) {
                        t->aux_column[k] = i;
                    }
                }
                if (t->aux_column[k] < 0) {
                    fprintf(stderr, "%s:%lu: --aux %s: no column of that name in the header\n",
                            t->name, line, t->aux_names[k]);
                    rc = EXIT_DATA;
                    break;
                }
            }
            if (rc != 0) {
                break;
            }
            if (header) {
                continue; /* header line */
            }
        }
        if (n > MAX_FIELDS || n < t->n_aux) {
            fprintf(stderr, "%s:%lu: %d fields, at most %d are read\n", t->name, line, n,
                    MAX_FIELDS);
            rc = EXIT_DATA;
            break;
        }
        n -= t->n_aux;

        if (t->cols == 0) {
            int ok = 0;
            for (k = 0; k < n_allowed; k++) {
                ok |= n == allowed[k];
            }
            if (!ok) {
                char expect[64];
                describe_allowed(allowed, n_allowed, expect, sizeof expect);
                fprintf(stderr, "%s:%lu: expected %s fields, got %d\n", t->name, line, expect, n);
                rc = EXIT_DATA;
                break;
            }
            t->cols = n;
            first_data_line = line;
        } else if (n != t->cols) {
            fprintf(stderr,
                    "%s:%lu: expected %d field%s like the first data line (line %lu), got %d\n",
                    t->name, line, t->cols, t->cols == 1 ? "" : "s", first_data_line, n);
            rc = EXIT_DATA;
            break;
        }

        for (i = 0; i < n + t->n_aux; i++) {
            if (*fields[i] == '\0') {
                fprintf(stderr, "%s:%lu: field %d is empty\n", t->name, line, i + 1);
                rc = EXIT_DATA;
                break;
            }
            if (!parse_number(fields[i], &parsed[i])) {
                fprintf(stderr, "%s:%lu: field %d (\"%.40s\") is not a number\n", t->name, line,
                        i + 1, fields[i]);
                rc = EXIT_DATA;
                break;
            }
            if (!isfinite(parsed[i])) {
                fprintf(stderr, "%s:%lu: field %d (\"%.40s\") is not a finite number\n", t->name,
                        line, i + 1, fields[i]);
                rc = EXIT_DATA;
                break;
            }
        }
        if (rc != 0) {
            break;
        }
        for (i = 0, kept = 0; i < n + t->n_aux; i++) {
            int is_aux = 0;
            for (k = 0; k < t->n_aux; k++) {
                if (t->aux_column[k] == i) {
                    aux[k] = parsed[i];
                    is_aux = 1;
                }
            }
            if (!is_aux) {
                row[kept++] = parsed[i];
            }
        }
        if (!table_push(t, row, aux, line)) {
            fprintf(stderr, "magcal_csv: out of memory after %lu lines of %s\n", line, t->name);
            rc = EXIT_LIBRARY;
            break;
        }
    }

    if (rc == 0 && ferror(f)) {
        fprintf(stderr, "magcal_csv: error reading %s: %s\n", t->name, strerror(errno));
        rc = EXIT_LIBRARY;
    }
    if (!from_stdin) {
        fclose(f);
    }
    if (rc != 0) {
        table_free(t);
    }
    return rc;
}

/* Splits --aux's comma-separated names into `t`; 0 on success, else the
 * exit status after printing why. */
static int parse_aux(char *names, Table *t) {
    char *p = names;
    t->n_aux = 0;
    for (;;) {
        char *comma = strchr(p, ',');
        if (comma != NULL) {
            *comma = '\0';
        }
        if (*p == '\0' || t->n_aux == MAX_AUX) {
            return usage_error("--aux takes 1 to %d column names, comma-separated", MAX_AUX);
        }
        t->aux_names[t->n_aux++] = p;
        if (comma == NULL) {
            return 0;
        }
        p = comma + 1;
    }
}

/* Parses a decimal option value in [0, max]; 1 on success. */
static int parse_unsigned(const char *s, uint64_t max, uint64_t *out) {
    char *end;
    unsigned long long v;
    if (*s < '0' || *s > '9') {
        return 0; /* also rejects "", "-1", "+1" and leading spaces */
    }
    errno = 0;
    v = strtoull(s, &end, 10);
    if (errno == ERANGE || *end != '\0' || v > max) {
        return 0;
    }
    *out = (uint64_t)v;
    return 1;
}

static int cmd_train(int argc, char **argv) {
    static const int allowed[] = {2, 5, 6};
    const char *positional[2];
    const char *export_path = NULL;
    int n_positional = 0, i, rc;
    int max_given = 0;
    MagcalConfig config = magcal_config_default();
    MagcalCalibrator *cal = NULL;
    MagcalReport report = MAGCAL_REPORT_INIT;
    MagcalStatus status;
    Table t = {0};
    size_t r;

    for (i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--model") == 0) {
            static const char *const names[] = {"auto",  "network",       "harmonic",
                                                "paper_network", "field", "hard_soft_iron"};
            static const uint32_t codes[] = {MAGCAL_MODEL_AUTO,         MAGCAL_MODEL_NETWORK,
                                             MAGCAL_MODEL_HARMONIC,     MAGCAL_MODEL_PAPER_NETWORK,
                                             MAGCAL_MODEL_FIELD,        MAGCAL_MODEL_HARD_SOFT_IRON};
            size_t k, found = sizeof names / sizeof names[0];
            if (i + 1 >= argc) {
                return usage_error("%s needs a value", a);
            }
            for (k = 0; k < sizeof names / sizeof names[0]; k++) {
                if (strcmp(argv[i + 1], names[k]) == 0) {
                    found = k;
                }
            }
            if (found == sizeof names / sizeof names[0]) {
                return usage_error("%s: unknown model \"%s\"", a, argv[i + 1]);
            }
            config.model = codes[found];
            i++;
        } else if (strcmp(a, "--hidden") == 0 || strcmp(a, "--max-samples") == 0 ||
            strcmp(a, "--seed") == 0 || strcmp(a, "--keep-per-sector") == 0) {
            uint64_t v;
            int is_seed = strcmp(a, "--seed") == 0;
            if (i + 1 >= argc) {
                return usage_error("%s needs a value", a);
            }
            if (!parse_unsigned(argv[i + 1], is_seed ? UINT64_MAX : UINT32_MAX, &v)) {
                return usage_error("%s: invalid value \"%s\"", a, argv[i + 1]);
            }
            if (strcmp(a, "--hidden") == 0) {
                config.hidden_neurons = (uint32_t)v;
            } else if (strcmp(a, "--keep-per-sector") == 0) {
                config.keep_per_sector = v;
            } else if (is_seed) {
                config.seed = v;
            } else {
                config.max_samples = (uint32_t)v;
                max_given = 1;
            }
            i++;
        } else if (strcmp(a, "--export-c") == 0) {
            if (i + 1 >= argc) {
                return usage_error("%s needs a value", a);
            }
            export_path = argv[++i];
        } else if (strcmp(a, "--aux") == 0) {
            if (i + 1 >= argc) {
                return usage_error("%s needs a value", a);
            }
            rc = parse_aux(argv[++i], &t);
            if (rc != 0) {
                return rc;
            }
            config.aux_inputs = (uint64_t)t.n_aux;
        } else if (a[0] == '-' && a[1] != '\0') {
            return usage_error("unknown option %s", a);
        } else if (n_positional < 2) {
            positional[n_positional++] = a;
        } else {
            return usage_error("unexpected argument %s", a);
        }
    }
    if (n_positional != 2) {
        return usage_error("%s", "train needs <samples.csv> and <model.json>");
    }

    rc = read_table(positional[0], allowed, 3, &t);
    if (rc != 0) {
        return rc;
    }
    if (!max_given) {
        /* Keep every sample: the library's default window is 10000. */
        config.max_samples = t.rows == 0 ? 1 : (uint32_t)(t.rows < WINDOW_LIMIT ? t.rows
                                                                                 : WINDOW_LIMIT);
        if (t.rows > WINDOW_LIMIT) {
            fprintf(stderr, "magcal_csv: %s has %lu samples; only the last %lu are used\n",
                    t.name, (unsigned long)t.rows, WINDOW_LIMIT);
        }
    } else if (config.max_samples < t.rows) {
        fprintf(stderr, "magcal_csv: --max-samples %lu: only the last %lu of %lu samples are used\n",
                (unsigned long)config.max_samples, (unsigned long)config.max_samples,
                (unsigned long)t.rows);
    }

    status = magcal_new(&config, &cal);
    if (status != MAGCAL_STATUS_OK) {
        rc = library_error("magcal_new", status);
        goto done;
    }
    for (r = 0; r < t.rows; r++) {
        const double *v = t.values + r * (size_t)t.cols;
        const double *aux = t.n_aux > 0 ? t.aux + r * (size_t)t.n_aux : NULL;
        size_t n_aux = (size_t)t.n_aux;
        status = t.cols == 2 ? magcal_add_sample(cal, v[0], v[1])
                 : t.cols == 5
                     ? magcal_add_field_sample_aux(cal, v[0], v[1], v[2], v[3], v[4], aux, n_aux)
                     : magcal_add_mag_sample_aux(cal, v[0], v[1], v[2], v[3], v[4], v[5], aux,
                                                 n_aux);
        if (status != MAGCAL_STATUS_OK) {
            /* The fields are finite, so this is a reading the library refuses. */
            fprintf(stderr, "%s:%lu: %s: %s\n", t.name, t.lines[r], magcal_status_string(status),
                    magcal_last_error_message());
            rc = status == MAGCAL_STATUS_INVALID_ARGUMENT ? EXIT_DATA : EXIT_LIBRARY;
            goto done;
        }
    }

    status = magcal_train(cal, &report);
    if (status != MAGCAL_STATUS_OK) {
        rc = library_error("training", status);
        goto done;
    }
    status = magcal_save(cal, positional[1]);
    if (status != MAGCAL_STATUS_OK) {
        rc = library_error("saving the model", status);
        goto done;
    }
    if (export_path != NULL) {
        rc = export_c(cal, export_path);
        if (rc != 0) {
            goto done;
        }
    }

    printf("read %lu samples (%d columns) from %s\n", (unsigned long)t.rows, t.cols, t.name);
    printf("model:            %s%s\n", model_name(report.model),
           report.field_reference_free ? " (without reference: magnetic heading plus offset)"
                                       : "");
    printf("samples used:     %u\n", report.samples_used);
    printf("samples rejected: %u\n", report.samples_rejected);
    printf("iterations:       %u\n", report.iterations);
    printf("train RMS:        %.4f deg\n", report.train_rms_deg);
    printf("noise:            %.4f deg\n", report.noise_deg);
    printf("max gap:          %.2f deg\n", report.max_gap_deg);
    printf("offset:           %.3f deg\n", report.offset_deg);
    /* Whether to trust it: the out-of-sample error against no calibration. */
    printf("CV RMS:           %.4f deg (cv_rms_deg: cross-validated estimate)\n",
           report.cv_rms_deg);
    printf("uncalibrated RMS: %.4f deg (uncalibrated_rms_deg: the compass alone)\n",
           report.uncalibrated_rms_deg);
    for (i = 0; i < (int)report.aux_inputs && i < MAX_AUX; i++) {
        static const char *const states[] = {"",         "fitted",          "kept from before",
                                             "constant", "not separable",   "needs a reference"};
        uint32_t s = report.aux_state[i];
        printf("aux %-12s  %s, (%.6g, %.6g, %.6g) per unit, removes %.3f deg\n",
               t.aux_names[i], s < 6 ? states[s] : "?", report.aux_per_unit[3 * i],
               report.aux_per_unit[3 * i + 1], report.aux_per_unit[3 * i + 2],
               report.aux_heading_error_deg[i]);
    }
    printf("model saved to %s\n", positional[1]);
    if (fflush(stdout) != 0) {
        fprintf(stderr, "magcal_csv: cannot write the report: %s\n", strerror(errno));
        rc = EXIT_LIBRARY;
    }

done:
    magcal_free(cal);
    table_free(&t);
    return rc;
}

static int cmd_correct(int argc, char **argv) {
    static const int allowed[] = {1, 2, 5, 6};
    const char *positional[3] = {NULL, NULL, NULL};
    int n_positional = 0, i, rc, has_reference;
    MagcalCalibrator *cal = NULL;
    MagcalStatus status;
    Table t = {0};
    double *compass = NULL, *truth = NULL, *accuracy = NULL;
    FILE *out = NULL;
    size_t r;

    for (i = 0; i < argc; i++) {
        const char *a = argv[i];
        if (strcmp(a, "--aux") == 0) {
            if (i + 1 >= argc) {
                return usage_error("%s needs a value", a);
            }
            rc = parse_aux(argv[++i], &t);
            if (rc != 0) {
                return rc;
            }
        } else if (a[0] == '-' && a[1] != '\0') {
            return usage_error("unknown option %s", a);
        } else if (n_positional < 3) {
            positional[n_positional++] = a;
        } else {
            return usage_error("unexpected argument %s", a);
        }
    }
    if (n_positional < 2) {
        return usage_error("%s", "correct needs <model.json> and <input.csv>");
    }

    status = magcal_load(positional[0], &cal);
    if (status != MAGCAL_STATUS_OK) {
        fprintf(stderr, "magcal_csv: cannot load the model %s: %s: %s\n", positional[0],
                magcal_status_string(status), magcal_last_error_message());
        return EXIT_LIBRARY;
    }
    rc = read_table(positional[1], allowed, 4, &t);
    if (rc != 0) {
        goto done;
    }
    has_reference = t.cols == 2 || t.cols == 6;

    compass = malloc((t.rows ? t.rows : 1) * sizeof *compass);
    truth = malloc((t.rows ? t.rows : 1) * sizeof *truth);
    accuracy = malloc((t.rows ? t.rows : 1) * sizeof *accuracy);
    if (compass == NULL || truth == NULL || accuracy == NULL) {
        fprintf(stderr, "magcal_csv: out of memory\n");
        rc = EXIT_LIBRARY;
        goto done;
    }
    for (r = 0; r < t.rows; r++) {
        const double *v = t.values + r * (size_t)t.cols;
        if (t.cols <= 2) {
            compass[r] = v[0];
        } else {
            status = magcal_compass_heading(v[0], v[1], v[2], v[3], v[4], &compass[r]);
            if (status == MAGCAL_STATUS_OK) {
                /* The reading itself, so that a field model calibrates the
                 * field (a heading model corrects its compass heading). */
                status = magcal_correct_mag_with_accuracy_aux(
                    cal, v[0], v[1], v[2], v[3], v[4],
                    t.n_aux > 0 ? t.aux + r * (size_t)t.n_aux : NULL, (size_t)t.n_aux,
                    &truth[r], &accuracy[r]);
            }
            if (status != MAGCAL_STATUS_OK) {
                fprintf(stderr, "%s:%lu: %s: %s\n", t.name, t.lines[r],
                        magcal_status_string(status), magcal_last_error_message());
                rc = status == MAGCAL_STATUS_INVALID_ARGUMENT ? EXIT_DATA : EXIT_LIBRARY;
                goto done;
            }
        }
    }
    if (t.rows > 0 && t.cols <= 2) {
        status = magcal_correct_batch(cal, compass, truth, t.rows);
        if (status != MAGCAL_STATUS_OK) {
            rc = library_error("magcal_correct_batch", status);
            goto done;
        }
        for (r = 0; r < t.rows; r++) {
            double unused;
            status = magcal_correct_with_accuracy(cal, compass[r], &unused, &accuracy[r]);
            if (status != MAGCAL_STATUS_OK) {
                rc = library_error("magcal_correct_with_accuracy", status);
                goto done;
            }
        }
    }

    /* Everything is computed before the output is opened: a failed run
     * leaves an existing output file alone. */
    if (positional[2] == NULL || strcmp(positional[2], "-") == 0) {
        out = stdout;
    } else {
        out = fopen(positional[2], "w");
        if (out == NULL) {
            fprintf(stderr, "magcal_csv: cannot create %s: %s\n", positional[2], strerror(errno));
            rc = EXIT_LIBRARY;
            goto done;
        }
    }
    fprintf(out, has_reference ? "compass_deg,true_deg,reference_deg,error_deg,accuracy_deg\n"
                               : "compass_deg,true_deg,accuracy_deg\n");
    {
        double sum_before = 0.0, sum_after = 0.0;
        for (r = 0; r < t.rows; r++) {
            if (has_reference) {
                double ref = t.values[r * (size_t)t.cols + (size_t)t.cols - 1];
                double before = wrap_180(compass[r] - ref), after = wrap_180(truth[r] - ref);
                sum_before += before * before;
                sum_after += after * after;
                fprintf(out, "%.6f,%.6f,%.6f,%.6f,%.6f\n", compass[r], truth[r], ref, after,
                        accuracy[r]);
            } else {
                fprintf(out, "%.6f,%.6f,%.6f\n", compass[r], truth[r], accuracy[r]);
            }
        }
        if (has_reference && t.rows > 0) {
            fprintf(stderr,
                    "magcal_csv: %lu headings with a reference: RMS error before %.4f deg, "
                    "after %.4f deg\n",
                    (unsigned long)t.rows, sqrt(sum_before / (double)t.rows),
                    sqrt(sum_after / (double)t.rows));
        }
    }
    if (fflush(out) != 0 || ferror(out)) {
        fprintf(stderr, "magcal_csv: cannot write %s: %s\n",
                out == stdout ? "<stdout>" : positional[2], strerror(errno));
        rc = EXIT_LIBRARY;
    }

done:
    if (out != NULL && out != stdout && fclose(out) != 0 && rc == 0) {
        fprintf(stderr, "magcal_csv: cannot write %s: %s\n", positional[2], strerror(errno));
        rc = EXIT_LIBRARY;
    }
    free(compass);
    free(truth);
    free(accuracy);
    table_free(&t);
    magcal_free(cal);
    return rc;
}

int main(int argc, char **argv) {
    int i;
    for (i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            fputs(USAGE, stdout);
            return 0;
        }
    }
    if (argc < 2) {
        return usage_error("%s", "missing command");
    }
    if (strcmp(argv[1], "train") == 0) {
        return cmd_train(argc - 2, argv + 2);
    }
    if (strcmp(argv[1], "correct") == 0) {
        return cmd_correct(argc - 2, argv + 2);
    }
    return usage_error("unknown command \"%s\"", argv[1]);
}
