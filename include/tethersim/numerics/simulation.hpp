#pragma once
/// @file simulation.hpp
/// One run of a case: a pure function of the case. It owns its integrator
/// and workspace, so runs on different threads share nothing but the case.
#include <array>
#include <atomic>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "tethersim/numerics/ida_integrator.hpp"
#include "tethersim/model.hpp"

namespace tethersim {

/// Largest number of output samples a run may store.
inline constexpr double kMaxOutputSamples = 2.0e7;
/// Largest number of stored output values (samples x per-sample values).
inline constexpr double kMaxOutputValues = 2.0e8;

/// Values one record holds (record_sample): 31, and for a lumped
/// tether 7 per bead (position, velocity, mass) and 2 per segment.
inline double stored_values_per_sample(bool lumped, int segments) {
  return 31.0 + (lumped ? 7.0 * (segments - 1) + 2.0 * segments : 0.0);
}

/// Values the output grid's samples hold at the initial segment count.
inline double expected_stored_values(double t_end, double output_dt, bool lumped, int segments) {
  return (t_end / output_dt + 1.0) * stored_values_per_sample(lumped, segments);
}

/// A rigid body's time series (TimeSeries::body), in the case's body frame.
struct BodySeries {
  std::vector<double> attitude;             ///< (nt,4) quaternion [w, x, y, z], body to inertial [-]
  std::vector<double> angular_velocity;     ///< (nt,3) body frame, relative to the frame of the simulation [rad/s]
  std::vector<double> attachment_angle;     ///< (nt) tether against the attachment's outward direction [rad]
  std::vector<double> attachment_position;  ///< (nt,3) where the tether is held [m]
  std::vector<double> attachment_velocity;  ///< (nt,3) [m/s]
  std::vector<double> body_axes;            ///< (nt,3,3) row k: body axis k in the inertial frame [-]
};

/// Stored time series (row-major; nt samples). Node and segment data are
/// ragged where beads are activated at the drum: sample i holds
/// segment_count[i] segments and segment_count[i] - 1 beads, appended in order.
struct TimeSeries {
  int beads = 0;                          ///< largest bead count nb (0 for N = 1)
  int segments = 1;                       ///< largest segment count ns
  std::vector<int> segment_count;         ///< (nt) live segments
  std::vector<double> time;               ///< [s]
  std::vector<double> platform_position;  ///< (nt,3) [m]
  std::vector<double> platform_velocity;  ///< (nt,3) [m/s]
  std::vector<double> platform_mass;      ///< (nt) [kg]
  std::vector<double> target_position;    ///< (nt,3) [m]
  std::vector<double> target_velocity;    ///< (nt,3) [m/s]
  std::vector<double> tension_drum;       ///< F_T leaving the mechanism [N]
  std::vector<double> tension_target;     ///< [N]
  std::vector<double> deployed_length;    ///< unstretched, off the drum [m]
  std::vector<double> drum_angle;         ///< phi [rad]
  std::vector<double> drum_rate;          ///< omega [rad/s]
  std::vector<double> motor_current;      ///< I_a [A]
  std::vector<double> motor_voltage;      ///< U [V]
  std::vector<double> tension_ref;        ///< F_Tref [N] (NaN without controller)
  std::vector<double> delta_v;            ///< Delta v [m/s]
  std::vector<double> measured_tension;   ///< what the controller sees of F_T [N]
  std::vector<double> measured_delta_v;   ///< what the controller sees of Delta v [m/s]
  std::vector<double> measured_paid_out;  ///< encoder reading of the paid-out length (eq. 19) [m]
  std::vector<double> node_position;      ///< ragged (sum nb_i, 3) [m]
  std::vector<double> node_velocity;      ///< ragged (sum nb_i, 3) [m/s]
  std::vector<double> node_mass;          ///< ragged (sum nb_i) [kg]
  std::vector<double> segment_rest_length;///< ragged (sum ns_i) [m]
  std::vector<double> segment_tension;    ///< ragged (sum ns_i) [N]
  std::vector<double> total_mass;         ///< bodies + tether [kg]
  std::vector<double> momentum;           ///< (nt,3) total linear momentum [kg m/s]
  /// A rigid body's series, body 0 the platform and 1 the target (empty for a point mass).
  std::array<BodySeries, 2> body;
  std::vector<double> angular_momentum;   ///< (nt,3) total, about the origin, with any rigid body [kg m^2/s]
  /// Ragged per-sample data padded with NaN to (nt, width, comps).
  std::vector<double> padded(const std::vector<double>& ragged, int width, int comps, int offset_per_sample) const;
  size_t samples() const { return time.size(); }
  /// Room for n samples of nb beads and ns segments without reallocation.
  void reserve(size_t n, int nb, int ns);
  /// Room for as many values in each series as `other` has room for.
  void reserve_like(const TimeSeries& other);
  /// Drops every sample; beads and segments (the largest counts) stay.
  void clear_samples();
};

/// What happened at an event; the names (event_kind_name) are the /events table's.
enum class EventKind : uint8_t {
  InitiallySlack,
  Slack,
  Taut,
  Rupture,
  Collision,
  TetherEnd,
  BeadReleased,
  BeadAbsorbed,
  VoltageLimit,
  VoltageLinear,
  ReelInLimit,
  TetherCoarsened,  ///< a paid-out lumped tether regridded to segments of twice the length
  AttachmentLimit,  ///< the tether reached target.attachment_angle_limit at the target (the run ends)
  DrumStuck,        ///< drum.coulomb_model = "stick_slip": the sliding drum stopped and its friction holds it
  DrumSliding       ///< ... the drum slides (from rest, or reversing through omega = 0)
};
const char* event_kind_name(EventKind k);

/// Why a run ended.
enum class EndReason : uint8_t { TEnd, Collision, ReelInLimit, AttachmentLimit };
const char* end_reason_name(EndReason r);

struct Event {
  double time;          ///< [s]
  EventKind kind;
  std::string detail;
};

/// The run summary (`run --json`, README "Command line").
struct RunMetrics {
  double peak_tension_N = 0.0;             ///< largest tension in any segment
  double t_peak_tension_s = 0.0;
  double peak_tension_drum_N = 0.0;        ///< largest F_T (segment 0, what the controller regulates)
  double peak_tension_target_N = 0.0;      ///< largest tension of the segment at the target
  /// Largest tension in any segment before the first slack (the whole run
  /// when the tether never goes slack): the capture's peak. After a slack
  /// the tension controller can reel in and the tether snap taut, and the
  /// whole run's peak then depends on the slack end game's path, which no
  /// tolerance converges (docs/results.md, "What a sample can report after its first
  /// slack"); this one does.
  double peak_tension_before_slack_N = 0.0;
  /// When |delta v| last entered 1 % of |delta v(0)| (kSettlingFraction); unset if outside at the end.
  std::optional<double> settling_time_s;
  std::optional<double> first_slack_s;
  std::optional<double> min_tension_after_first_peak_N;
  bool collision = false;
  std::optional<double> collision_time_s;
  bool rupture = false;
  std::optional<double> rupture_time_s;
  double initial_delta_v_mps = 0.0;        ///< delta v at t = 0
  double final_delta_v_mps = 0.0;
  double final_target_velocity_mps = 0.0;   ///< x component
  double deployed_length_final_m = 0.0;     ///< paid out since t = 0
  double max_motor_voltage_V = 0.0;         ///< max |U|
  double max_motor_current_A = 0.0;         ///< max |I_a|
  double t_final_s = 0.0;
  /// A rigid target: the largest |omega| and the largest angle of the tether
  /// at its attachment (Plant::attachment_angle); unset for a point mass.
  std::optional<double> max_target_angular_rate_radps;
  std::optional<double> max_attachment_angle_rad;
  std::optional<double> final_target_angular_rate_radps;  ///< |omega| at the end
  /// A rigid platform: the largest |omega| relative to the frame of the simulation [rad/s]; unset for a point mass.
  std::optional<double> max_platform_angular_rate_radps;
  /// A rigid platform: the largest angle of the tether from its exit point's outward direction [rad].
  std::optional<double> max_platform_attachment_angle_rad;
  /// Time with some segment slack: in all, and the longest single stretch [s].
  double slack_total_s = 0.0;
  double longest_slack_s = 0.0;
  /// tether.fracture_tension over the peak tension anywhere, at the drum and
  /// at the target; unset when that tension never rose above 0 [-].
  std::optional<double> safety_factor, safety_factor_drum, safety_factor_target;
  double min_separation_m = std::numeric_limits<double>::infinity();  ///< least distance between the bodies' centres
  /// The capture window [0, capture_window_s]: metrics.capture_window, or by
  /// default the tether's wave round trip 2 L/c (c = sqrt(E/rho), L the
  /// deployed length at t = 0) plus the settling time; the whole run when it
  /// does not settle [s].
  double capture_window_s = 0.0;
  /// Least tension at the target end (what holds the capture) inside the window [N].
  double min_tension_capture_window_N = std::numeric_limits<double>::infinity();
};

/// The least tension at the target end over [0, t] or over [t, t_end], for
/// any t, from every observation of a run: where the running minimum fell,
/// and a stack of minima to the end (each entry the least tension from its
/// time on, increasing in time and value). Both hold only what can still be
/// asked for: a few entries in a run that settles, at most one per observation.
class TensionFloor {
 public:
  void observe(double t, double tension);
  /// Least tension observed at times <= t; +inf before the first observation [N].
  double until(double t) const;
  /// Least tension observed at times >= t; +inf after the last [N].
  double from(double t) const;

