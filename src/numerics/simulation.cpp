#include "tethersim/numerics/simulation.hpp"

#include "tethersim/numerics/hold_response.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>
#include <type_traits>

#include "tethersim/control/law.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/model/plant.hpp"
#include "tethersim/model/topology.hpp"
#include "run_metrics.hpp"
#include "time_series.hpp"
#include "tethersim/control/sensors.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

/// The plant with its discrete state, as IDA sees it: IDA's state is
/// y_r = y - u(t), with u the held voltage's response (hold_response.hpp).
class PlantDae final : public DaeSystem {
 public:
  PlantDae(const Plant& p, DiscreteState& ds, const HoldResponse& u)
      : p_(p), ds_(ds), u_(u), y_(static_cast<size_t>(p.size())), yp_(y_.size()) {}
  int size() const override { return p_.size(); }
  const std::vector<int64_t>& jacobian_col_ptr() const override { return p_.pattern().col_ptr(); }
  const std::vector<int64_t>& jacobian_row_index() const override { return p_.pattern().row_index(); }
  int residual(double t, const double* y, const double* yp, double* F) override {
    if (!u_.active()) return p_.residual(t, y, yp, ds_, F);
    shift(t, y, yp);
    return p_.residual(t, y_.data(), yp_.data(), ds_, F);
  }
  int jacobian(double t, double cj, const double* y, const double* yp, double* v) override {
    if (!u_.active()) return p_.jacobian(t, cj, y, yp, ds_, v);
    shift(t, y, yp);
    return p_.jacobian(t, cj, y_.data(), yp_.data(), ds_, v);
  }
  int num_roots() const override { return p_.num_roots(); }
  int roots(double t, const double* y, const double* yp, double* g) override {
    if (!u_.active()) {
      p_.roots(t, y, ds_, g);
      return 0;
    }
    shift(t, y, yp);
    p_.roots(t, y_.data(), ds_, g);
    return 0;
  }

 private:
  void shift(double t, const double* y, const double* yp) {
    std::copy(y, y + y_.size(), y_.begin());
    std::copy(yp, yp + yp_.size(), yp_.begin());
    u_.add(t, y_.data(), yp_.data());
  }
  const Plant& p_;
  DiscreteState& ds_;
  const HoldResponse& u_;
  std::vector<double> y_, yp_;  ///< y_r + u, y_r' + u'
};

/// A fraction of output_dt within which an output time counts as reached.
constexpr double kOutputTimeSlack = 1e-9;
/// Mode switches of other segments due within this time of a switch are
/// taken with it. A slack wave can reach hundreds of segments within 1e-8 s
/// (all of them at zero force together), and each restart of IDA costs O(N).
/// 0.1 us is far below the model's fastest physical time scales (the
/// armature's L/r = 130 us, a segment's transit l/c = 57 us at N = 400 on
/// 150 m): switching that much early moves a force by |dT/dt| 1e-7 s, about
/// 0.1 mN in the paper's cases.
constexpr double kEventBatchWindow = 1e-7;
/// Control steps after which the held voltage's response u is re-based
/// (y_r = y, a new linearisation, an IDA restart). u is exact for the
/// linearisation of its epoch; as the state drifts from it, the part of u's
/// response the plant does not share comes back into y_r at every voltage
/// jump, while each re-basing costs a restart (about 25 steps at rtol 1e-8)
/// and its low-order steps add to the global error. Measured on the Fig. 4
/// case at 200 Hz (steps; final delta v against rtol 1e-10, relative):
/// 20 holds 62.8 k, 5.9e-5; 50: 54.2 k, 6.5e-5; 100: 54.5 k, 2.6e-5;
/// 200: 62.2 k, 9.5e-6; 400: 77.9 k; never re-based: 388 k. 100 holds is
/// 0.5 s there.
constexpr int kHoldsPerEpoch = 100;
/// Events beyond this count mean a chattering mode switch: the run fails.
constexpr size_t kMaxEvents = 100000;

/// The case's model as a run integrates it: a stick-slip drum comes to rest
/// within the rate IDA resolves (DrumParams::rest_rate), and a segment's mode
/// switches outside the stretch it resolves (TetherParams::mode_resolution).
Model run_model(const Case& c) {
  Model m = c.model;
  m.drum.rest_rate = std::isnan(c.solver.atol_drum) ? c.solver.atol : c.solver.atol_drum;
  m.tether.mode_resolution = c.solver.atol;
  return m;
}

std::string fmt(double x) { return number_text(x, 9); }

/// One topology of the tether: its plant, discrete state and integrator.
/// Replaced whole when a bead is released or absorbed at the drum.
struct Stage {
  std::unique_ptr<Plant> plant;
  DiscreteState ds;
  HoldResponse hold;  ///< u(t) of the current epoch (sampled control)
  std::unique_ptr<PlantDae> dae;
  std::unique_ptr<IdaIntegrator> ida;
};

