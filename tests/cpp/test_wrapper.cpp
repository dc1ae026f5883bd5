// Tests of the C++ wrapper include/magcal.hpp, as a C++ user calls it: real
// outcomes of training and correction, the exceptions and their statuses,
// move semantics, model files and buffers, the free functions.
//
// Usage: test_wrapper TEMP_DIR   (an existing, empty directory for model files)
// Prints "N passed, M failed" last; exits non-zero if anything failed.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>
#include <utility>
#include <vector>

#include <unistd.h>

#include "magcal.hpp"

namespace {

int g_passed = 0;
int g_failed = 0;
std::string g_dir;

void record(bool ok, const char *what, const char *file, int line) {
    if (ok) {
        g_passed++;
    } else {
        g_failed++;
        std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", file, line, what);
    }
}

#define CHECK(cond) record(static_cast<bool>(cond), #cond, __FILE__, __LINE__)

// Runs `body`, which must throw magcal::Error with `want` and a non-empty
// what(); returns the message ("" if it did not throw as expected).
template <class F>
std::string expect_error(MagcalStatus want, F &&body, const char *what, const char *file,
                         int line) {
    try {
        body();
    } catch (const magcal::Error &e) {
        const std::string msg = e.what();
        if (e.status() == want && !msg.empty()) {
            g_passed++;
            return msg;
        }
        g_failed++;
        std::fprintf(stderr, "%s:%d: %s threw %s (\"%s\"), want %s\n", file, line, what,
                     e.status_name(), msg.c_str(), magcal::status_string(want));
        return std::string();
    } catch (const std::exception &e) {
        g_failed++;
        std::fprintf(stderr, "%s:%d: %s threw a non-magcal exception: %s\n", file, line, what,
                     e.what());
        return std::string();
    }
    g_failed++;
    std::fprintf(stderr, "%s:%d: %s did not throw, want %s\n", file, line, what,
                 magcal::status_string(want));
    return std::string();
}

#define EXPECT_ERROR(want, expr)                                                             \
    expect_error((want), [&]() { (void)(expr); }, #expr, __FILE__, __LINE__)

// Runs `body`, which must not throw.
template <class F> void expect_ok(F &&body, const char *what, const char *file, int line) {
    try {
        body();
        g_passed++;
    } catch (const magcal::Error &e) {
        g_failed++;
        std::fprintf(stderr, "%s:%d: %s threw %s: %s\n", file, line, what, e.status_name(),
                     e.what());
    }
}

#define EXPECT_OK(expr) expect_ok([&]() { (void)(expr); }, #expr, __FILE__, __LINE__)

// ---- helpers -----------------------------------------------------------------

constexpr double PI = 3.14159265358979323846;

double deg2rad(double d) { return d * PI / 180.0; }
double rad2deg(double r) { return r * 180.0 / PI; }

double wrap_360(double deg) {
    double r = std::fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

double wrap_180(double deg) { return wrap_360(deg + 180.0) - 180.0; }

bool in_circle(double h) { return h >= 0.0 && h < 360.0; }

// A distorted 2-D compass: body field (cos psi, -sin psi) scaled by
// (1.3, 1.1), offset by (0.2, -0.15), heading plus a declination of 7 degrees.
double compass_at(double truth_deg) {
    const double psi = deg2rad(truth_deg);
    const double mx = 1.3 * std::cos(psi) + 0.2;
    const double my = 1.1 * -std::sin(psi) - 0.15;
    return wrap_360(rad2deg(std::atan2(-my, mx)) + 7.0);
}

// Tiny deterministic pseudo-noise, about +-0.01 degrees.
double noise(int i) { return 0.01 * std::sin(12.9898 * i + 78.233); }

// One turn of samples, truth 0..360 step 0.5.
void add_turn(magcal::Calibrator &cal) {
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        cal.add_sample(compass_at(truth) + noise(i), truth);
    }
}

magcal::Calibrator trained_calibrator() {
    magcal::Calibrator cal;
    add_turn(cal);
    cal.train();
    return cal;
}

bool reports_equal(const MagcalReport &a, const MagcalReport &b) {
    return a.samples_used == b.samples_used && a.samples_rejected == b.samples_rejected &&
           a.iterations == b.iterations && a.train_rms_deg == b.train_rms_deg &&
           a.max_gap_deg == b.max_gap_deg && a.noise_deg == b.noise_deg &&
           a.offset_deg == b.offset_deg && a.cv_rms_deg == b.cv_rms_deg &&
           a.uncalibrated_rms_deg == b.uncalibrated_rms_deg &&
           a.samples_dropped == b.samples_dropped;
}

// Both calibrators correct every compass heading of a fine grid to the same bits.
bool corrects_identically(const magcal::Calibrator &a, const magcal::Calibrator &b) {
    for (int i = 0; i < 3600; i++) {
        const double c = 0.1 * i + 0.05;
        const double x = a.correct(c);
        const double y = b.correct(c);
        if (std::memcmp(&x, &y, sizeof x) != 0) {
            return false;
        }
    }
    return true;
}

std::string path_in(const char *name) { return g_dir + "/" + name; }

std::vector<char> read_file(const std::string &path) {
    std::ifstream in(path, std::ios::binary);
    return std::vector<char>(std::istreambuf_iterator<char>(in),
                             std::istreambuf_iterator<char>());
}

bool file_exists(const std::string &path) { return std::ifstream(path).good(); }

bool write_file(const std::string &path, const std::string &data) {
    std::ofstream out(path, std::ios::binary);
    out << data;
    return static_cast<bool>(out);
}

// Resident memory of this process in bytes (Linux).
long resident_bytes() {
    long pages = 0, resident = 0;
    std::FILE *f = std::fopen("/proc/self/statm", "r");
    if (f == nullptr) {
        return -1;
    }
    const int n = std::fscanf(f, "%ld %ld", &pages, &resident);
    std::fclose(f);
    return n == 2 ? resident * sysconf(_SC_PAGESIZE) : -1;
}

// Moves the argument through a function, so that self-move-assignment does
// not draw a compiler warning.
template <class T> T &same(T &x) { return x; }

// ---- compile-time properties -------------------------------------------------

static_assert(std::is_base_of<std::runtime_error, magcal::Error>::value,
              "magcal::Error is a std::runtime_error");
static_assert(std::is_default_constructible<magcal::Calibrator>::value, "defaults");
static_assert(std::is_constructible<magcal::Calibrator, const MagcalConfig &>::value,
              "from a config");
static_assert(!std::is_convertible<MagcalConfig, magcal::Calibrator>::value,
              "the config constructor is explicit");
static_assert(!std::is_copy_constructible<magcal::Calibrator>::value, "move-only");
static_assert(!std::is_copy_assignable<magcal::Calibrator>::value, "move-only");
static_assert(std::is_nothrow_move_constructible<magcal::Calibrator>::value, "noexcept move");
static_assert(std::is_nothrow_move_assignable<magcal::Calibrator>::value, "noexcept move");
static_assert(std::is_nothrow_destructible<magcal::Calibrator>::value, "noexcept destructor");
static_assert(std::is_nothrow_swappable<magcal::Calibrator>::value, "noexcept swap");
static_assert(noexcept(std::declval<const magcal::Calibrator &>().sample_count()), "noexcept");
static_assert(noexcept(magcal::default_config()), "noexcept");
static_assert(std::is_same<decltype(std::declval<magcal::Calibrator &>().train()),
                           MagcalReport>::value,
              "train returns the report");
static_assert(std::is_same<decltype(std::declval<const magcal::Calibrator &>().coverage()),
                           std::array<std::uint32_t, MAGCAL_COVERAGE_BINS>>::value,
              "coverage is an array of the C bins");
static_assert(std::is_same<decltype(magcal::Calibrator::load(std::string())),
                           magcal::Calibrator>::value,
              "load is a static factory");

// Mutating calls are not available on a const Calibrator; reading ones are.
template <class T, class = void> struct can_train : std::false_type {};
template <class T>
struct can_train<T, std::void_t<decltype(std::declval<T>().train())>> : std::true_type {};
template <class T, class = void> struct can_add : std::false_type {};
template <class T>
struct can_add<T, std::void_t<decltype(std::declval<T>().add_sample(1.0, 2.0))>>
    : std::true_type {};
template <class T, class = void> struct can_clear : std::false_type {};
template <class T>
struct can_clear<T, std::void_t<decltype(std::declval<T>().clear_samples())>>
    : std::true_type {};
template <class T, class = void> struct can_correct : std::false_type {};
template <class T>
struct can_correct<T, std::void_t<decltype(std::declval<T>().correct(1.0)),
                                  decltype(std::declval<T>().correct(std::vector<double>())),
                                  decltype(std::declval<T>().report()),
                                  decltype(std::declval<T>().coverage()),
                                  decltype(std::declval<T>().to_buffer()),
                                  decltype(std::declval<T>().save(std::string()))>>
    : std::true_type {};

static_assert(can_train<magcal::Calibrator &>::value, "train is non-const");
static_assert(!can_train<const magcal::Calibrator &>::value, "train is non-const");
static_assert(!can_add<const magcal::Calibrator &>::value, "add_sample is non-const");
static_assert(!can_clear<const magcal::Calibrator &>::value, "clear_samples is non-const");
static_assert(can_correct<const magcal::Calibrator &>::value, "read-only calls are const");

// ---- tests ---------------------------------------------------------------------

void test_version_and_config() {
    const std::string want = std::to_string(MAGCAL_VERSION_MAJOR) + "." +
                             std::to_string(MAGCAL_VERSION_MINOR) + "." +
                             std::to_string(MAGCAL_VERSION_PATCH);
    CHECK(magcal::version() == want);
    CHECK(magcal::version() == magcal_version());
    CHECK(std::string(magcal::status_string(MAGCAL_STATUS_OK)) == "MAGCAL_STATUS_OK");
    CHECK(std::string(magcal::status_string(MAGCAL_STATUS_FORMAT)) == "MAGCAL_STATUS_FORMAT");

    const MagcalConfig d = magcal::default_config();
    const MagcalConfig c = magcal_config_default();
    CHECK(d.hidden_neurons == 12 && d.max_samples == 10000 && d.robust == 1);
    CHECK(d.hidden_neurons == c.hidden_neurons && d.seed == c.seed &&
          d.max_samples == c.max_samples && d.restarts == c.restarts &&
          d.max_iterations == c.max_iterations && d.weight_decay == c.weight_decay &&
          d.max_gap_deg == c.max_gap_deg && d.robust == c.robust);
}

void test_construction() {
    EXPECT_OK(magcal::Calibrator());
    EXPECT_OK(magcal::Calibrator(magcal::default_config()));
    {
        magcal::Calibrator cal;
        CHECK(static_cast<bool>(cal));
        CHECK(cal.handle() != nullptr);
        CHECK(cal.sample_count() == 0);
    }
    MagcalConfig bad = magcal::default_config();
    bad.hidden_neurons = 0;
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::Calibrator(bad));
    bad = magcal::default_config();
    bad.robust = 2;
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::Calibrator(bad));
    bad = magcal::default_config();
    bad.weight_decay = std::nan("");
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::Calibrator(bad));
}

