// magcal.hpp's status-returning members, compiled with -fno-exceptions (and,
// by tests/cpp_wrapper.rs, also with exceptions: the try_ members exist in
// both modes). Usage: test_no_exceptions TEMP_DIR. Prints "N passed, M failed".
#include "magcal.hpp"

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <string>

#if defined(__cpp_exceptions) && !defined(MAGCAL_EXPECT_EXCEPTIONS)
#error "compile this test with -fno-exceptions (or define MAGCAL_EXPECT_EXCEPTIONS)"
#endif
#if !defined(__cpp_exceptions) && !defined(MAGCAL_NO_EXCEPTIONS)
#error "magcal.hpp did not switch to MAGCAL_NO_EXCEPTIONS under -fno-exceptions"
#endif

static int g_passed = 0;
static int g_failed = 0;

#define CHECK(cond)                                                            \
    do {                                                                       \
        if (cond) {                                                            \
            ++g_passed;                                                        \
        } else {                                                               \
            ++g_failed;                                                        \
            std::printf("FAILED %s:%d: %s\n", __FILE__, __LINE__, #cond);      \
        }                                                                      \
    } while (0)

// A compass with a hard iron: a one-cycle deviation of 3 degrees, 5 offset.
static double compass_at(double true_deg) {
    const double rad = true_deg * 3.14159265358979323846 / 180.0;
    return true_deg + 5.0 + 3.0 * std::sin(rad);
}

static double angle_diff(double a, double b) {
    double d = std::fmod(a - b + 540.0, 360.0) - 180.0;
    return std::fabs(d);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        std::fprintf(stderr, "usage: %s TEMP_DIR\n", argv[0]);
        return 64;
    }
    const std::string model = std::string(argv[1]) + "/no_exceptions_model.json";

    // An empty calibrator until create() succeeds.
    magcal::Calibrator cal(nullptr);
    CHECK(!cal);
    CHECK(cal.sample_count() == 0);
    MagcalConfig bad = magcal::default_config();
    bad.hidden_neurons = 0;
    CHECK(magcal::Calibrator::create(bad, cal) == MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(!cal);
    CHECK(std::strlen(magcal::last_error_message()) > 0);

    MagcalConfig cfg = magcal::default_config();
    cfg.seed = 3;
    CHECK(magcal::Calibrator::create(cfg, cal) == MAGCAL_STATUS_OK);
    CHECK(static_cast<bool>(cal));
    CHECK(std::strcmp(magcal::last_error_message(), "") == 0);

    // Before training: statuses, and the out-parameter stays untouched.
    double heading = -1.0;
    CHECK(cal.try_correct(10.0, heading) == MAGCAL_STATUS_NOT_TRAINED);
    CHECK(heading == -1.0);
    MagcalReport report{};
    CHECK(cal.try_report(report) == MAGCAL_STATUS_NOT_TRAINED);
    CHECK(cal.try_add_sample(NAN, 1.0) == MAGCAL_STATUS_INVALID_ARGUMENT);
    CHECK(cal.try_train(report) == MAGCAL_STATUS_INSUFFICIENT_DATA);

    for (int i = 0; i < 720; ++i) {
        const double reference = i * 0.5;
        if (cal.try_add_sample(compass_at(reference), reference) != MAGCAL_STATUS_OK) ++g_failed;
    }
    CHECK(cal.sample_count() == 720);
    std::array<std::uint32_t, MAGCAL_COVERAGE_BINS> bins{};
    CHECK(cal.try_coverage(bins) == MAGCAL_STATUS_OK);
    CHECK(bins[0] == 20 && bins[35] == 20);

    CHECK(cal.try_train(report) == MAGCAL_STATUS_OK);
    CHECK(report.samples_used == 720);
    CHECK(cal.try_correct(compass_at(123.0), heading) == MAGCAL_STATUS_OK);
    CHECK(angle_diff(heading, 123.0) < 0.5);

    double batch[3] = {compass_at(0.0), compass_at(90.0), compass_at(270.0)};
    CHECK(cal.try_correct(batch, batch, 3) == MAGCAL_STATUS_OK);
    CHECK(angle_diff(batch[0], 0.0) < 0.5 && angle_diff(batch[1], 90.0) < 0.5 &&
          angle_diff(batch[2], 270.0) < 0.5);

    // Save, then load into another calibrator; a failed load leaves it alone.
    CHECK(cal.try_save(model.c_str()) == MAGCAL_STATUS_OK);
    magcal::Calibrator loaded(nullptr);
    const std::string missing = std::string(argv[1]) + "/no_such_model.json";
    CHECK(magcal::Calibrator::try_load(missing.c_str(), loaded) == MAGCAL_STATUS_IO);
    CHECK(!loaded);
    CHECK(magcal::Calibrator::try_load(model.c_str(), loaded) == MAGCAL_STATUS_OK);
    double again = 0.0;
    CHECK(loaded.try_correct(compass_at(123.0), again) == MAGCAL_STATUS_OK);
    CHECK(again == heading);
    magcal::Calibrator from_bytes(nullptr);
    CHECK(magcal::Calibrator::try_from_buffer("not json", 8, from_bytes) == MAGCAL_STATUS_FORMAT);
    CHECK(!from_bytes);

    double h = 0.0;
    CHECK(magcal::try_compass_heading(1.0, 0.0, 0.5, 0.0, 0.0, h) == MAGCAL_STATUS_OK);
    CHECK(angle_diff(h, 0.0) < 1e-9);
    CHECK(magcal::try_compass_heading(0.0, 0.0, 1.0, 0.0, 0.0, h) ==
          MAGCAL_STATUS_INVALID_ARGUMENT);

    CHECK(cal.try_clear_samples() == MAGCAL_STATUS_OK);
    CHECK(cal.sample_count() == 0);

    std::printf("%d passed, %d failed\n", g_passed, g_failed);
    return g_failed == 0 ? 0 : 1;
}