/// Sampled-data control with zero-order hold: the sensors and the law's
/// sampled form run at t_k = k / sample_rate; the held voltage enters the DAE
/// as an input.
class SampledController {
 public:
  explicit SampledController(const Model& m)
      : period_(1.0 / m.controller.sample_rate_hz),
        law_(control_law(m.controller.type).sampled(m, period_)),
        vision_(m.sensors, period_),
        L0_(m.tether.deployed_length) {}

  double period() const { return period_; }
  double next_time() const { return static_cast<double>(k_) * period_; }

  /// Samples the sensors at y, updates the law and the hold.
  void sample(const Plant& p, const double* y, DiscreteState& ds) {
    const Model& m = p.model();
    const uint64_t seed = static_cast<uint64_t>(m.sensors.seed);
    const double nT = m.sensors.tension_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::Tension) : 0.0;
    const double nV = m.sensors.delta_v_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::DeltaV) : 0.0;
    ds.held_tension = measured_tension(m.sensors, p.tension(y, ds, 0), nT);
    ds.held_delta_v = vision_.sample(p.delta_v(y), nV);
    ControlSignals s;
    s.tension = ds.held_tension;
    s.delta_v = ds.held_delta_v;
    s.deployed_length = L0_ + measured_length(m.sensors, p.deployed_length(y) - L0_);
    // The pay-out rate from the encoder's last two readings (0 at the first sample).
    s.payout_rate = k_ > 0 ? (s.deployed_length - last_length_) / period_ : 0.0;
    last_length_ = s.deployed_length;
    const ControlOutput out = law_->update(s);
    ds.held_reference = out.reference;
    ds.held_voltage = out.voltage;
    ++k_;
  }

 private:
  double period_;
  std::unique_ptr<SampledLaw> law_;
  VisionSensor vision_;
  double L0_;  ///< deployed length at t = 0 [m]
  double last_length_ = 0.0;  ///< the encoder's deployed length at the last sample [m]
  uint64_t k_ = 0;
};

/// One run, in named steps: start (t = 0), the integration loop with its root
/// handling, topology changes, sampled control, recording and budgets.
class Run {
 public:
  Run(const Case& c, const RunOptions& opt)
      : c_(c), opt_(opt), so_(c.solver), model_(run_model(c)), wall0_(std::chrono::steady_clock::now()) {}

  /// Builds the plant and its initial state at t = 0, breaks what is already
  /// overloaded, and starts IDA with consistent derivatives (IDACalcIC).
  void start();
  /// Integrates to t_end or to a terminating event.
  void integrate();
  RunResult finish();

  /// Where the run stands, for failure messages.
  std::string where() const;

 private:
  struct Roots {
    bool changed = false;   ///< a mode switched: restart from consistent y'
    int topology = 0;       ///< k > 0 release k beads, -1 absorb one
  };
  Roots handle_roots(double t);
  /// One root IDA reported at t, on the state y handle_roots took.
  void on_root(double t, const RootInfo& info, double* y, Roots& r);
  void on_collision(double t, const double* y);
  /// The continuous controller's voltage reached (side = +1, -1) or left the
  /// limit; whether the mode changed.
  bool on_voltage_limit(double t, int side);
  /// All tether paid out: the drum is locked for good. Whether it changed the mode.
  bool on_tether_end(double t, double* y);
  /// drum.coulomb_model = "stick_slip": the drum sticks, slides or reverses.
  void on_drum_friction(double t, double* y);
  void change_topology(double t, int delta);
  /// Coarsens the stage a release has just built (plant, discrete state and
  /// its state z) to every other bead, segments of twice the length.
  void coarsen(double t, Stage& next, std::vector<double>& z);
  void restart_after_switch(double t);
  /// Breaks every taut segment at or above the fracture tension. A root only
  /// sees a crossing: a segment can start, re-tension or be jolted (drum
  /// stopped at the tether end) above it. Returns whether one broke.
  bool break_overloaded(double t, const double* y, DiscreteState& ds, const Plant& p);
  void toggle_segment(double t, int s, const std::string& note);
  void event(double t, EventKind kind, std::string detail);
  void record_outputs(double t);
  void sample(double t, const double* y);
  /// A control step of sampled control: the sensors, the PID and a new held voltage.
  void new_hold(double t);
  void observe(double t, const double* y) { metrics_.observe(*st_.plant, t, y, st_.ds); }
  void check_budgets(double t);
  void start_stage(Stage& s, double t, const std::vector<double>& y, const std::vector<double>& yp,
                   bool yp_consistent);
  double stop_time() const { return sampler_ ? std::min(sampler_->next_time(), so_.t_end) : so_.t_end; }
  double out_time(long k) const {
    return k > n_out_ || (k == n_out_ && final_on_grid_) ? so_.t_end : static_cast<double>(k) * so_.output_dt;
  }
  SolverCounters counters() const;
  /// The DAE's state y = y_r + u(t) at IDA's current time, in ys_; with
  /// `rates`, also y' in yps_ (otherwise yps_ only has the state's size).
  double* state(bool rates = false);
  /// Whether the held voltage's response is to be taken out of IDA's state
  /// for plant p (by default the current stage's).
  bool hold_wanted(const Plant& p) const { return p.sampled_control() && so_.hold_response; }
  bool hold_wanted() const { return hold_wanted(*st_.plant); }