void test_error_type() {
    magcal::Calibrator fresh;

    // what() is exactly the library's message for the same failure.
    double d = 0.0;
    CHECK(magcal_correct(fresh.handle(), 10.0, &d) == MAGCAL_STATUS_NOT_TRAINED);
    const std::string c_message = magcal_last_error_message();
    CHECK(!c_message.empty());
    try {
        (void)fresh.correct(10.0);
        CHECK(false);
    } catch (const magcal::Error &e) {
        CHECK(e.status() == MAGCAL_STATUS_NOT_TRAINED);
        CHECK(std::string(e.status_name()) == "MAGCAL_STATUS_NOT_TRAINED");
        CHECK(e.what() == c_message);
        // The message was copied: later successful calls clear the library's
        // message but not the exception's.
        (void)magcal::compass_heading(1.0, 0.0, 0.5, 0.0, 0.0);
        CHECK(std::string(magcal_last_error_message()).empty());
        CHECK(e.what() == c_message);
    }

    // Catchable as the standard bases, and copyable like any exception.
    try {
        fresh.train();
        CHECK(false);
    } catch (const std::runtime_error &e) {
        CHECK(std::string(e.what()).find("samples") != std::string::npos);
        const auto *me = dynamic_cast<const magcal::Error *>(&e);
        CHECK(me != nullptr && me->status() == MAGCAL_STATUS_INSUFFICIENT_DATA);
        if (me != nullptr) {
            const magcal::Error copy = *me;
            CHECK(copy.status() == me->status() && std::string(copy.what()) == e.what());
        }
    }

    // An Error made by hand without a message names its status.
    const magcal::Error bare(MAGCAL_STATUS_IO, "");
    CHECK(std::string(bare.what()) == "MAGCAL_STATUS_IO");
    const magcal::Error own(MAGCAL_STATUS_FORMAT, "custom");
    CHECK(std::string(own.what()) == "custom" && own.status() == MAGCAL_STATUS_FORMAT);
}

