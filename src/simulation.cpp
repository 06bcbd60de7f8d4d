#include "tethersim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

#include "tethersim/controller.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/sensors.hpp"
#include "tethersim/plant.hpp"

namespace tethersim {
namespace {

/// The plant with its discrete state, as IDA sees it.
class PlantDae final : public DaeSystem {
 public:
  PlantDae(const Plant& p, DiscreteState& ds) : p_(p), ds_(ds) {}
  int size() const override { return p_.size(); }
  const std::vector<int64_t>& jacobian_col_ptr() const override { return p_.pattern().col_ptr(); }
  const std::vector<int64_t>& jacobian_row_index() const override { return p_.pattern().row_index(); }
  int residual(double t, const double* y, const double* yp, double* F) override {
    return p_.residual(t, y, yp, ds_, F);
  }
  int jacobian(double t, double cj, const double* y, const double* yp, double* v) override {
    return p_.jacobian(t, cj, y, yp, ds_, v);
  }
  int num_roots() const override { return p_.num_roots(); }
  int roots(double t, const double* y, const double*, double* g) override {
    p_.roots(t, y, ds_, g);
    return 0;
  }

 private:
  const Plant& p_;
  DiscreteState& ds_;
};

/// A fraction of output_dt within which an output time counts as reached.
constexpr double kOutputTimeSlack = 1e-9;
/// A tension this far below its running maximum (relative) marks the first peak.
constexpr double kPeakDropFraction = 1e-3;
/// Events beyond this count mean a chattering mode switch: the run fails.
constexpr size_t kMaxEvents = 100000;

std::string fmt(double x) {
  std::ostringstream s;
  s.precision(9);
  s << x;
  return s.str();
}

class Recorder {
 public:
  Recorder(const Plant& p, RunResult& r, double L_dep0) : p_(p), r_(r), L_dep0_(L_dep0) {
    r_.series.beads = p.layout().beads();
    r_.series.segments = p.layout().segments();
  }

  void sample(double t, const double* y, const DiscreteState& ds) {
    const StateLayout& L = p_.layout();
    TimeSeries& s = r_.series;
    s.time.push_back(t);
    auto push3 = [&](std::vector<double>& v, int idx) { v.insert(v.end(), y + idx, y + idx + 3); };
    push3(s.platform_position, L.pos(0));
    push3(s.platform_velocity, L.vel(0));
    s.platform_mass.push_back(p_.platform_total_mass(y));
    push3(s.target_position, L.pos(L.target_node()));
    push3(s.target_velocity, L.vel(L.target_node()));
    s.tension_drum.push_back(p_.tension(y, ds, 0));
    s.tension_target.push_back(p_.tension(y, ds, L.segments() - 1));
    s.deployed_length.push_back(p_.deployed_length(y));
    s.drum_angle.push_back(y[L.drum_angle()]);
    s.drum_rate.push_back(y[L.drum_rate()]);
    s.motor_current.push_back(y[L.current()]);
    s.motor_voltage.push_back(p_.motor_voltage(t, y, ds));
    s.tension_ref.push_back(p_.tension_reference(y, ds));
    s.delta_v.push_back(p_.delta_v(y));
    const bool sampled = p_.sampled_control();
    s.measured_tension.push_back(sampled ? ds.held_tension : p_.measured_tension(y, ds));
    s.measured_delta_v.push_back(sampled ? ds.held_delta_v : p_.delta_v(y));
    s.measured_paid_out.push_back(measured_length(p_.model().sensors, p_.deployed_length(y) - L_dep0_));
    for (int n = 1; n <= L.beads(); ++n) {
      push3(s.node_position, L.pos(n));
      push3(s.node_velocity, L.vel(n));
      s.node_mass.push_back(p_.node_mass(n));
    }
    if (L.segments() > 1)
      for (int k = 0; k < L.segments(); ++k) {
        s.segment_rest_length.push_back(p_.rest_length(y, k));
        s.segment_tension.push_back(p_.tension(y, ds, k));
      }
  }

 private:
  const Plant& p_;
  RunResult& r_;
  double L_dep0_;
};

/// Sampled-data control with zero-order hold: sensors and the discrete PID
/// run at t_k = k / sample_rate; the held voltage enters the DAE as an input.
class SampledController {
 public:
  explicit SampledController(const Plant& p)
      : p_(p),
        period_(1.0 / p.model().controller.sample_rate_hz),
        pid_(p.model().controller, p.model().motor.voltage_limit, period_),
        vision_(p.model().sensors, period_) {}

  double period() const { return period_; }
  double next_time() const { return static_cast<double>(k_) * period_; }

  /// Samples the sensors at y, updates the PID and the hold.
  void sample(const double* y, DiscreteState& ds) {
    const Model& m = p_.model();
    const uint64_t seed = static_cast<uint64_t>(m.sensors.seed);
    const double nT = m.sensors.tension_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::Tension) : 0.0;
    const double nV = m.sensors.delta_v_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::DeltaV) : 0.0;
    ds.held_tension = measured_tension(m.sensors, p_.tension(y, ds, 0), nT);
    ds.held_delta_v = vision_.sample(p_.delta_v(y), nV);
    ds.held_reference = tension_reference(m, ds.held_delta_v);
    ds.held_voltage = pid_.update(ds.held_reference - ds.held_tension);
    ++k_;
  }