  const Case& c_;
  const RunOptions& opt_;
  const SolverOptions& so_;
  const Model model_;  ///< the case's model, with what the run derives from the solver's options
  std::chrono::steady_clock::time_point wall0_;
  RunResult result_;
  SolverCounters finished_;  ///< counters of integrators already replaced
  Stage st_;
  std::optional<SampledController> sampler_;
  MetricsTracker metrics_;
  double L_dep0_ = 0.0;
  double ic_horizon_ = 0.0;
  double t_ = 0.0;
  long n_out_ = 0, next_out_ = 1, last_out_ = 0;
  bool final_on_grid_ = false;
  bool stop_ = false;
  double stored_values_ = 0.0;
  double block_values_ = 0.0;  ///< values stored since the last block went to the series sink
  std::vector<double> buf_;
  std::vector<double> ys_, yps_;  ///< state(): y and y' of the DAE
  std::vector<double> yr_, ypr_;  ///< IDA's y_r, y_r' at a restart
  int holds_in_epoch_ = 0;        ///< control steps since the held voltage's response was re-based
};

double* Run::state(bool rates) {
  const IdaIntegrator& ida = *st_.ida;
  const size_t n = static_cast<size_t>(st_.plant->size());
  ys_.assign(ida.y(), ida.y() + n);
  if (rates)
    yps_.assign(ida.yp(), ida.yp() + n);
  else
    yps_.resize(n);
  st_.hold.add(ida.t(), ys_.data(), rates ? yps_.data() : nullptr);
  return ys_.data();
}

std::string Run::where() const {
  if (!st_.ida) return " at t = " + fmt(t_) + " s (before the first step)";
  const SolverCounters k = counters();
  return " at t = " + fmt(t_) + " s (last step " + fmt(k.last_step) + " s, " + std::to_string(k.steps) +
         " steps, " + std::to_string(k.residual_evals) + " residual evaluations, " +
         std::to_string(k.error_test_fails) + " error-test failures, " + std::to_string(k.nonlinear_conv_fails) +
         " nonlinear convergence failures)";
}

SolverCounters Run::counters() const {
  SolverCounters k = st_.ida->counters();
  const double h = k.last_step, tc = k.current_time;
  k += finished_;
  k.last_step = h;
  k.current_time = tc;
  return k;
}

void Run::event(double t, EventKind kind, std::string detail) {
  result_.events.push_back({t, kind, std::move(detail)});
  if (result_.events.size() > kMaxEvents)
    throw RunError("more than " + std::to_string(kMaxEvents) + " events: a mode switch is chattering");
}

void Run::toggle_segment(double t, int s, const std::string& note) {
  SegmentMode& mode = st_.ds.segment[static_cast<size_t>(s)];
  if (mode == SegmentMode::Taut) {
    mode = SegmentMode::Slack;
    if (!metrics_.m.first_slack_s) metrics_.m.first_slack_s = t;
    event(t, EventKind::Slack, "segment " + std::to_string(s) + note);
  } else {
    mode = SegmentMode::Taut;
    event(t, EventKind::Taut, "segment " + std::to_string(s) + note);
  }
}

bool Run::break_overloaded(double t, const double* y, DiscreteState& ds, const Plant& p) {
  const double Tf = model_.tether.fracture_tension;
  bool broke = false;
  for (int s = 0; s < p.layout().segments(); ++s) {
    if (ds.segment[static_cast<size_t>(s)] != SegmentMode::Taut) continue;
    const double T = p.kelvin_force(y, s);
    if (!(T >= Tf)) continue;
    // The segment carried T at this instant: that is the peak it reached.
    metrics_.observe_peaks(t, T, s == 0 ? T : 0.0, s == p.layout().segments() - 1 ? T : 0.0);
    ds.segment[static_cast<size_t>(s)] = SegmentMode::Broken;
    metrics_.m.rupture = true;
    if (!metrics_.m.rupture_time_s) metrics_.m.rupture_time_s = t;
    event(t, EventKind::Rupture, "segment " + std::to_string(s) + " at " + fmt(T) + " N (fracture tension " + fmt(Tf) +
                            " N reached " + (t == 0.0 ? "at the start" : "as the mode began") + ")");
    broke = true;
  }
  return broke;
}