void test_not_trained() {
    magcal::Calibrator fresh;
    const magcal::Calibrator &c = fresh;
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.correct(10.0));
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.correct(std::vector<double>{1.0, 2.0}));
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.correct(std::vector<double>()));
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.report());
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.to_buffer());
    const std::string path = path_in("never.json");
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, c.save(path));
    CHECK(!file_exists(path));
    // Reading calls that need no model work on a fresh calibrator.
    std::array<std::uint32_t, MAGCAL_COVERAGE_BINS> counts{};
    counts[3] = 99;
    EXPECT_OK(counts = c.coverage());
    bool all_zero = true;
    for (std::uint32_t n : counts) {
        all_zero = all_zero && n == 0;
    }
    CHECK(all_zero);
}

void test_invalid_numbers(const magcal::Calibrator &trained) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    magcal::Calibrator cal;
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_sample(nan, 10.0));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_sample(10.0, nan));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_sample(inf, 10.0));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_sample(10.0, -inf));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_mag_sample(nan, 0.0, 0.5, 0, 0, 10));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_mag_sample(1.0, 0.0, 0.5, 0, 0, nan));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_mag_sample(1.0, 0.0, 0.5, 0, 91, 10));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.add_mag_sample(0.0, 0.0, 45, 0, 0, 10));
    CHECK(cal.sample_count() == 0); // nothing was added
    EXPECT_OK(cal.add_sample(-30.0, 725.0)); // any finite value
    CHECK(cal.sample_count() == 1);

    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, trained.correct(nan));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, trained.correct(inf));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT,
                 trained.correct(std::vector<double>{10.0, nan, 30.0}));
    // The pointer form writes nothing unless every input is finite.
    double in[3] = {10.0, 20.0, inf};
    double out[3] = {-1.0, -1.0, -1.0};
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, trained.correct(in, out, 3));
    CHECK(out[0] == -1.0 && out[1] == -1.0 && out[2] == -1.0);

    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::compass_heading(nan, 0, 0.5, 0, 0));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::compass_heading(1, 0, 0.5, 0, -91));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::compass_heading(0, 0, 45, 0, 0));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, magcal::compass_heading(1, 0, 0.5, inf, 0));
}

void test_training(const magcal::Calibrator &trained, const MagcalReport &r) {
    CHECK(r.samples_used == 720);
    CHECK(r.samples_rejected == 0);
    CHECK(r.iterations > 0);
    CHECK(r.train_rms_deg >= 0.0 && r.train_rms_deg < 0.5);
    CHECK(r.max_gap_deg > 0.0 && r.max_gap_deg < 1.0);
    CHECK(r.noise_deg >= 0.0 && r.noise_deg < 0.5);
    CHECK(r.offset_deg >= -180.0 && r.offset_deg < 180.0);
    CHECK(std::fabs(r.offset_deg + 7.0) < 3.0);
    CHECK(reports_equal(trained.report(), r));
    CHECK(trained.sample_count() == 720);

    // Many headings, both sides of the 0/360 seam in the true and in the
    // compass heading (the compass reads about 0 near truth 353).
    std::vector<double> truths;
    for (int i = 0; i < 720; i++) {
        truths.push_back(0.5 * i + 0.25);
    }
    const double seam[] = {0.0,   0.001, 0.01,  0.25,  359.5, 359.75, 359.99, 359.999,
                           352.0, 352.5, 352.9, 353.0, 353.5, 354.0,  7.0,    180.0};
    truths.insert(truths.end(), std::begin(seam), std::end(seam));
    double worst = 0.0, worst_truth = 0.0;
    bool all_in_range = true;
    bool seam_crossed = false;
    for (double truth : truths) {
        const double c = compass_at(truth);
        seam_crossed = seam_crossed || c > 359.0 || c < 1.0;
        const double t = trained.correct(c);
        all_in_range = all_in_range && in_circle(t);
        const double err = std::fabs(wrap_180(t - truth));
        if (err > worst) {
            worst = err;
            worst_truth = truth;
        }
    }
    CHECK(seam_crossed);
    CHECK(all_in_range);
    CHECK(worst < 0.5);
    std::printf("worst correction error %.4f deg (at truth %.3f) over %zu headings\n", worst,
                worst_truth, truths.size());

    // The raw compass really was off: the correction did something.
    double raw_worst = 0.0;
    for (double truth : truths) {
        raw_worst = std::fmax(raw_worst, std::fabs(wrap_180(compass_at(truth) - truth)));
    }
    CHECK(raw_worst > 10.0);

    // Inputs are periodic; outputs always in [0, 360).
    const double t = trained.correct(42.5);
    CHECK(std::fabs(wrap_180(trained.correct(42.5 + 720.0) - t)) < 1e-9);
    CHECK(std::fabs(wrap_180(trained.correct(42.5 - 360.0) - t)) < 1e-9);
    CHECK(in_circle(trained.correct(1e300)));
    CHECK(in_circle(trained.correct(-1e-300)));

    // Same samples and seed, same model.
    const magcal::Calibrator again = trained_calibrator();
    CHECK(corrects_identically(again, trained));
    CHECK(reports_equal(again.report(), r));
}