 private:
  const Plant& p_;
  double period_;
  DiscretePid pid_;
  VisionSensor vision_;
  uint64_t k_ = 0;
};

/// Running metrics, observed at every internal step, output and event.
class MetricsTracker {
 public:
  explicit MetricsTracker(const Plant& p) : p_(p) {}

  void observe(double t, const double* y, const DiscreteState& ds) {
    double T = 0.0, Tmin = std::numeric_limits<double>::infinity();
    for (int s = 0; s < p_.layout().segments(); ++s) {
      const double Ts = p_.tension(y, ds, s);
      T = std::max(T, Ts);
      Tmin = std::min(Tmin, Ts);
    }
    if (T > m.peak_tension_N) {
      m.peak_tension_N = T;
      m.t_peak_tension_s = t;
    }
    // First peak: the first running maximum the tension falls measurably below.
    if (!first_peak_found_) {
      if (T > running_max_) {
        running_max_ = T;
        min_since_max_ = std::numeric_limits<double>::infinity();
      } else {
        min_since_max_ = std::min(min_since_max_, Tmin);
        if (running_max_ > 0.0 && T < (1.0 - kPeakDropFraction) * running_max_) {
          first_peak_found_ = true;
          m.min_tension_after_first_peak_N = min_since_max_;
        }
      }
    } else {
      m.min_tension_after_first_peak_N = std::min(*m.min_tension_after_first_peak_N, Tmin);
    }
    m.max_motor_voltage_V = std::max(m.max_motor_voltage_V, std::abs(p_.motor_voltage(t, y, ds)));
    m.max_motor_current_A = std::max(m.max_motor_current_A, std::abs(y[p_.layout().current()]));
  }

  RunMetrics m;

 private:
  const Plant& p_;
  bool first_peak_found_ = false;
  double running_max_ = 0.0;
  double min_since_max_ = std::numeric_limits<double>::infinity();
};

}  // namespace