void Run::start_stage(Stage& s, double t, const std::vector<double>& y, const std::vector<double>& yp,
                      bool yp_consistent) {
  // Sampled control: the held voltage's response is taken out of IDA's state.
  if (hold_wanted(*s.plant))
    s.hold.start(*s.plant, t, y.data(), yp.data(), s.ds, so_.hold_beads);
  else
    s.hold.clear();
  holds_in_epoch_ = 0;
  s.dae = std::make_unique<PlantDae>(*s.plant, s.ds, s.hold);
  // Per-component absolute tolerances when the case sets them: the drum and
  // the armature are not in the units of the bodies' metres.
  std::vector<double> abs_tol;
  if (!std::isnan(so_.atol_current) || !std::isnan(so_.atol_drum)) {
    const StateLayout& L = s.plant->layout();
    abs_tol.assign(static_cast<size_t>(L.size()), so_.atol);
    if (!std::isnan(so_.atol_drum)) abs_tol[static_cast<size_t>(L.drum_rate())] = so_.atol_drum;
    if (!std::isnan(so_.atol_current)) abs_tol[static_cast<size_t>(L.current())] = so_.atol_current;
  }
  s.ida = std::make_unique<IdaIntegrator>(*s.dae, so_, t, y, yp, s.plant->layout().differential_id(), abs_tol);
  // At t = 0 IDACalcIC makes y' consistent; after an event the plant gives it
  // directly (Plant::consistent_derivatives): the same y' without a Newton
  // iteration and its Jacobian.
  if (!yp_consistent) s.ida->calc_ic(t + ic_horizon_);
  s.ida->set_stop_time(stop_time());
}

void Run::sample(double t, const double* y) {
  if (!opt_.store_series) return;
  const StateLayout& L = st_.plant->layout();
  const double values = stored_values_per_sample(st_.plant->massive(), L.segments());
  if (stored_values_ + values > opt_.max_output_values)
    throw RunError("the stored time series would exceed " + fmt(opt_.max_output_values) + " values (" +
                   std::to_string(result_.series.samples()) + " samples of up to " + fmt(values) +
                   " values, the tether now has " + std::to_string(L.segments()) +
                   " segments): raise simulation.output_dt or run without -o");
  stored_values_ += values;
  record_sample(*st_.plant, t, y, st_.ds, L_dep0_, result_.series);
  block_values_ += values;
  if (opt_.series_sink && block_values_ >= opt_.series_block_values) {
    opt_.series_sink->append(result_.series);
    result_.series.clear_samples();
    block_values_ = 0.0;
  }
}

void Run::start() {
  st_.plant = std::make_unique<Plant>(model_);
  std::vector<double> y0, yp0;
  st_.plant->initial_state(y0, yp0, st_.ds);
  result_.segments = st_.plant->layout().segments();
  L_dep0_ = st_.plant->deployed_length(y0.data());
  for (int s = 0; s < st_.plant->layout().segments(); ++s)
    if (st_.ds.segment[static_cast<size_t>(s)] == SegmentMode::Slack)
      result_.events.push_back({0.0, EventKind::InitiallySlack, "segment " + std::to_string(s)});
  metrics_.observe(*st_.plant, 0.0, y0.data(), st_.ds);
  break_overloaded(0.0, y0.data(), st_.ds, *st_.plant);

  if (st_.plant->sampled_control()) {
    sampler_.emplace(model_);
    sampler_->sample(*st_.plant, y0.data(), st_.ds);
  }
  // The plant's exact y' is IDACalcIC's starting guess: its Newton iteration
  // then starts converged, which also keeps it from failing on very stiff
  // tethers (N = 20000 on 150 m) where it does not converge from y' = 0.
  st_.plant->consistent_derivatives(0.0, y0.data(), st_.ds, yp0.data());
  ic_horizon_ = std::min({so_.output_dt, so_.t_end, sampler_ ? sampler_->period() : so_.t_end});
  start_stage(st_, 0.0, y0, yp0, false);

  n_out_ = static_cast<long>(std::floor(so_.t_end / so_.output_dt * (1.0 + 1e-12)));
  final_on_grid_ = std::abs(static_cast<double>(n_out_) * so_.output_dt - so_.t_end) <= kOutputTimeSlack * so_.output_dt;
  last_out_ = final_on_grid_ ? n_out_ : n_out_ + 1;
  result_.end_reason = EndReason::TEnd;
  if (opt_.store_series) {
    // The output grid's samples (events add a few), at most one block's
    // worth: a short run's series then grow without copies, each page
    // touched once, and a long one's reservation stays a block (without a
    // sink they go on growing by doubling, as before).
    const StateLayout& L = st_.plant->layout();
    const double per_sample = stored_values_per_sample(st_.plant->massive(), L.segments());
    const double grid = static_cast<double>(last_out_ + 1);
    // A block is flushed by the sample that reaches its size: ceil + 1.
    const double n = std::min(grid + grid / 16 + 16, std::ceil(opt_.series_block_values / per_sample) + 1);
    result_.series.reserve(static_cast<size_t>(std::max(n, 1.0)), L.beads(), L.segments());
  }
  sample(0.0, state());
  observe(0.0, ys_.data());
}