void test_vector_correct(const magcal::Calibrator &trained) {
    std::vector<double> in;
    for (int i = 0; i < 1000; i++) {
        in.push_back(-400.0 + 0.9 * i + 0.001 * i * i); // outside [0, 360) too
    }
    const std::vector<double> out = trained.correct(in);
    CHECK(out.size() == in.size());
    bool same = out.size() == in.size();
    for (std::size_t i = 0; same && i < in.size(); i++) {
        const double one = trained.correct(in[i]);
        same = std::memcmp(&one, &out[i], sizeof one) == 0;
    }
    CHECK(same);

    // The pointer form, in place.
    std::vector<double> place = in;
    EXPECT_OK(trained.correct(place.data(), place.data(), place.size()));
    CHECK(place == out);

    // Empty in, empty out; nothing to do is fine on a trained calibrator.
    std::vector<double> none;
    EXPECT_OK(none = trained.correct(std::vector<double>()));
    CHECK(none.empty());
}

void test_insufficient_data() {
    {   // Too few samples: 10.
        magcal::Calibrator cal;
        for (int i = 0; i < 10; i++) {
            cal.add_sample(compass_at(36.0 * i), 36.0 * i);
        }
        const std::string msg = EXPECT_ERROR(MAGCAL_STATUS_INSUFFICIENT_DATA, cal.train());
        CHECK(msg.find("samples") != std::string::npos);
        EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, cal.report());
        EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, cal.correct(10.0));
    }
    {   // No samples at all.
        magcal::Calibrator cal;
        EXPECT_ERROR(MAGCAL_STATUS_INSUFFICIENT_DATA, cal.train());
    }
    {   // A 90-degree gap in reference headings.
        magcal::Calibrator cal;
        for (int i = 0; i < 720; i++) {
            const double truth = 0.5 * i;
            if (truth < 100.0 || truth >= 190.0) {
                cal.add_sample(compass_at(truth) + noise(i), truth);
            }
        }
        CHECK(cal.sample_count() == 540);
        const std::string msg = EXPECT_ERROR(MAGCAL_STATUS_INSUFFICIENT_DATA, cal.train());
        CHECK(msg.find("gap") != std::string::npos);
    }
}

void test_export_c() {
    magcal::Calibrator untrained;
    EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, untrained.export_c("compass"));
    magcal::Calibrator cal = trained_calibrator();
    const std::string header = cal.export_c("compass");
    CHECK(header.find("static inline compass_real compass_correct(compass_real compass_deg)") !=
          std::string::npos);
    CHECK(header.find("#ifdef COMPASS_FLOAT") != std::string::npos);
    CHECK(header.back() == '\n');
    const std::string msg = EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.export_c("9lives"));
    CHECK(msg.find("C identifier") != std::string::npos);
}

void test_failed_train_keeps_model() {
    magcal::Calibrator cal = trained_calibrator();
    const MagcalReport before = cal.report();
    const std::vector<char> model = cal.to_buffer();
    cal.clear_samples();
    CHECK(cal.sample_count() == 0);
    // The model stays in use after clear_samples ...
    EXPECT_OK(cal.correct(10.0));
    for (int i = 0; i < 10; i++) {
        cal.add_sample(36.0 * i, 36.0 * i);
    }
    // ... and after a failed training.
    EXPECT_ERROR(MAGCAL_STATUS_INSUFFICIENT_DATA, cal.train());
    CHECK(reports_equal(cal.report(), before));
    CHECK(cal.to_buffer() == model);
}

void test_retrain_every() {
    MagcalConfig config = magcal::default_config();
    CHECK(config.retrain_every == 0);
    config.retrain_every = 240;
    magcal::Calibrator cal(config);
    CHECK(cal.last_training().trainings == 0);
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        cal.add_sample(compass_at(truth) + noise(i), truth);
        if (i == 239) {
            // A third of the turn: the scheduled training refused (a gap),
            // the add did not throw and kept its sample.
            const magcal::Calibrator::LastTraining last = cal.last_training();
            CHECK(last.status == MAGCAL_STATUS_INSUFFICIENT_DATA);
            CHECK(last.message.find("gap") != std::string::npos);
            CHECK(last.trainings == 1 && cal.sample_count() == 240);
            EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, cal.report());
        }
    }
    // Trained by the 720th add; train() never called.
    const magcal::Calibrator::LastTraining last = cal.last_training();
    CHECK(last.status == MAGCAL_STATUS_OK && last.message.empty() && last.trainings == 3);
    CHECK(cal.report().samples_used == 720);
    CHECK(std::fabs(wrap_180(cal.correct(compass_at(123.0)) - 123.0)) < 0.5);
}

void test_window_and_coverage() {
    MagcalConfig config = magcal::default_config();
    config.max_samples = 100;
    magcal::Calibrator cal(config);
    for (int i = 0; i < 150; i++) {
        cal.add_sample(static_cast<double>(i), static_cast<double>(i));
    }
    CHECK(cal.sample_count() == 100);
    // The oldest were dropped: references 50..149 remain.
    const auto counts = cal.coverage();
    CHECK(counts.size() == 36);
    CHECK(counts[0] == 0 && counts[4] == 0);
    CHECK(counts[5] == 10 && counts[14] == 10);
    CHECK(counts[15] == 0);

    magcal::Calibrator full;
    add_turn(full);
    const auto turn = full.coverage();
    std::uint32_t total = 0;
    bool even = true;
    for (std::uint32_t n : turn) {
        total += n;
        even = even && n == 20;
    }
    CHECK(even && total == 720);
    full.clear_samples();
    CHECK(full.sample_count() == 0);
    CHECK(full.coverage()[0] == 0);
}