RunResult simulate(const Case& c, const RunOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  const Plant plant(c.model);
  const StateLayout& L = plant.layout();
  const SolverOptions& so = c.solver;
  RunResult result;
  result.segments = L.segments();

  DiscreteState ds;
  std::vector<double> y0, yp0;
  plant.initial_state(y0, yp0, ds);
  const double L_dep0 = plant.deployed_length(y0.data());
  std::optional<SampledController> sampler;
  if (plant.sampled_control()) {
    sampler.emplace(plant);
    sampler->sample(y0.data(), ds);
  }
  PlantDae dae(plant, ds);
  IdaIntegrator ida(dae, so, 0.0, y0, yp0, L.differential_id());
  const double t_end = so.t_end;
  const double dt_out = so.output_dt;
  const double ic_horizon = std::min({dt_out, t_end, sampler ? sampler->period() : t_end});
  ida.calc_ic(ic_horizon);
  auto stop_time = [&] { return sampler ? std::min(sampler->next_time(), t_end) : t_end; };
  ida.set_stop_time(stop_time());

  Recorder rec(plant, result, L_dep0);
  MetricsTracker metrics(plant);
  auto record = [&](double t, const double* y) {
    if (opt.store_series) rec.sample(t, y, ds);
    metrics.observe(t, y, ds);
  };
  record(0.0, ida.y());
  for (int s = 0; s < L.segments(); ++s)
    if (ds.segment[static_cast<size_t>(s)] == SegmentMode::Slack)
      result.events.push_back({0.0, "initially_slack", "segment " + std::to_string(s)});

  const long n_out = static_cast<long>(std::floor(t_end / dt_out * (1.0 + 1e-12)));
  long next_out = 1;
  auto out_time = [&](long k) { return k >= n_out ? t_end : k * dt_out; };
  const bool final_on_grid = std::abs(n_out * dt_out - t_end) <= kOutputTimeSlack * dt_out;
  const long last_out = final_on_grid ? n_out : n_out + 1;

  std::vector<double> buf(static_cast<size_t>(L.size()));
  bool stop = false;
  result.end_reason = "t_end";
  auto event = [&](double t, std::string kind, std::string detail) {
    result.events.push_back({t, std::move(kind), std::move(detail)});
    if (result.events.size() > kMaxEvents)
      throw RunError("more than " + std::to_string(kMaxEvents) + " events by t = " + fmt(t) +
                     " s: a mode switch is chattering");
  };

  while (!stop) {
    const StepStatus st = ida.step(t_end);
    const double t = ida.t();
    while (next_out <= last_out && out_time(next_out) <= t + kOutputTimeSlack * dt_out) {
      const double to = std::min(out_time(next_out), t);
      ida.dky(to, 0, buf.data());
      if (opt.store_series) rec.sample(to, buf.data(), ds);
      metrics.observe(to, buf.data(), ds);
      ++next_out;
    }
    metrics.observe(t, ida.y(), ds);

    if (st == StepStatus::Root) {
      const std::vector<int> found = ida.roots_found();
      bool changed = false;
      double* y = ida.y_mut();
      for (int i = 0; i < static_cast<int>(found.size()); ++i) {
        // Every root function is set up so that its event is a falling crossing
        // (IDASetRootDirection -1): any reported root is an event.
        if (found[static_cast<size_t>(i)] == 0) continue;
        const RootInfo& info = plant.root_info(i);
        const int s = info.segment;
        SegmentMode* mode = s >= 0 ? &ds.segment[static_cast<size_t>(s)] : nullptr;
        switch (info.kind) {
          case RootKind::SegmentMode:
            if (*mode == SegmentMode::Taut) {
              *mode = SegmentMode::Slack;
              changed = true;
              if (!metrics.m.first_slack_s) metrics.m.first_slack_s = t;
              event(t, "slack", "segment " + std::to_string(s));
            } else if (*mode == SegmentMode::Slack) {
              *mode = SegmentMode::Taut;
              changed = true;
              event(t, "taut", "segment " + std::to_string(s));
            }
            break;
          case RootKind::SegmentRupture:
            if (*mode == SegmentMode::Taut) {
              const double T = plant.kelvin_force(y, s);
              *mode = SegmentMode::Broken;
              changed = true;
              metrics.m.rupture = true;
              if (!metrics.m.rupture_time_s) metrics.m.rupture_time_s = t;
              event(t, "rupture", "segment " + std::to_string(s) + " at " + fmt(T) + " N");
            }
            break;
          case RootKind::Collision: {
              metrics.m.collision = true;
              metrics.m.collision_time_s = t;
              event(t, "collision",
                    "relative speed " + fmt(std::abs(plant.delta_v(y))) + " m/s");
              result.end_reason = "collision";
              stop = true;
            break;
          }
          case RootKind::TetherEnd:
            if (!ds.drum_locked) {
              event(t, "tether_end",
                    "all tether off the drum; end fixed, drum stopped from " + fmt(y[L.drum_rate()]) + " rad/s");
              ds.drum_locked = true;
              y[L.drum_rate()] = 0.0;
              changed = true;
            }
            break;
          case RootKind::VoltageHigh:
          case RootKind::VoltageLow: {
            const int side = info.kind == RootKind::VoltageHigh ? 1 : -1;
            if (ds.voltage_mode == 0) {
              ds.voltage_mode = side;
              changed = true;
              event(t, "voltage_limit", side > 0 ? "U = +U_max" : "U = -U_max");
            } else if (ds.voltage_mode == side) {
              ds.voltage_mode = 0;
              changed = true;
              event(t, "voltage_linear", "U back inside the limit");
            }
            break;
          }
          case RootKind::ReelInLimit:
            event(t, "reel_in_limit", "first segment reeled in to its minimum length");
            result.end_reason = "reel_in_limit";
            stop = true;
            break;
        }
      }
      if (stop) {
        if (opt.store_series && (result.series.time.empty() || result.series.time.back() < t))
          rec.sample(t, ida.y(), ds);
        break;
      }
      if (changed) {
        ida.reinit(t, ida.y(), ida.yp(), t + ic_horizon);
        ida.set_stop_time(stop_time());
        metrics.observe(t, ida.y(), ds);
      }
    }
    if (t >= t_end) break;
    if (st == StepStatus::StopTime && sampler && t >= sampler->next_time()) {
      // A new held voltage: only the armature row's derivative changes.
      sampler->sample(ida.y(), ds);
      const MotorParams& mo = c.model.motor;
      const double* yy = ida.y();
      double* yp = ida.yp_mut();
      yp[L.current()] = (ds.held_voltage - mo.reduction * mo.torque_constant * yy[L.drum_rate()] -
                         mo.resistance * yy[L.current()]) /
                        mo.inductance;
      ida.restart(t, yy, yp);
      ida.set_stop_time(stop_time());
      metrics.observe(t, yy, ds);
    }

    const SolverCounters cnt = ida.counters();
    if (cnt.steps > so.max_steps)
      throw RunError("step budget simulation.max_steps = " + std::to_string(so.max_steps) + " exceeded at t = " +
                     fmt(t) + " s (last step " + fmt(cnt.last_step) + " s)");
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    if (wall > so.max_wall_s)
      throw RunError("wall-time limit simulation.max_wall_time = " + fmt(so.max_wall_s) + " s exceeded at t = " +
                     fmt(t) + " s");
    if (opt.cancel && opt.cancel->load()) throw RunError("interrupted at t = " + fmt(t) + " s");
    if (opt.progress) opt.progress(t, t_end);
  }

  const double* y = ida.y();
  RunMetrics& m = metrics.m;
  m.t_final_s = ida.t();
  m.final_delta_v_mps = plant.delta_v(y);
  m.final_target_velocity_mps = y[L.vel(L.target_node(), 0)];
  m.deployed_length_final_m = plant.deployed_length(y) - L_dep0;
  result.metrics = m;
  result.counters = ida.counters();
  result.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace tethersim
