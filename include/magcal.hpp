/**
 * @file magcal.hpp
 * @brief magcal.hpp: a header-only C++17 RAII wrapper over the magcal C API (magcal.h).
 *
 *     magcal::Calibrator cal;                  // or cal(cfg) with a MagcalConfig
 *     cal.add_sample(compass_deg, reference_deg);
 *     MagcalReport report = cal.train();
 *     double heading = cal.correct(compass_deg);
 *
 * Conventions:
 *  - Every failure throws magcal::Error (a std::runtime_error): what() is the
 *    library's message, copied at once, and status() the MagcalStatus.
 *  - Without exceptions (-fno-exceptions, detected, or MAGCAL_NO_EXCEPTIONS
 *    defined before including this header) the throwing members are left
 *    out and the status-returning ones remain, in both modes:
 *
 *      magcal::Calibrator cal(nullptr);                    // empty
 *      if (magcal::Calibrator::create(cfg, cal) != MAGCAL_STATUS_OK) ...
 *      MagcalStatus st = cal.try_train(report);            // try_correct, try_save, ...
 *      if (st != MAGCAL_STATUS_OK) puts(magcal::last_error_message());
 *
 *    Each try_ member returns the MagcalStatus and writes its result only on
 *    MAGCAL_STATUS_OK; magcal::last_error_message() then holds the message.
 *  - Thread safety is the C API's: const member functions only read
 *    (`const MagcalCalibrator *`), non-const ones change the calibrator, and
 *    every member but the destructor, the move assignment and create() may
 *    run on any thread at the same time as any other on one Calibrator
 *    (the library synchronises them). In particular train() runs beside
 *    correct(), correct_mag(), the accuracies, report(), last_training()
 *    and save(): they use the model in use until the new one is published,
 *    whole, when train() ends, and never wait for the fit. Samples added
 *    during a training go to the window for the next one; a second train()
 *    meanwhile waits for the first to end. With
 *    MagcalConfig.retrain_in_background = 1 the library refits on a thread
 *    of its own every retrain_every samples and the adds return at once;
 *    the destructor stops that thread (after a refit in progress).
 *    Distinct Calibrators are independent.
 *  - Calibrator is move-only. A moved-from Calibrator is empty: destroying or
 *    assigning to it is fine, and calls on it throw Error with
 *    MAGCAL_STATUS_NULL_POINTER (sample_count() gives 0, as in C).
 *  - Headings are degrees, clockwise from north; results are in [0, 360).
 *
 * Link with libmagcal (shared or static) as for the C API.
 */

#ifndef MAGCAL_HPP
#define MAGCAL_HPP

#include <array>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#if !defined(MAGCAL_HPP_NO_FILESYSTEM) && defined(__has_include)
#if __has_include(<filesystem>)
#include <filesystem>
#define MAGCAL_HPP_HAS_FILESYSTEM 1
#endif
#endif

#include "magcal.h"

#if !defined(MAGCAL_NO_EXCEPTIONS) && !defined(__cpp_exceptions) && !defined(__EXCEPTIONS)
/** Defined (by the user, or here when exceptions are off): the throwing
 * members are left out and the status-returning try_ members remain. */
#define MAGCAL_NO_EXCEPTIONS 1
#endif

namespace magcal {

/// This thread's message about the last failed call ("" after a success).
inline const char *last_error_message() noexcept { return magcal_last_error_message(); }

/// The static name of a status, e.g. "MAGCAL_STATUS_OK" (any value accepted).
inline const char *status_string(MagcalStatus status) noexcept {
    return magcal_status_string(status);
}

/// A failed magcal call: what() is the library's message, status() its code.
class Error : public std::runtime_error {
public:
    /// An error with `status` and `message` (the status name if `message` is empty).
    Error(MagcalStatus status, const std::string &message)
        : std::runtime_error(message.empty() ? std::string(magcal_status_string(status))
                                             : message),
          status_(status) {}