void test_rejected() {
    // A turn with 40 samples pushed 15 degrees off by a disturbance.
    magcal::Calibrator cal;
    CHECK(cal.rejected().empty());
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        const double disturbance = (i >= 300 && i < 340) ? 15.0 : 0.0;
        cal.add_sample(compass_at(truth) + noise(i) + disturbance, truth);
    }
    std::vector<bool> flags = cal.rejected();
    CHECK(flags.size() == 720);
    CHECK(std::count(flags.begin(), flags.end(), true) == 0);
    const MagcalReport report = cal.train();
    flags = cal.rejected();
    CHECK(flags.size() == 720);
    CHECK(std::count(flags.begin(), flags.end(), true) ==
          static_cast<std::ptrdiff_t>(report.samples_rejected));
    CHECK(std::all_of(flags.begin() + 300, flags.begin() + 340, [](bool f) { return f; }));
    CHECK(std::count(flags.begin(), flags.begin() + 300, true) < 20);
}

// A level car whose reading follows a current: the offset per amp is
// fitted and taken off again (docs/currents.md).
void test_aux_inputs() {
    MagcalConfig cfg = magcal::default_config();
    cfg.aux_inputs = 1;
    magcal::Calibrator cal(cfg);
    const int n = 720;
    std::vector<double> mx(n), my(n), mz(n), roll(n, 0.0), pitch(n, 0.0), ref(n), amps(n),
        out(n);
    for (int i = 0; i < n; i++) {
        ref[i] = 0.5 * i;
        amps[i] = 40.0 + 35.0 * std::sin(0.37 * i) + 20.0 * std::cos(0.011 * i);
        const double psi = deg2rad(ref[i] + 14.0);
        mx[i] = 1.1 * std::cos(psi) + 0.1 * std::sin(psi) + 2.4 + 0.004 * amps[i];
        my[i] = -0.9 * std::sin(psi) + 0.05 * std::cos(psi) - 1.8 - 0.002 * amps[i];
        mz[i] = 2.9 + 0.003 * amps[i];
    }
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT,
                 cal.add_mag_sample(mx[0], my[0], mz[0], 0.0, 0.0, ref[0]));
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT,
                 cal.add_mag_sample_aux(mx[0], my[0], mz[0], 0.0, 0.0, ref[0], {1.0, 2.0}));
    cal.add_mag_samples(mx.data(), my.data(), mz.data(), roll.data(), pitch.data(), ref.data(),
                        n, amps.data(), 1);
    CHECK(cal.sample_count() == static_cast<std::size_t>(n));
    const MagcalReport r = cal.train();
    CHECK(r.aux_inputs == 1 && r.aux_state[0] == MAGCAL_AUX_FITTED);
    CHECK(std::fabs(r.aux_per_unit[0] - 0.004) < 2e-4);
    cal.correct_mag_aux(mx.data(), my.data(), mz.data(), roll.data(), pitch.data(), amps.data(),
                        1, out.data(), n);
    double worst = 0.0;
    for (int i = 0; i < n; i += 11) {
        const double h = cal.correct_mag_aux(mx[i], my[i], mz[i], 0.0, 0.0, {amps[i]});
        CHECK(h == out[i]);
        worst = std::max(worst, std::fabs(wrap_180(h - ref[i])));
    }
    CHECK(worst < 0.5);
    const auto h = cal.correct_mag_with_accuracy_aux(mx[3], my[3], mz[3], 0.0, 0.0, {amps[3]});
    CHECK(h.degrees == out[3] && h.accuracy_deg > 0.0);
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, cal.correct_mag(mx[3], my[3], mz[3], 0.0, 0.0));
    // A batch of field samples is all or nothing.
    magcal::Calibrator plain;
    pitch[3] = 95.0;
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT,
                 plain.add_field_samples(mx.data(), my.data(), mz.data(), roll.data(),
                                         pitch.data(), n));
    CHECK(plain.sample_count() == 0);
}