void Run::record_outputs(double t) {
  IdaIntegrator& ida = *st_.ida;
  buf_.resize(static_cast<size_t>(st_.plant->size()));
  while (next_out_ <= last_out_ && out_time(next_out_) <= t + kOutputTimeSlack * so_.output_dt) {
    const double to = std::min(out_time(next_out_), t);
    ida.dky(to, 0, buf_.data());
    st_.hold.add(to, buf_.data(), nullptr);
    sample(to, buf_.data());
    observe(to, buf_.data());
    ++next_out_;
  }
}

Run::Roots Run::handle_roots(double t) {
  const Plant& plant = *st_.plant;
  const std::vector<int> found = st_.ida->roots_found();
  Roots r;
  double* y = state();  // restart_after_switch and change_topology go on from it
  for (int i = 0; i < static_cast<int>(found.size()); ++i) {
    // Every root function is set up so that its event is a falling crossing
    // (IDASetRootDirection -1): any reported root is an event.
    if (found[static_cast<size_t>(i)] != 0) on_root(t, plant.root_info(i), y, r);
  }
  return r;
}

void Run::on_root(double t, const RootInfo& info, double* y, Roots& r) {
  const Plant& plant = *st_.plant;
  DiscreteState& ds = st_.ds;
  const int s = info.segment;
  SegmentMode* mode = s >= 0 ? &ds.segment[static_cast<size_t>(s)] : nullptr;
  switch (info.kind) {
    case RootKind::SegmentMode:
      if (*mode != SegmentMode::Broken) {
        toggle_segment(t, s, "");
        r.changed = true;
      }
      break;
    case RootKind::SegmentRupture:
      if (*mode == SegmentMode::Taut) r.changed |= break_overloaded(t, y, ds, plant);
      break;
    case RootKind::Collision:
      on_collision(t, y);
      break;
    case RootKind::ClosestApproach:
      // No event of its own. A step of free flight can pass the whole
      // interval where |d| < c with |d| - c positive at both ends; this
      // root changes sign there, and IDA's root search, narrowing onto it,
      // finds |d| - c negative inside and reports the collision instead.
      break;
    case RootKind::TetherEnd:
      r.changed |= on_tether_end(t, y);
      break;
    case RootKind::ReelInLimit:
      event(t, EventKind::ReelInLimit, "first segment reeled in to its minimum length");
      result_.end_reason = EndReason::ReelInLimit;
      stop_ = true;
      break;
    case RootKind::SegmentSplit:
      r.topology = ds.release_beads;
      break;
    case RootKind::SegmentMerge:
      r.topology = -1;
      break;
    case RootKind::VoltageHigh:
    case RootKind::VoltageLow:
      r.changed |= on_voltage_limit(t, info.kind == RootKind::VoltageHigh ? 1 : -1);
      break;
    case RootKind::AttachmentAngle:
      event(t, EventKind::AttachmentLimit,
            "tether at " + fmt(plant.attachment_angle(y, 1)) + " rad from the target's attachment direction (limit " +
                fmt(plant.model().target.attachment_angle_limit) + " rad)");
      result_.end_reason = EndReason::AttachmentLimit;
      stop_ = true;
      break;
    case RootKind::DrumFriction:
      on_drum_friction(t, y);
      r.changed = true;
      break;
    case RootKind::Count:  // not a kind
      break;
  }
}

bool Run::on_tether_end(double t, double* y) {
  DiscreteState& ds = st_.ds;
  if (ds.drum_locked) return false;
  const int om = st_.plant->layout().drum_rate();
  event(t, EventKind::TetherEnd, "all tether off the drum; end fixed, drum stopped from " + fmt(y[om]) + " rad/s");
  ds.drum_locked = true;
  y[om] = 0.0;
  return true;
}

void Run::on_drum_friction(double t, double* y) {
  // Stuck: the drive's torque has reached the friction's, and the drum
  // slides towards it. Sliding: the drum has come to rest (omega past 0 by
  // the rate the solver resolves, DrumParams::rest_rate; set to 0) and
  // sticks, reverses, or slides on when its drive still exceeds the friction.
  const Plant& plant = *st_.plant;
  DiscreteState& ds = st_.ds;
  const int om = plant.layout().drum_rate();
  const bool was_stuck = ds.drum_stuck;
  const int was_slip = ds.drum_slip;
  y[om] = 0.0;
  const double tau = plant.stop_drum(y, ds);
  if (ds.drum_stuck) {
    event(t, EventKind::DrumStuck, "drive torque " + fmt(tau) + " N m within the friction's " +
                                       fmt(plant.drum_friction_torque()) + " N m");
  } else if (was_stuck || ds.drum_slip != was_slip) {
    event(t, EventKind::DrumSliding, std::string(ds.drum_slip > 0 ? "omega > 0" : "omega < 0") + ", drive torque " +
                                         fmt(tau) + " N m");
  }
}