    /// The MagcalStatus the call returned (never MAGCAL_STATUS_OK).
    MagcalStatus status() const noexcept { return status_; }

    /// The static name of status(), e.g. "MAGCAL_STATUS_NOT_TRAINED".
    const char *status_name() const noexcept { return magcal_status_string(status_); }

private:
    MagcalStatus status_;
};

namespace detail {

#ifndef MAGCAL_NO_EXCEPTIONS
/// Throws Error for a failed status, copying this thread's message first.
inline void check(MagcalStatus status) {
    if (status != MAGCAL_STATUS_OK) {
        // Copied before anything else can call into the library.
        std::string message(magcal_last_error_message());
        throw Error(status, message);
    }
}
#endif

#ifdef MAGCAL_HPP_HAS_FILESYSTEM
/// A path as the library takes it: the native bytes on POSIX (any bytes,
/// as the file system's), UTF-8 elsewhere.
inline std::string native_path(const std::filesystem::path &path) {
#if !defined(_WIN32)
    return path.native();
#elif defined(__cpp_char8_t)
    const auto s = path.u8string(); // std::u8string since C++20
    return std::string(s.begin(), s.end());
#else
    return path.u8string();
#endif
}
#endif

} // namespace detail

/// The default configuration (12 hidden neurons, default seed, a window of
/// 10000 samples, robust loss): start from it and change what you need.
inline MagcalConfig default_config() noexcept { return magcal_config_default(); }

/// The library version, e.g. "0.1.0" (of the library linked, which should
/// match the MAGCAL_VERSION_* macros of the header).
inline std::string version() { return std::string(magcal_version()); }

/// Compass heading in [0, 360) degrees into `heading` from a body-frame
/// field (x forward, y right, z down; any unit) and roll and pitch in
/// degrees. INVALID_ARGUMENT: NaN or infinity, pitch outside [-90, 90],
/// zero horizontal field.
inline MagcalStatus try_compass_heading(double mx, double my, double mz, double roll_deg,
                                        double pitch_deg, double &heading) noexcept {
    return magcal_compass_heading(mx, my, mz, roll_deg, pitch_deg, &heading);
}

#ifndef MAGCAL_NO_EXCEPTIONS
/// As try_compass_heading(), returning the heading. Throws Error.
inline double compass_heading(double mx, double my, double mz, double roll_deg,
                              double pitch_deg) {
    double heading = 0.0;
    detail::check(try_compass_heading(mx, my, mz, roll_deg, pitch_deg, heading));
    return heading;
}
#endif

/// Owns one MagcalCalibrator: samples, configuration and the trained model.
/// Const member functions may run on one Calibrator from many threads at
/// once; non-const ones need exclusive access.
class Calibrator {
public:
    /// An empty calibrator (no handle), to be filled by create(), try_load()
    /// or try_from_buffer(), or assigned to.
    explicit Calibrator(std::nullptr_t) noexcept {}

    Calibrator(const Calibrator &) = delete;
    Calibrator &operator=(const Calibrator &) = delete;

    /// Takes over `other`'s handle; `other` is left empty.
    Calibrator(Calibrator &&other) noexcept : handle_(std::exchange(other.handle_, nullptr)) {}

    /// Frees this calibrator's handle and takes over `other`'s; `other` is left empty.
    Calibrator &operator=(Calibrator &&other) noexcept {
        if (this != &other) {
            magcal_free(handle_);
            handle_ = std::exchange(other.handle_, nullptr);
        }
        return *this;
    }

    /// Frees the handle (nothing for an empty calibrator).
    ~Calibrator() { magcal_free(handle_); }

    // --- status-returning members (with or without exceptions) -------------