void test_mag_samples() {
    // Rotates a navigation-frame field (north, east, down) into the body frame
    // (x forward, y right, z down) of a vehicle with the given attitude.
    auto body_field = [](const double n[3], double heading, double pitch, double roll,
                         double m[3]) {
        const double cp = std::cos(deg2rad(heading)), sp = std::sin(deg2rad(heading));
        const double ct = std::cos(deg2rad(pitch)), st = std::sin(deg2rad(pitch));
        const double cr = std::cos(deg2rad(roll)), sr = std::sin(deg2rad(roll));
        const double x1 = cp * n[0] + sp * n[1], y1 = -sp * n[0] + cp * n[1], z1 = n[2];
        const double x2 = ct * x1 - st * z1, y2 = y1, z2 = st * x1 + ct * z1;
        m[0] = x2;
        m[1] = cr * y2 + sr * z2;
        m[2] = -sr * y2 + cr * z2;
    };
    const double field[3] = {20.0, 0.0, 45.0};
    double m[3];

    // Level cardinal directions.
    CHECK(std::fabs(magcal::compass_heading(1.0, 0.0, 0.5, 0.0, 0.0)) < 1e-12);
    CHECK(std::fabs(magcal::compass_heading(0.0, -1.0, 0.5, 0.0, 0.0) - 90.0) < 1e-12);
    CHECK(std::fabs(magcal::compass_heading(-1.0, 0.0, 0.5, 0.0, 0.0) - 180.0) < 1e-12);
    CHECK(std::fabs(magcal::compass_heading(0.0, 1.0, 0.5, 0.0, 0.0) - 270.0) < 1e-12);
    CHECK(std::fabs(magcal::compass_heading(1.0, -1.0, 0.5, 0.0, 0.0) - 45.0) < 1e-12);
    CHECK(in_circle(magcal::compass_heading(1.0, 1e-17, 0.5, 0.0, 0.0)));
    // Tilted: the attitude given comes back, and equals the C function.
    body_field(field, 30.0, 10.0, -20.0, m);
    const double h = magcal::compass_heading(m[0], m[1], m[2], -20.0, 10.0);
    CHECK(std::fabs(h - 30.0) < 1e-9);
    double c_h = -1.0;
    CHECK(magcal_compass_heading(m[0], m[1], m[2], -20.0, 10.0, &c_h) == MAGCAL_STATUS_OK);
    CHECK(h == c_h);
    CHECK(std::fabs(wrap_180(magcal::compass_heading(m[0], m[1], m[2], 0.0, 0.0) - 30.0)) >
          1.0);

    // One turn of tilted readings from a magnetometer with hard iron trains.
    magcal::Calibrator cal;
    auto reading = [&](double truth, double out[3], double &pitch, double &roll) {
        pitch = 15.0 * std::sin(deg2rad(3.0 * truth));
        roll = -10.0 * std::cos(deg2rad(2.0 * truth));
        body_field(field, truth, pitch, roll, out);
        out[0] += 4.0;
        out[1] -= 3.0;
        out[2] += 1.0;
    };
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        double pitch = 0.0, roll = 0.0;
        reading(truth, m, pitch, roll);
        cal.add_mag_sample(m[0], m[1], m[2], roll, pitch, truth);
    }
    CHECK(cal.sample_count() == 720);
    const auto counts = cal.coverage();
    CHECK(counts[0] == 20 && counts[35] == 20);
    EXPECT_OK(cal.train());
    double worst = 0.0, raw_worst = 0.0;
    for (int i = 0; i < 72; i++) {
        const double truth = 5.0 * i + 0.25; // between the samples
        double pitch = 0.0, roll = 0.0;
        reading(truth, m, pitch, roll);
        const double compass = magcal::compass_heading(m[0], m[1], m[2], roll, pitch);
        raw_worst = std::fmax(raw_worst, std::fabs(wrap_180(compass - truth)));
        worst = std::fmax(worst, std::fabs(wrap_180(cal.correct(compass) - truth)));
    }
    CHECK(raw_worst > 1.0);
    CHECK(worst < 0.5);
    // The default chose the field model (3-D: the attitude varies), and
    // its correct_mag calibrates the reading itself.
    CHECK(cal.report().model == MAGCAL_MODEL_FIELD);
    CHECK(cal.report().field_variant == MAGCAL_FIELD_BODY);
    {
        double mag_worst = 0.0;
        for (int i = 0; i < 72; i++) {
            const double truth = 5.0 * i + 0.25;
            double pitch = 0.0, roll = 0.0;
            reading(truth, m, pitch, roll);
            mag_worst = std::fmax(
                mag_worst, std::fabs(wrap_180(cal.correct_mag(m[0], m[1], m[2], roll, pitch) - truth)));
        }
        CHECK(mag_worst < 0.1);
        double pitch = 0.0, roll = 0.0;
        reading(40.0, m, pitch, roll);
        const auto h = cal.correct_mag_with_accuracy(m[0], m[1], m[2], roll, pitch);
        CHECK(h.degrees == cal.correct_mag(m[0], m[1], m[2], roll, pitch));
        CHECK(h.accuracy_deg > 0.0 && h.accuracy_deg < 2.0);
        const auto off = cal.correct_mag_with_accuracy(m[0] + 20.0, m[1], m[2], roll, pitch);
        CHECK(off.accuracy_deg > 5.0 * h.accuracy_deg);
        EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT,
                     cal.correct_mag_with_accuracy(NAN, m[1], m[2], roll, pitch));
    }
    // correct_mag of a heading model is correct() of the reading's compass heading.
    {
        MagcalConfig network = magcal::default_config();
        network.model = MAGCAL_MODEL_NETWORK;
        magcal::Calibrator heading(network);
        for (int i = 0; i < 720; i++) {
            const double truth = 0.5 * i;
            double pitch = 0.0, roll = 0.0;
            reading(truth, m, pitch, roll);
            heading.add_mag_sample(m[0], m[1], m[2], roll, pitch, truth);
        }
        CHECK(heading.train().model == MAGCAL_MODEL_NETWORK);
        double pitch = 0.0, roll = 0.0;
        reading(123.0, m, pitch, roll);
        CHECK(heading.correct_mag(m[0], m[1], m[2], roll, pitch) ==
              heading.correct(magcal::compass_heading(m[0], m[1], m[2], roll, pitch)));
    }

    // A hard iron three times the horizontal field: heading models are
    // refused, the field model calibrates the readings.
    MagcalConfig config = magcal::default_config();
    config.model = MAGCAL_MODEL_FIELD;
    MagcalConfig network_config = magcal::default_config();
    network_config.model = MAGCAL_MODEL_NETWORK;
    magcal::Calibrator heading_model(network_config), field_model(config);
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        body_field(field, truth, 0.0, 0.0, m);
        m[0] += 55.0;
        m[1] -= 30.0;
        heading_model.add_mag_sample(m[0], m[1], m[2], 0.0, 0.0, truth);
        field_model.add_mag_sample(m[0], m[1], m[2], 0.0, 0.0, truth);
    }
    EXPECT_ERROR(MAGCAL_STATUS_INSUFFICIENT_DATA, heading_model.train());
    const MagcalReport fr = field_model.train();
    CHECK(fr.model == MAGCAL_MODEL_FIELD && fr.field_variant == MAGCAL_FIELD_LEVELLED);
    CHECK(std::fabs(fr.hard_iron[0] - 55.0) < 1e-6 && std::fabs(fr.hard_iron[1] + 30.0) < 1e-6);
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, field_model.correct(10.0));
    worst = 0.0;
    for (int i = 0; i < 72; i++) {
        const double truth = 5.0 * i + 0.25;
        body_field(field, truth, 0.0, 0.0, m);
        m[0] += 55.0;
        m[1] -= 30.0;
        worst = std::fmax(worst,
                          std::fabs(wrap_180(field_model.correct_mag(m[0], m[1], m[2], 0.0, 0.0) -
                                             truth)));
    }
    CHECK(worst < 0.05);

    // The same readings without a reference: the ellipse alone finds the
    // hard iron, and the heading is magnetic (one offset from the truth).
    magcal::Calibrator free_model;
    for (int i = 0; i < 720; i++) {
        body_field(field, 0.5 * i, 0.0, 0.0, m);
        free_model.add_field_sample(m[0] + 55.0, m[1] - 30.0, m[2], 0.0, 0.0);
    }
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, free_model.add_field_sample(NAN, 0, 0, 0, 0));
    const MagcalReport free_report = free_model.train();
    CHECK(free_report.field_reference_free == 1);
    CHECK(std::fabs(free_report.hard_iron[0] - 55.0) < 1e-6);
    double first = 0.0, spread = 0.0;
    for (int i = 0; i < 72; i++) {
        const double truth = 5.0 * i + 0.25;
        body_field(field, truth, 0.0, 0.0, m);
        const double e =
            wrap_180(free_model.correct_mag(m[0] + 55.0, m[1] - 30.0, m[2], 0.0, 0.0) - truth);
        if (i == 0) {
            first = e;
        }
        spread = std::fmax(spread, std::fabs(wrap_180(e - first)));
    }
    CHECK(spread < 1e-6);
}