 private:
  std::vector<std::pair<double, double>> falls_;   ///< (t, running minimum) where it fell
  std::vector<std::pair<double, double>> to_end_;  ///< (t, least tension from t on)
};

/// Band of |delta v| / |delta v(0)| that counts as settled.
inline constexpr double kSettlingFraction = 0.01;

struct RunResult {
  TimeSeries series;
  int segments_final = 1;   ///< live segments at the end
  std::vector<Event> events;
  RunMetrics metrics;
  TensionFloor tension_floor;  ///< the target end's least tension over any start or end of a stretch
  SolverCounters counters;
  EndReason end_reason = EndReason::TEnd;
  int segments = 1;
  double wall_time_s = 0.0;
};

/// Takes the stored time series in blocks as a run produces them
/// (RunOptions::series_sink), so a long run's series never sit whole in memory.
class SeriesSink {
 public:
  virtual ~SeriesSink() = default;
  /// The samples since the last block, in order (beads and segments hold the
  /// largest counts so far). The sink may take them by exchanging the
  /// block's storage for storage of its own; the run then clears the block
  /// either way, keeping its beads and segments. Throws to stop the run.
  virtual void append(TimeSeries& block) = 0;
};

/// Stored values after which a block goes to the series sink, by default:
/// 4 MiB of doubles. The block and its padded copies are what a streamed
/// run holds beyond the file's compressed image (N = 6400 release written
/// from the run's thread: 110 MB at 4 MiB, 114 MB at 8 MiB, for a 32 MB file
/// and 62 MB of solver). RunFileWriter::block_values sizes its own blocks.
inline constexpr double kSinkBlockValues = 1 << 19;

struct RunOptions {
  /// Called after each internal step with (t, t_end); may be empty.
  std::function<void(double, double)> progress;
  /// When set and true, the run stops with a RunError.
  const std::atomic<bool>* cancel = nullptr;
  bool store_series = true;
  /// Most values the stored time series may hold; checked as each sample is
  /// stored (pay-out can multiply the segments a run started with).
  double max_output_values = kMaxOutputValues;
  /// When set (with store_series), the series go here in blocks of about
  /// kSinkBlockValues values and the result's series holds only the samples
  /// after the last block.
  SeriesSink* series_sink = nullptr;
  /// Stored values per block handed to series_sink.
  double series_block_values = kSinkBlockValues;
};

/// Runs the case to t_end or to a terminating event. Throws RunError when
/// the solver fails, the step budget, the wall-time limit or the output
/// limit is exceeded; the message says where the run stood.
RunResult simulate(const Case& c, const RunOptions& opt = {});

/// How a run ended, for loops that must not throw (campaigns).
enum class RunStatus : int { Ok = 0, InvalidInput = 1, SolverFailure = 2, BudgetExceeded = 3, Interrupted = 4 };
const char* run_status_name(RunStatus s);

struct RunAttempt {
  RunStatus status = RunStatus::Ok;
  std::string message;  ///< empty when ok; else what failed and where the run stood
  RunResult result;     ///< valid when ok
};

/// simulate() without exceptions: every failure becomes a status and a message.
RunAttempt try_simulate(const Case& c, const RunOptions& opt = {}) noexcept;

/// Everything simulate() does before its first step: the plant, the initial
/// state, ruptures at t = 0 and IDA's consistent initial conditions. Throws
/// RunError (with where it stood) when the case cannot start.
void check_start(const Case& c);

}  // namespace tethersim