    /// Makes `out` a new calibrator with `config` (start from
    /// default_config()). INVALID_ARGUMENT: a field out of range.
    static MagcalStatus create(const MagcalConfig &config, Calibrator &out) noexcept {
        MagcalCalibrator *handle = nullptr;
        const MagcalStatus status = magcal_new(&config, &handle);
        return adopt(status, handle, out);
    }
    /// Makes `out` a new calibrator with the default configuration.
    static MagcalStatus create(Calibrator &out) noexcept {
        MagcalCalibrator *handle = nullptr;
        const MagcalStatus status = magcal_new(nullptr, &handle);
        return adopt(status, handle, out);
    }
    /// Makes `out` the model saved at `path` (INVALID_ARGUMENT, IO, FORMAT).
    static MagcalStatus try_load(const char *path, Calibrator &out) noexcept {
        MagcalCalibrator *handle = nullptr;
        const MagcalStatus status = magcal_load(path, &handle);
        return adopt(status, handle, out);
    }
    /// Makes `out` the model in `len` bytes written by to_buffer() (FORMAT).
    static MagcalStatus try_from_buffer(const char *data, std::size_t len,
                                        Calibrator &out) noexcept {
        // An empty container may have no storage: zero bytes are still bytes.
        const char *bytes = (data == nullptr && len == 0) ? "" : data;
        MagcalCalibrator *handle = nullptr;
        const MagcalStatus status = magcal_load_from_buffer(bytes, len, &handle);
        return adopt(status, handle, out);
    }