void test_file_round_trip(const magcal::Calibrator &trained, const MagcalReport &r) {
    const std::string path = path_in("model.json");
    EXPECT_OK(trained.save(path));
    CHECK(file_exists(path));
    {
        const magcal::Calibrator loaded = magcal::Calibrator::load(path);
        CHECK(corrects_identically(loaded, trained));
        CHECK(reports_equal(loaded.report(), r));
        CHECK(loaded.sample_count() == 0);
        CHECK(read_file(path) == trained.to_buffer()); // the file holds the buffer's bytes
    }
    // The const char * and std::filesystem::path overloads.
    const std::string path2 = path_in("model2.json");
    EXPECT_OK(trained.save(path2.c_str()));
    CHECK(read_file(path2) == read_file(path));
    const std::filesystem::path path3 = std::filesystem::path(g_dir) / "model3.json";
    EXPECT_OK(trained.save(path3));
    CHECK(read_file(path3.string()) == read_file(path));
    {
        const magcal::Calibrator a = magcal::Calibrator::load(path2.c_str());
        const magcal::Calibrator b = magcal::Calibrator::load(path3);
        CHECK(corrects_identically(a, trained));
        CHECK(corrects_identically(b, trained));
    }
    // Saving over an existing file replaces it.
    EXPECT_OK(trained.save(path));
    CHECK(read_file(path) == trained.to_buffer());

    // Failures.
    const std::string missing = path_in("missing.json");
    const std::string msg = EXPECT_ERROR(MAGCAL_STATUS_IO, magcal::Calibrator::load(missing));
    CHECK(msg.find("missing.json") != std::string::npos);
    EXPECT_ERROR(MAGCAL_STATUS_IO, trained.save(path_in("no/such/dir/model.json")));
    EXPECT_ERROR(MAGCAL_STATUS_IO, magcal::Calibrator::load(g_dir)); // a directory
    EXPECT_ERROR(MAGCAL_STATUS_INVALID_ARGUMENT, trained.save(std::string()));
    const std::string garbage = path_in("garbage.json");
    CHECK(write_file(garbage, "this is not a model"));
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::load(garbage));
    EXPECT_ERROR(MAGCAL_STATUS_NULL_POINTER,
                 magcal::Calibrator::load(static_cast<const char *>(nullptr)));
}

void test_buffer_round_trip(const magcal::Calibrator &trained, const MagcalReport &r) {
    const std::vector<char> bytes = trained.to_buffer();
    CHECK(bytes.size() > 100);
    std::size_t need = 0;
    CHECK(magcal_save_to_buffer(trained.handle(), nullptr, 0, &need) == MAGCAL_STATUS_OK);
    CHECK(bytes.size() == need);
    const std::string text(bytes.begin(), bytes.end());
    CHECK(text.find("\"magcal-model\"") != std::string::npos);
    CHECK(text.find('\0') == std::string::npos);

    const magcal::Calibrator a = magcal::Calibrator::from_buffer(bytes);
    const magcal::Calibrator b = magcal::Calibrator::from_buffer(std::string_view(text));
    const magcal::Calibrator c = magcal::Calibrator::from_buffer(text.data(), text.size());
    CHECK(corrects_identically(a, trained));
    CHECK(corrects_identically(b, trained));
    CHECK(corrects_identically(c, trained));
    CHECK(reports_equal(a.report(), r));
    CHECK(a.sample_count() == 0);
    CHECK(a.to_buffer() == bytes); // and it saves to the same bytes

    // Not a model.
    const std::string msg =
        EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer("not json"));
    CHECK(msg.find("JSON") != std::string::npos);
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer(std::vector<char>()));
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer(std::string_view()));
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer(nullptr, 0));
    EXPECT_ERROR(MAGCAL_STATUS_NULL_POINTER, magcal::Calibrator::from_buffer(nullptr, 5));
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer("{\"a\": 1}"));
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT,
                 magcal::Calibrator::from_buffer(text.data(), text.size() / 2));
    const std::vector<char> binary = {'\x00', '\xff', '\x7f', '{'};
    EXPECT_ERROR(MAGCAL_STATUS_FORMAT, magcal::Calibrator::from_buffer(binary));
}

// Calls on a moved-from calibrator throw NULL_POINTER, never crash.
void check_empty(magcal::Calibrator &gone) {
    const magcal::Calibrator &c = gone;
    CHECK(!gone);
    CHECK(gone.handle() == nullptr);
    CHECK(gone.sample_count() == 0);
    const MagcalStatus np = MAGCAL_STATUS_NULL_POINTER;
    EXPECT_ERROR(np, gone.add_sample(1.0, 2.0));
    EXPECT_ERROR(np, gone.add_mag_sample(1.0, 0.0, 0.5, 0.0, 0.0, 2.0));
    EXPECT_ERROR(np, gone.clear_samples());
    EXPECT_ERROR(np, gone.train());
    EXPECT_ERROR(np, c.report());
    EXPECT_ERROR(np, c.coverage());
    EXPECT_ERROR(np, c.correct(10.0));
    EXPECT_ERROR(np, c.correct(std::vector<double>{10.0, 20.0}));
    EXPECT_ERROR(np, c.correct(std::vector<double>()));
    EXPECT_ERROR(np, c.save(path_in("from_empty.json")));
    EXPECT_ERROR(np, c.to_buffer());
    CHECK(!file_exists(path_in("from_empty.json")));
}

