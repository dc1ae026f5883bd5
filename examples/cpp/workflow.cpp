// The whole magcal workflow from C++, with the RAII wrapper include/magcal.hpp:
//
//   construct -> add samples -> train -> correct -> save -> load
//
// The samples come from a simulated compass with hard iron (a bias) and soft
// iron (unequal scale factors), read while a reference heading (GPS/INS) is
// at hand. After training, the calibrator corrects the compass on its own.
// Every failure throws magcal::Error; the handles are freed by destructors.
//
// Build from the crate root after `cargo build`, and run:
//   c++ -std=c++17 -Iinclude examples/cpp/workflow.cpp -o workflow_cpp
//       -Ltarget/debug -lmagcal -Wl,-rpath,"$PWD/target/debug"   (one line)
//   ./workflow_cpp [MODEL_PATH]        (default "magcal_model.json")
// (tests/cpp_wrapper.rs builds and runs it.)

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "magcal.hpp"

namespace {

constexpr double PI = 3.14159265358979323846;

// Wraps degrees into [0, 360).
double wrap_360(double deg) {
    double r = std::fmod(deg, 360.0);
    if (r < 0.0) {
        r += 360.0;
    }
    return r >= 360.0 ? 0.0 : r;
}

// Wraps a difference of headings into [-180, 180).
double wrap_180(double deg) { return wrap_360(deg + 180.0) - 180.0; }

// What a distorted compass reads at true heading `truth_deg`: the horizontal
// body field (cos psi, -sin psi) is scaled by (1.3, 1.1) and offset by
// (0.2, -0.15), and the heading is off by a declination of 7 degrees.
double simulated_compass(double truth_deg) {
    const double psi = truth_deg * PI / 180.0;
    const double mx = 1.3 * std::cos(psi) + 0.2;
    const double my = 1.1 * -std::sin(psi) - 0.15;
    return wrap_360(std::atan2(-my, mx) * 180.0 / PI + 7.0);
}

int run(const std::string &path) {
    // A fresh calibrator has no model yet: asking it to correct throws.
    try {
        magcal::Calibrator fresh;
        std::printf("unexpected: %.3f\n", fresh.correct(10.0));
        return 1;
    } catch (const magcal::Error &e) {
        std::printf("before training: %s: %s\n", e.status_name(), e.what());
    }

    // Start from the defaults and change what you need.
    MagcalConfig config = magcal::default_config();
    config.seed = 42;
    magcal::Calibrator cal(config);

    // One full turn while a reference heading is known, a sample every 0.5
    // degrees; a tiny deterministic "noise" stands in for sensor noise.
    for (int i = 0; i < 720; i++) {
        const double truth = 0.5 * i;
        const double noise = 0.02 * std::sin(12.9898 * i);
        cal.add_sample(simulated_compass(truth) + noise, truth);
    }
    std::printf("magcal %s: %zu samples\n", magcal::version().c_str(), cal.sample_count());

    const MagcalReport report = cal.train();
    std::printf("trained on %u samples (%u rejected) in %u iterations\n", report.samples_used,
                report.samples_rejected, report.iterations);
    std::printf("  rms %.4f deg, noise %.4f deg, largest gap %.2f deg, offset %.3f deg\n",
                report.train_rms_deg, report.noise_deg, report.max_gap_deg,
                report.offset_deg);

    // Correct single headings.
    std::printf("  truth   error before   error after\n");
    for (int i = 0; i < 8; i++) {
        const double truth = 45.0 * i + 10.0;
        const double compass = simulated_compass(truth);
        const double corrected = cal.correct(compass);
        std::printf("  %5.1f   %+12.3f   %+11.4f\n", truth, wrap_180(compass - truth),
                    wrap_180(corrected - truth));
    }

    // Correct many headings in one call.
    const std::vector<double> headings = cal.correct(std::vector<double>{0.0, 90.0, 180.0, 270.0});
    std::printf("  compass 0, 90, 180, 270 -> %.3f, %.3f, %.3f, %.3f\n", headings[0],
                headings[1], headings[2], headings[3]);

    // Save the model and load it back: the copy corrects bit-identically.
    cal.save(path);
    const magcal::Calibrator loaded = magcal::Calibrator::load(path);
    for (int i = 0; i < 3600; i++) {
        const double compass = 0.1 * i;
        const double a = cal.correct(compass);
        const double b = loaded.correct(compass);
        if (a != b) {
            std::fprintf(stderr, "loaded model differs at %.1f: %.17g vs %.17g\n", compass, a,
                         b);
            return 1;
        }
    }
    std::printf("saved to %s and loaded back: identical corrections\n", path.c_str());
    return 0;
}

} // namespace

int main(int argc, char **argv) {
    const std::string path = argc > 1 ? argv[1] : "magcal_model.json";
    try {
        return run(path);
    } catch (const magcal::Error &e) {
        // The status says what kind of failure; what() is the library's explanation.
        std::fprintf(stderr, "magcal failed: %s: %s\n", e.status_name(), e.what());
        return 1;
    }
}