void Run::on_collision(double t, const double* y) {
  // Point bodies (contact_distance 0): the root is the crossing of the
  // plane normal to the initial line of sight; a pass at a distance is no collision.
  const Plant& plant = *st_.plant;
  if (!plant.in_contact(y)) return;
  metrics_.m.collision = true;
  metrics_.m.collision_time_s = t;
  event(t, EventKind::Collision, "relative speed " + fmt(std::abs(plant.delta_v(y))) + " m/s, distance " +
                                     fmt(plant.distance(y)) + " m");
  result_.end_reason = EndReason::Collision;
  stop_ = true;
}

bool Run::on_voltage_limit(double t, int side) {
  DiscreteState& ds = st_.ds;
  if (ds.voltage_mode == 0) {
    ds.voltage_mode = side;
    event(t, EventKind::VoltageLimit, side > 0 ? "U = +U_max" : "U = -U_max");
    return true;
  }
  if (ds.voltage_mode == side) {
    ds.voltage_mode = 0;
    event(t, EventKind::VoltageLinear, "U back inside the limit");
    return true;
  }
  return false;
}

void Run::change_topology(double t, int delta) {
  // Release beads or absorb one at the drum: a new plant, state and
  // integrator (the sparsity pattern changes, so KLU is analysed anew).
  const Plant& plant = *st_.plant;
  const DiscreteState& ds = st_.ds;
  Stage next;
  next.plant = std::make_unique<Plant>(model_, plant.layout().segments() + delta, plant.nominal_segment_length());
  std::vector<double> z = retopologise(plant, *next.plant, ys_.data(), ds.segment[0] == SegmentMode::Taut);
  next.ds = ds;
  if (delta > 0) {
    next.ds.segment.insert(next.ds.segment.begin() + 1, static_cast<size_t>(delta), ds.segment[0]);
  } else {
    next.ds.segment.erase(next.ds.segment.begin() + 1);
    if (next.ds.segment[0] != SegmentMode::Broken) next.ds.segment[0] = next.plant->mode_from_state(z.data(), 0);
  }
  if (delta > 0 && next.plant->layout().segments() >= kCoarsenFactor * model_.tether.segments) {
    coarsen(t, next, z);
  }
  // The next release, at the pay-out rate of this instant.
  next.ds.release_beads = next.plant->release_beads_for(z.data());
  const std::string segments = std::to_string(next.plant->layout().segments()) + " segments";
  event(t, delta > 0 ? EventKind::BeadReleased : EventKind::BeadAbsorbed,
        delta > 1 ? segments + " (" + std::to_string(delta) + " beads)" : segments);
  break_overloaded(t, z.data(), next.ds, *next.plant);
  finished_ += st_.ida->counters();
  finished_.reinits += 1;  // the integrator replaced at a topology change
  std::vector<double> zp(z.size(), 0.0);
  next.plant->consistent_derivatives(t, z.data(), next.ds, zp.data());
  st_.plant.reset();  // the DAE wrapper and integrator reference it: replace all three
  st_ = std::move(next);
  start_stage(st_, t, z, zp, true);
  observe(t, state());
}

void Run::coarsen(double t, Stage& next, std::vector<double>& z) {
  const Plant& fine = *next.plant;
  const std::vector<int> kept = coarsened_nodes(fine, z.data());
  auto coarse = std::make_unique<Plant>(model_, static_cast<int>(kept.size()) - 1,
                                        kCoarsenFactor * fine.nominal_segment_length());
  std::vector<double> zc = remove_beads(fine, *coarse, z.data(), kept);
  std::vector<SegmentMode> modes(kept.size() - 1);
  for (size_t i = 0; i + 1 < kept.size(); ++i) {
    bool broken = false;
    for (int s = kept[i]; s < kept[i + 1]; ++s) broken |= next.ds.segment[static_cast<size_t>(s)] == SegmentMode::Broken;
    modes[i] = broken ? SegmentMode::Broken : coarse->mode_from_state(zc.data(), static_cast<int>(i));
  }
  event(t, EventKind::TetherCoarsened,
        std::to_string(fine.layout().segments()) + " segments of " + fmt(fine.nominal_segment_length()) + " m to " +
            std::to_string(coarse->layout().segments()) + " of " + fmt(coarse->nominal_segment_length()) + " m");
  next.ds.segment = std::move(modes);
  next.plant = std::move(coarse);
  z = std::move(zc);
}