    /// add_sample() without exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_sample(double compass_deg, double reference_deg) noexcept {
        return magcal_add_sample(handle_, compass_deg, reference_deg);
    }
    /// add_mag_sample() without exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_mag_sample(double mx, double my, double mz, double roll_deg,
                                    double pitch_deg, double reference_deg) noexcept {
        return magcal_add_mag_sample(handle_, mx, my, mz, roll_deg, pitch_deg, reference_deg);
    }
    /// add_mag_sample() with the reference's stated accuracy, without
    /// exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_mag_sample(double mx, double my, double mz, double roll_deg,
                                    double pitch_deg, double reference_deg,
                                    double reference_accuracy_deg) noexcept {
        return magcal_add_mag_sample_with_accuracy(handle_, mx, my, mz, roll_deg, pitch_deg,
                                                   reference_deg, reference_accuracy_deg);
    }
    /// add_field_sample() without exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_field_sample(double mx, double my, double mz, double roll_deg,
                                      double pitch_deg) noexcept {
        return magcal_add_field_sample(handle_, mx, my, mz, roll_deg, pitch_deg);
    }
    /// correct_mag_with_accuracy() without exceptions.
    MagcalStatus try_correct_mag_with_accuracy(double mx, double my, double mz, double roll_deg,
                                               double pitch_deg, double &true_deg,
                                               double &accuracy_deg) const noexcept {
        return magcal_correct_mag_with_accuracy(handle_, mx, my, mz, roll_deg, pitch_deg,
                                                &true_deg, &accuracy_deg);
    }
    /// add_mag_sample_aux() without exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_mag_sample_aux(double mx, double my, double mz, double roll_deg,
                                        double pitch_deg, double reference_deg,
                                        const double *aux, std::size_t n_aux) noexcept {
        return magcal_add_mag_sample_aux(handle_, mx, my, mz, roll_deg, pitch_deg,
                                         reference_deg, aux, n_aux);
    }
    /// add_field_sample_aux() without exceptions (INVALID_ARGUMENT).
    MagcalStatus try_add_field_sample_aux(double mx, double my, double mz, double roll_deg,
                                          double pitch_deg, const double *aux,
                                          std::size_t n_aux) noexcept {
        return magcal_add_field_sample_aux(handle_, mx, my, mz, roll_deg, pitch_deg, aux, n_aux);
    }
    /// add_mag_samples() without exceptions (INVALID_ARGUMENT, NULL_POINTER).
    MagcalStatus try_add_mag_samples(const double *mx, const double *my, const double *mz,
                                     const double *roll_deg, const double *pitch_deg,
                                     const double *reference_deg, const double *aux,
                                     std::size_t n_aux, std::size_t n) noexcept {
        return magcal_add_mag_samples_aux(handle_, mx, my, mz, roll_deg, pitch_deg,
                                          reference_deg, aux, n_aux, n);
    }
    /// add_field_samples() without exceptions (INVALID_ARGUMENT, NULL_POINTER).
    MagcalStatus try_add_field_samples(const double *mx, const double *my, const double *mz,
                                       const double *roll_deg, const double *pitch_deg,
                                       const double *aux, std::size_t n_aux,
                                       std::size_t n) noexcept {
        return magcal_add_field_samples_aux(handle_, mx, my, mz, roll_deg, pitch_deg, aux,
                                            n_aux, n);
    }
    /// correct_mag_aux() into `true_deg` (INVALID_ARGUMENT, NOT_TRAINED).
    MagcalStatus try_correct_mag_aux(double mx, double my, double mz, double roll_deg,
                                     double pitch_deg, const double *aux, std::size_t n_aux,
                                     double &true_deg) const noexcept {
        return magcal_correct_mag_aux(handle_, mx, my, mz, roll_deg, pitch_deg, aux, n_aux,
                                      &true_deg);
    }
    /// correct_mag_with_accuracy_aux() without exceptions.
    MagcalStatus try_correct_mag_with_accuracy_aux(double mx, double my, double mz,
                                                   double roll_deg, double pitch_deg,
                                                   const double *aux, std::size_t n_aux,
                                                   double &true_deg,
                                                   double &accuracy_deg) const noexcept {
        return magcal_correct_mag_with_accuracy_aux(handle_, mx, my, mz, roll_deg, pitch_deg,
                                                    aux, n_aux, &true_deg, &accuracy_deg);
    }
    /// correct_mag_batch_aux() without exceptions.
    MagcalStatus try_correct_mag_batch_aux(const double *mx, const double *my, const double *mz,
                                           const double *roll_deg, const double *pitch_deg,
                                           const double *aux, std::size_t n_aux,
                                           double *true_deg, std::size_t n) const noexcept {
        return magcal_correct_mag_batch_aux(handle_, mx, my, mz, roll_deg, pitch_deg, aux,
                                            n_aux, true_deg, n);
    }
    /// clear_samples() without exceptions.
    MagcalStatus try_clear_samples() noexcept { return magcal_clear_samples(handle_); }
    /// train() into `report` (INSUFFICIENT_DATA, TRAINING_FAILED).
    MagcalStatus try_train(MagcalReport &report) noexcept {
        report.struct_size = sizeof(MagcalReport);
        return magcal_train(handle_, &report);
    }
    /// last_training() into `status`, `message` (the handle's string, valid
    /// until the next non-const call) and `trainings`.
    MagcalStatus try_last_training(MagcalStatus &status, const char *&message,
                                   std::uint64_t &trainings) const noexcept {
        return magcal_last_training(handle_, &status, &message, &trainings);
    }
    /// report() into `report` (NOT_TRAINED).
    MagcalStatus try_report(MagcalReport &report) const noexcept {
        report.struct_size = sizeof(MagcalReport);
        return magcal_get_report(handle_, &report);
    }
    /// coverage() into `counts`.
    MagcalStatus try_coverage(std::array<std::uint32_t, MAGCAL_COVERAGE_BINS> &counts) const noexcept {
        return magcal_coverage(handle_, counts.data(), counts.size());
    }
    /// correct() into `true_deg` (INVALID_ARGUMENT, NOT_TRAINED).
    MagcalStatus try_correct(double compass_deg, double &true_deg) const noexcept {
        return magcal_correct(handle_, compass_deg, &true_deg);
    }
    /// Corrects `n` headings from `compass_deg` into `true_deg` (may be the
    /// same array); nothing is written unless every input is finite.
    MagcalStatus try_correct(const double *compass_deg, double *true_deg,
                             std::size_t n) const noexcept {
        return magcal_correct_batch(handle_, compass_deg, true_deg, n);
    }
    /// correct_mag() into `true_deg` (INVALID_ARGUMENT, NOT_TRAINED).
    MagcalStatus try_correct_mag(double mx, double my, double mz, double roll_deg,
                                 double pitch_deg, double &true_deg) const noexcept {
        return magcal_correct_mag(handle_, mx, my, mz, roll_deg, pitch_deg, &true_deg);
    }
    /// save() without exceptions (INVALID_ARGUMENT, NOT_TRAINED, IO).
    MagcalStatus try_save(const char *path) const noexcept { return magcal_save(handle_, path); }

    /// True unless empty (moved from, or not yet created).
    explicit operator bool() const noexcept { return handle_ != nullptr; }

    /// The C handle, for calls the wrapper does not cover (still owned here).
    MagcalCalibrator *handle() noexcept { return handle_; }
    /// The C handle, for read-only calls.
    const MagcalCalibrator *handle() const noexcept { return handle_; }

    /// Exchanges the handles of two calibrators.
    void swap(Calibrator &other) noexcept { std::swap(handle_, other.handle_); }
    /// Exchanges the handles of two calibrators (found by `swap` and
    /// `std::swap` through argument-dependent lookup).
    friend void swap(Calibrator &a, Calibrator &b) noexcept { a.swap(b); }

    /// Number of samples in the window (0 for an empty calibrator).
    std::size_t sample_count() const noexcept { return magcal_sample_count(handle_); }