void test_move_semantics(const magcal::Calibrator &trained) {
    {   // Move construction takes the handle and leaves the source empty.
        magcal::Calibrator a = trained_calibrator();
        MagcalCalibrator *h = a.handle();
        magcal::Calibrator b(std::move(a));
        CHECK(b.handle() == h);
        CHECK(static_cast<bool>(b));
        CHECK(corrects_identically(b, trained));
        CHECK(b.sample_count() == 720);
        check_empty(a);

        // Assigning to the moved-from object makes it usable again.
        a = std::move(b);
        CHECK(a.handle() == h);
        CHECK(corrects_identically(a, trained));
        check_empty(b);

        // Self-move-assignment keeps the handle.
        a = std::move(same(a));
        CHECK(a.handle() == h);
        CHECK(corrects_identically(a, trained));

        // Moving an empty one into an empty one is fine too.
        b = magcal::Calibrator(std::move(same(b)));
        check_empty(b);
    } // a, and the empty b, are destroyed here

    {   // Move assignment over a live calibrator frees the old one.
        magcal::Calibrator a = trained_calibrator();
        magcal::Calibrator b;
        b.add_sample(1.0, 2.0);
        MagcalCalibrator *ha = a.handle();
        b = std::move(a);
        CHECK(b.handle() == ha);
        CHECK(b.sample_count() == 720);
        CHECK(corrects_identically(b, trained));
        check_empty(a);
    }

    {   // swap
        magcal::Calibrator a = trained_calibrator();
        magcal::Calibrator b;
        MagcalCalibrator *ha = a.handle(), *hb = b.handle();
        swap(a, b);
        CHECK(a.handle() == hb && b.handle() == ha);
        EXPECT_ERROR(MAGCAL_STATUS_NOT_TRAINED, a.correct(1.0));
        EXPECT_OK(b.correct(1.0));
    }

    {   // In containers: a vector of calibrators reallocates by moving.
        std::vector<magcal::Calibrator> all;
        for (int i = 0; i < 20; i++) {
            all.emplace_back();
            all.back().add_sample(static_cast<double>(i), static_cast<double>(i));
        }
        bool ok = true;
        for (const auto &c : all) {
            ok = ok && c.sample_count() == 1;
        }
        CHECK(ok);
    }

    // No leak through move assignment: replace a calibrator holding a large
    // window many times; if the old handles were not freed, memory would grow
    // by about a megabyte each time.
    MagcalConfig big = magcal::default_config();
    big.max_samples = 20000;
    magcal::Calibrator keep(big);
    auto fill_and_replace = [&]() {
        magcal::Calibrator next(big);
        for (int i = 0; i < 20000; i++) {
            next.add_sample(0.018 * i, 0.018 * i);
        }
        keep = std::move(next);
    };
    // Warm up the allocator (and fill the freed-block quarantine of tools
    // such as valgrind, about 20 MB, after which freed memory is reused).
    for (int i = 0; i < 30; i++) {
        fill_and_replace();
    }
    const long before = resident_bytes();
    for (int i = 0; i < 60; i++) {
        fill_and_replace();
    }
    const long after = resident_bytes();
    CHECK(keep.sample_count() == 20000);
    CHECK(before > 0 && after > 0);
    CHECK(after - before < 16L * 1024 * 1024);
    std::printf("resident memory over 60 move assignments: %+ld KiB\n",
                (after - before) / 1024);
}

void test_threads(const magcal::Calibrator &trained) {
    // Const calls from many threads at once on one calibrator.
    std::vector<double> in;
    for (int i = 0; i < 3600; i++) {
        in.push_back(0.1 * i);
    }
    const std::vector<double> want = trained.correct(in);
    std::vector<int> same(4, 0);
    std::vector<std::string> messages(4);
    std::vector<std::thread> threads;
    for (int t = 0; t < 4; t++) {
        threads.emplace_back([&, t]() {
            bool ok = true;
            for (int round = 0; round < 5; round++) {
                for (std::size_t i = 0; i < in.size(); i++) {
                    ok = ok && trained.correct(in[i]) == want[i];
                }
                ok = ok && trained.correct(in) == want;
            }
            same[static_cast<std::size_t>(t)] = ok ? 1 : 0;
            // Each thread's error carries its own message.
            try {
                (void)trained.correct(t % 2 == 0 ? std::numeric_limits<double>::quiet_NaN()
                                                  : std::numeric_limits<double>::infinity());
            } catch (const magcal::Error &e) {
                messages[static_cast<std::size_t>(t)] = e.what();
            }
        });
    }
    for (auto &th : threads) {
        th.join();
    }
    CHECK(same == std::vector<int>(4, 1));
    bool messages_ok = true;
    for (const auto &m : messages) {
        messages_ok = messages_ok && !m.empty();
    }
    CHECK(messages_ok);
}

} // namespace

int main(int argc, char **argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s TEMP_DIR\n", argv[0]);
        return 2;
    }
    g_dir = argv[1];

    try {
        magcal::Calibrator trained;
        add_turn(trained);
        const MagcalReport report = trained.train();
        std::printf("trained: %u samples, %u rejected, %u iterations, rms %.4f, offset %.3f\n",
                    report.samples_used, report.samples_rejected, report.iterations,
                    report.train_rms_deg, report.offset_deg);

        test_version_and_config();
        test_construction();
        test_error_type();
        test_not_trained();
        test_invalid_numbers(trained);
        test_training(trained, report);
        test_vector_correct(trained);
        test_insufficient_data();
        test_failed_train_keeps_model();
    test_export_c();
        test_retrain_every();
        test_window_and_coverage();
        test_rejected();
        test_mag_samples();
        test_aux_inputs();
        test_file_round_trip(trained, report);
        test_buffer_round_trip(trained, report);
        test_move_semantics(trained);
        test_threads(trained);
    } catch (const magcal::Error &e) {
        g_failed++;
        std::fprintf(stderr, "unexpected magcal::Error %s: %s\n", e.status_name(), e.what());
    } catch (const std::exception &e) {
        g_failed++;
        std::fprintf(stderr, "unexpected exception: %s\n", e.what());
    }

    std::printf("%d passed, %d failed\n", g_passed, g_failed);
    return g_failed == 0 ? 0 : 1;
}