void Run::restart_after_switch(double t) {
  // Every switch restarts IDA from consistent derivatives: even where the
  // residual stays continuous (slack at zero force), the BDF history would
  // carry the old mode's curvature past the switch.
  // From the state handle_roots left in ys_; y' is computed here, into yps_.
  IdaIntegrator& ida = *st_.ida;
  const Plant& plant = *st_.plant;
  DiscreteState& ds = st_.ds;
  double* y = ys_.data();
  double* yp = yps_.data();
  break_overloaded(t, y, ds, plant);
  plant.consistent_derivatives(t, y, ds, yp);
  // Segments whose own switch is due within the batch window switch now.
  bool batched = false;
  for (int s = 0; s < plant.layout().segments(); ++s) {
    const auto [g, gdot] = plant.segment_switch_function(y, yp, ds, s);
    if (!(gdot < 0.0 && g <= -gdot * kEventBatchWindow)) continue;
    toggle_segment(t, s, " (due within " + fmt(g / -gdot) + " s)");
    batched = true;
  }
  if (batched) {
    break_overloaded(t, y, ds, plant);
    plant.consistent_derivatives(t, y, ds, yp);
  }
  // IDA estimates the first step itself: a fast mode (the armature's
  // L/r = 0.13 ms) can need a far smaller step than the one before the event.
  // A new epoch of the held voltage's response: u(t) = 0, so y_r = y. Under
  // stick-slip, u starts with the block's fast modes instead: a drum that
  // sticks stops decelerating at once (86 rad/s^2 at the paper's friction),
  // and the armature current, which lagged its back-EMF's fall by L/r_a,
  // settles with a transient of L/r_a = 0.13 ms (a few mA, resolved to atol
  // in tens of steps). u carries that transient, IDA restarts from
  // y_r = y - u(t). The smooth model keeps u(t) = 0, so its runs are those
  // of earlier versions bit for bit.
  const double *ry = y, *ryp = yp;
  if (hold_wanted()) {
    st_.hold.start(plant, t, y, yp, ds, so_.hold_beads);
    if (model_.drum.stick_slip && st_.hold.active()) {
      st_.hold.take_fast_modes(yp);
      yr_.assign(y, y + plant.size());
      ypr_.assign(yp, yp + plant.size());
      st_.hold.subtract(t, yr_.data(), ypr_.data());
      ry = yr_.data();
      ryp = ypr_.data();
    }
  }
  ida.restart(t, ry, ryp);
  ida.set_stop_time(stop_time());
  observe(t, y);
}

void Run::new_hold(double t) {
  // IDA stopped exactly at the control step t (its stop time). The new
  // voltage enters through u(t) (hold_response.hpp), which stays continuous,
  // so IDA goes on without re-initialisation.
  const double U_old = st_.ds.held_voltage;
  sampler_->sample(*st_.plant, state(true), st_.ds);
  if (hold_wanted() && ++holds_in_epoch_ >= kHoldsPerEpoch) {
    // Re-base: y_r = y and a fresh linearisation, before the new voltage
    // (y' in yps_ belongs to U_old, which is the epoch's U_0). A block that
    // had no usable linearisation (HoldResponse::start) is tried again here.
    holds_in_epoch_ = 0;
    const bool was_active = st_.hold.active();
    st_.hold.start(*st_.plant, t, ys_.data(), yps_.data(), st_.ds, so_.hold_beads, U_old);
    if (was_active || st_.hold.active()) st_.ida->restart(t, ys_.data(), yps_.data());
  }
  st_.hold.hold(t, st_.ds.held_voltage);
  st_.ida->set_stop_time(stop_time());
  observe(t, state());
}

void Run::check_budgets(double t) {
  const SolverCounters cnt = counters();
  if (cnt.steps > so_.max_steps)
    throw BudgetError("step budget simulation.max_steps = " + std::to_string(so_.max_steps) + " exceeded" +
                          where());
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  if (wall > so_.max_wall_s)
    throw BudgetError("wall-time limit simulation.max_wall_time = " + fmt(so_.max_wall_s) + " s exceeded" +
                          where());
  if (opt_.cancel && opt_.cancel->load()) throw InterruptedError("interrupted" + where());
  if (opt_.progress) opt_.progress(t, so_.t_end);
}

void Run::integrate() {
  while (!stop_) {
    const StepStatus status = st_.ida->step(so_.t_end);
    const double t = t_ = st_.ida->t();
    record_outputs(t);
    observe(t, state());
    if (status == StepStatus::Root) {
      const Roots r = handle_roots(t);
      if (stop_) {
        if (opt_.store_series && (result_.series.time.empty() || result_.series.time.back() < t))
          sample(t, state());
        break;
      }
      if (r.topology != 0) {
        change_topology(t, r.topology);
        continue;
      }
      if (r.changed) restart_after_switch(t);
    }
    if (t >= so_.t_end) break;
    if (status == StepStatus::StopTime && sampler_ && t >= sampler_->next_time()) new_hold(t);
    check_budgets(t);
  }
}