#ifndef MAGCAL_NO_EXCEPTIONS
    // --- throwing members ----------------------------------------------------

    /// A calibrator with the default configuration.
    Calibrator() { detail::check(create(*this)); }

    /// A calibrator with `config` (start from default_config()).
    /// Throws Error (INVALID_ARGUMENT: a field out of range).
    explicit Calibrator(const MagcalConfig &config) { detail::check(create(config, *this)); }

    /// Loads a model saved by save(): a trained calibrator with no samples.
    /// Throws Error (INVALID_ARGUMENT, IO, FORMAT).
    static Calibrator load(const char *path) {
        Calibrator cal(nullptr);
        detail::check(try_load(path, cal));
        return cal;
    }
    /// As load(const char *).
    static Calibrator load(const std::string &path) { return load(path.c_str()); }
#ifdef MAGCAL_HPP_HAS_FILESYSTEM
    /// As load(const char *).
    static Calibrator load(const std::filesystem::path &path) {
        return load(detail::native_path(path));
    }
#endif

    /// Loads a model from `len` bytes written by to_buffer(). Throws Error (FORMAT).
    static Calibrator from_buffer(const char *data, std::size_t len) {
        Calibrator cal(nullptr);
        detail::check(try_from_buffer(data, len, cal));
        return cal;
    }
    /// As from_buffer(const char *, std::size_t).
    static Calibrator from_buffer(const std::vector<char> &bytes) {
        return from_buffer(bytes.data(), bytes.size());
    }
    /// As from_buffer(const char *, std::size_t).
    static Calibrator from_buffer(std::string_view bytes) {
        return from_buffer(bytes.data(), bytes.size());
    }

    /// Adds a (compass heading, reference heading) pair in degrees; any finite
    /// values, wrapped to [0, 360). Throws Error (INVALID_ARGUMENT: NaN or infinity).
    void add_sample(double compass_deg, double reference_deg) {
        detail::check(try_add_sample(compass_deg, reference_deg));
    }

    /// Adds a raw body-frame magnetometer reading with roll and pitch in
    /// degrees and the reference heading. Throws Error (INVALID_ARGUMENT).
    void add_mag_sample(double mx, double my, double mz, double roll_deg, double pitch_deg,
                        double reference_deg) {
        detail::check(try_add_mag_sample(mx, my, mz, roll_deg, pitch_deg, reference_deg));
    }

    /// add_mag_sample() with the accuracy the reference's source states for
    /// it (one standard deviation, degrees: u-blox headAcc, Android
    /// bearingAccuracy), which weighs the sample
    /// (magcal_add_mag_sample_with_accuracy). Throws Error (INVALID_ARGUMENT).
    void add_mag_sample(double mx, double my, double mz, double roll_deg, double pitch_deg,
                        double reference_deg, double reference_accuracy_deg) {
        detail::check(try_add_mag_sample(mx, my, mz, roll_deg, pitch_deg, reference_deg,
                                         reference_accuracy_deg));
    }

    /// Adds a raw body-frame magnetometer reading with roll and pitch in
    /// degrees and no reference heading (magcal_add_field_sample: the field
    /// model calibrates from the readings' shape where the referenced
    /// samples cannot). Throws Error (INVALID_ARGUMENT).
    void add_field_sample(double mx, double my, double mz, double roll_deg, double pitch_deg) {
        detail::check(try_add_field_sample(mx, my, mz, roll_deg, pitch_deg));
    }

    /// add_mag_sample() with the reading's auxiliary inputs (battery
    /// current, throttle, a relay's state): exactly MagcalConfig.aux_inputs
    /// of them (magcal_add_mag_sample_aux). Throws Error (INVALID_ARGUMENT).
    void add_mag_sample_aux(double mx, double my, double mz, double roll_deg, double pitch_deg,
                            double reference_deg, const std::vector<double> &aux) {
        detail::check(try_add_mag_sample_aux(mx, my, mz, roll_deg, pitch_deg, reference_deg,
                                             aux.data(), aux.size()));
    }

    /// add_field_sample() with the reading's auxiliary inputs
    /// (magcal_add_field_sample_aux). Throws Error (INVALID_ARGUMENT).
    void add_field_sample_aux(double mx, double my, double mz, double roll_deg, double pitch_deg,
                              const std::vector<double> &aux) {
        detail::check(
            try_add_field_sample_aux(mx, my, mz, roll_deg, pitch_deg, aux.data(), aux.size()));
    }

    /// Adds `n` readings with their reference headings in one call, all or
    /// nothing (magcal_add_mag_samples); with `aux` (row-major, `n` rows of
    /// `n_aux`) their auxiliary inputs (magcal_add_mag_samples_aux).
    /// Throws Error (INVALID_ARGUMENT naming the first bad sample's index).
    void add_mag_samples(const double *mx, const double *my, const double *mz,
                         const double *roll_deg, const double *pitch_deg,
                         const double *reference_deg, std::size_t n,
                         const double *aux = nullptr, std::size_t n_aux = 0) {
        detail::check(try_add_mag_samples(mx, my, mz, roll_deg, pitch_deg, reference_deg, aux,
                                          n_aux, n));
    }

    /// add_mag_samples() without reference headings
    /// (magcal_add_field_samples, magcal_add_field_samples_aux).
    void add_field_samples(const double *mx, const double *my, const double *mz,
                           const double *roll_deg, const double *pitch_deg, std::size_t n,
                           const double *aux = nullptr, std::size_t n_aux = 0) {
        detail::check(try_add_field_samples(mx, my, mz, roll_deg, pitch_deg, aux, n_aux, n));
    }

    /// correct_mag() of a reading with its auxiliary inputs, their fitted
    /// field taken off first (magcal_correct_mag_aux). Throws Error
    /// (INVALID_ARGUMENT for a count that is not MagcalConfig.aux_inputs).
    double correct_mag_aux(double mx, double my, double mz, double roll_deg, double pitch_deg,
                           const std::vector<double> &aux) const {
        double heading = 0.0;
        detail::check(try_correct_mag_aux(mx, my, mz, roll_deg, pitch_deg, aux.data(),
                                          aux.size(), heading));
        return heading;
    }

    /// correct_mag_aux() for `n` readings, `aux` row-major (`n` rows of
    /// `n_aux`), into `true_deg` (magcal_correct_mag_batch_aux). Throws Error.
    void correct_mag_aux(const double *mx, const double *my, const double *mz,
                         const double *roll_deg, const double *pitch_deg, const double *aux,
                         std::size_t n_aux, double *true_deg, std::size_t n) const {
        detail::check(try_correct_mag_batch_aux(mx, my, mz, roll_deg, pitch_deg, aux, n_aux,
                                                true_deg, n));
    }

    /// A corrected heading with its estimated accuracy, degrees
    /// (magcal_correct_mag_with_accuracy).
    struct Heading {
        /// The true heading, degrees in [0, 360).
        double degrees;
        /// Its estimated accuracy, degrees: a standard deviation of its error.
        double accuracy_deg;
    };

    /// correct_mag() with the heading's estimated accuracy, degrees: a
    /// standard deviation of its error (the calibration's own, and more
    /// for a reading whose field is off the fitted one). Throws Error.
    Heading correct_mag_with_accuracy(double mx, double my, double mz, double roll_deg,
                                      double pitch_deg) const {
        Heading h{0.0, 0.0};
        detail::check(try_correct_mag_with_accuracy(mx, my, mz, roll_deg, pitch_deg, h.degrees,
                                                    h.accuracy_deg));
        return h;
    }

    /// correct_mag_with_accuracy() of a reading with its auxiliary inputs
    /// (magcal_correct_mag_with_accuracy_aux). Throws Error.
    Heading correct_mag_with_accuracy_aux(double mx, double my, double mz, double roll_deg,
                                          double pitch_deg, const std::vector<double> &aux) const {
        Heading h{0.0, 0.0};
        detail::check(try_correct_mag_with_accuracy_aux(mx, my, mz, roll_deg, pitch_deg,
                                                        aux.data(), aux.size(), h.degrees,
                                                        h.accuracy_deg));
        return h;
    }

    /// Drops every sample; a trained model stays in use.
    void clear_samples() { detail::check(try_clear_samples()); }

    /// Trains on the window; the new model replaces the old one. On failure
    /// the old model stays in use. Other threads may correct, read and add
    /// meanwhile (see the conventions above). Throws Error
    /// (INSUFFICIENT_DATA, TRAINING_FAILED).
    MagcalReport train() {
        MagcalReport report = MAGCAL_REPORT_INIT;
        detail::check(try_train(report));
        return report;
    }

    /// The most recent training, called (train()) or scheduled
    /// (MagcalConfig.retrain_every, on the library's thread with
    /// retrain_in_background).
    struct LastTraining {
        /// MAGCAL_STATUS_OK when it succeeded or none has run; else why it
        /// refused (the previous model stays in use).
        MagcalStatus status;
        /// Its message, "" on success.
        std::string message;
        /// Trainings finished so far, successful or not.
        std::uint64_t trainings;
    };
    /// The outcome of the most recent training (magcal_last_training).
    LastTraining last_training() const {
        MagcalStatus status = MAGCAL_STATUS_OK;
        const char *message = nullptr;
        std::uint64_t trainings = 0;
        detail::check(try_last_training(status, message, trainings));
        return LastTraining{status, message, trainings};
    }

    /// The report of the model in use. Throws Error (NOT_TRAINED).
    MagcalReport report() const {
        MagcalReport report = MAGCAL_REPORT_INIT;
        detail::check(try_report(report));
        return report;
    }

    /// Samples per 10-degree bin of reference heading (bin 0 is [0, 10)).
    std::array<std::uint32_t, MAGCAL_COVERAGE_BINS> coverage() const {
        std::array<std::uint32_t, MAGCAL_COVERAGE_BINS> counts{};
        detail::check(try_coverage(counts));
        return counts;
    }

    /// For each sample in the window, oldest first: true where the last
    /// successful training rejected it as disturbed.
    std::vector<bool> rejected() const {
        std::size_t n = 0;
        detail::check(magcal_rejected(handle_, nullptr, 0, &n));
        std::vector<std::uint8_t> flags(n);
        detail::check(magcal_rejected(handle_, flags.data(), flags.size(), &n));
        return std::vector<bool>(flags.begin(), flags.end());
    }

    /// Corrects one compass heading into a true heading in [0, 360).
    /// Throws Error (INVALID_ARGUMENT, NOT_TRAINED).
    double correct(double compass_deg) const {
        double heading = 0.0;
        detail::check(try_correct(compass_deg, heading));
        return heading;
    }

    /// Corrects a raw magnetometer reading (body frame, x forward, y right,
    /// z down) with its roll and pitch in degrees, for any model; a field
    /// model (MAGCAL_MODEL_FIELD) needs this rather than correct().
    /// Throws Error (INVALID_ARGUMENT, NOT_TRAINED).
    double correct_mag(double mx, double my, double mz, double roll_deg, double pitch_deg) const {
        double heading = 0.0;
        detail::check(try_correct_mag(mx, my, mz, roll_deg, pitch_deg, heading));
        return heading;
    }

    /// Corrects many compass headings in one call (magcal_correct_batch).
    /// Throws Error (INVALID_ARGUMENT if any is not finite, NOT_TRAINED).
    std::vector<double> correct(const std::vector<double> &compass_deg) const {
        std::vector<double> out(compass_deg.size());
        detail::check(try_correct(compass_deg.data(), out.data(), compass_deg.size()));
        return out;
    }

    /// Corrects `n` headings from `compass_deg` into `true_deg` (may be the same
    /// array); nothing is written unless every input is finite.
    void correct(const double *compass_deg, double *true_deg, std::size_t n) const {
        detail::check(try_correct(compass_deg, true_deg, n));
    }

    /// Saves the trained model to `path` (any bytes on POSIX), atomically
    /// replacing a file (a read-only one too: see magcal_save).
    /// Throws Error (INVALID_ARGUMENT, NOT_TRAINED, IO).
    void save(const char *path) const { detail::check(try_save(path)); }
    /// As save(const char *).
    void save(const std::string &path) const { save(path.c_str()); }