RunResult Run::finish() {
  const Plant& plant = *st_.plant;
  const StateLayout& L = plant.layout();
  const double* y = state();
  RunMetrics& m = metrics_.m;
  m.t_final_s = st_.ida->t();
  m.final_delta_v_mps = plant.delta_v(y);
  m.final_target_velocity_mps = y[L.vel(L.target_node(), 0)];
  m.deployed_length_final_m = plant.deployed_length(y) - L_dep0_;
  const double fracture = plant.model().tether.fracture_tension;
  auto factor = [&](double peak) { return peak > 0.0 ? std::optional<double>(fracture / peak) : std::nullopt; };
  m.safety_factor = factor(m.peak_tension_N);
  m.safety_factor_drum = factor(m.peak_tension_drum_N);
  m.safety_factor_target = factor(m.peak_tension_target_N);
  const TetherParams& tether = plant.model().tether;
  const double wave_round_trip = 2.0 * tether.deployed_length / std::sqrt(tether.youngs_modulus / tether.density);
  m.capture_window_s = std::isfinite(c_.metrics.capture_window) ? c_.metrics.capture_window
                       : m.settling_time_s                      ? wave_round_trip + *m.settling_time_s
                                                                : m.t_final_s;
  m.min_tension_capture_window_N = metrics_.floor.until(m.capture_window_s);
  result_.metrics = m;
  result_.tension_floor = std::move(metrics_.floor);
  result_.counters = counters();
  result_.segments_final = L.segments();
  result_.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0_).count();
  return std::move(result_);
}

/// Runs `steps` on `run`; every failure leaves with where the run stood.
template <typename Steps>
void located(Run& run, Steps steps) {
  try {
    steps();
  } catch (const LocatedRunError&) {
    throw;
  } catch (const std::bad_alloc&) {
    throw LocatedRunError("out of memory" + run.where());
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    throw LocatedRunError(std::string(e.what()) + run.where());
  }
}

}  // namespace

RunResult simulate(const Case& c, const RunOptions& opt) {
  Run run(c, opt);
  located(run, [&] {
    run.start();
    run.integrate();
  });
  return run.finish();
}

const char* event_kind_name(EventKind k) {
  switch (k) {
    case EventKind::InitiallySlack: return "initially_slack";
    case EventKind::Slack: return "slack";
    case EventKind::Taut: return "taut";
    case EventKind::Rupture: return "rupture";
    case EventKind::Collision: return "collision";
    case EventKind::TetherEnd: return "tether_end";
    case EventKind::BeadReleased: return "bead_released";
    case EventKind::TetherCoarsened: return "tether_coarsened";
    case EventKind::BeadAbsorbed: return "bead_absorbed";
    case EventKind::VoltageLimit: return "voltage_limit";
    case EventKind::VoltageLinear: return "voltage_linear";
    case EventKind::ReelInLimit: return "reel_in_limit";
    case EventKind::AttachmentLimit: return "attachment_angle_limit";
    case EventKind::DrumStuck: return "drum_stuck";
    case EventKind::DrumSliding: return "drum_sliding";
  }
  return "unknown";
}

const char* end_reason_name(EndReason r) {
  switch (r) {
    case EndReason::TEnd: return "t_end";
    case EndReason::Collision: return "collision";
    case EndReason::ReelInLimit: return "reel_in_limit";
    case EndReason::AttachmentLimit: return "attachment_angle_limit";
  }
  return "unknown";
}

const char* run_status_name(RunStatus s) {
  switch (s) {
    case RunStatus::Ok: return "ok";
    case RunStatus::InvalidInput: return "invalid_input";
    case RunStatus::SolverFailure: return "solver_failure";
    case RunStatus::BudgetExceeded: return "budget_exceeded";
    case RunStatus::Interrupted: return "interrupted";
  }
  return "unknown";
}

RunAttempt try_simulate(const Case& c, const RunOptions& opt) noexcept {
  RunAttempt a;
  try {
    a.result = simulate(c, opt);
    a.status = RunStatus::Ok;
  } catch (const InterruptedError& e) {
    a.status = RunStatus::Interrupted;
    a.message = e.what();
  } catch (const BudgetError& e) {
    a.status = RunStatus::BudgetExceeded;
    a.message = e.what();
  } catch (const InputError& e) {
    a.status = RunStatus::InvalidInput;
    a.message = e.what();
  } catch (const std::bad_alloc&) {
    a.status = RunStatus::SolverFailure;
    a.message = "out of memory";
  } catch (const std::exception& e) {
    a.status = RunStatus::SolverFailure;
    a.message = e.what();
  }
  return a;
}

void check_start(const Case& c) {
  RunOptions opt;
  opt.store_series = false;
  Run run(c, opt);
  located(run, [&] { run.start(); });
}

}  // namespace tethersim