#ifdef MAGCAL_HPP_HAS_FILESYSTEM
    /// As save(const char *).
    void save(const std::filesystem::path &path) const { save(detail::native_path(path)); }
#endif

    /// The trained model as bytes (JSON, no NUL) for from_buffer().
    /// Throws Error (NOT_TRAINED).
    std::vector<char> to_buffer() const {
        std::size_t need = 0;
        detail::check(magcal_save_to_buffer(handle_, nullptr, 0, &need));
        std::vector<char> bytes(need);
        std::size_t written = 0;
        detail::check(magcal_save_to_buffer(handle_, bytes.data(), bytes.size(), &written));
        bytes.resize(written);
        return bytes;
    }

    /// The trained model as one dependency-free C99 header (magcal_export_c;
    /// docs/microcontroller.md): names start with `prefix`, a C identifier.
    /// Throws Error (NOT_TRAINED, INVALID_ARGUMENT for the prefix).
    std::string export_c(const std::string &prefix) const {
        std::size_t need = 0;
        detail::check(magcal_export_c(handle_, prefix.c_str(), nullptr, 0, &need));
        std::string text(need, '\0');
        std::size_t written = 0;
        detail::check(magcal_export_c(handle_, prefix.c_str(), &text[0], text.size(), &written));
        text.resize(written);
        return text;
    }
#endif // MAGCAL_NO_EXCEPTIONS

private:
    /// After the C call (called first: argument order is unspecified), on
    /// success `out` takes `handle` (freeing the one it had); on failure it
    /// stays as it was (the C call wrote no handle).
    static MagcalStatus adopt(MagcalStatus status, MagcalCalibrator *handle,
                              Calibrator &out) noexcept {
        if (status == MAGCAL_STATUS_OK) {
            magcal_free(out.handle_);
            out.handle_ = handle;
        }
        return status;
    }

    MagcalCalibrator *handle_ = nullptr;
};

} // namespace magcal

#endif /* MAGCAL_HPP */
