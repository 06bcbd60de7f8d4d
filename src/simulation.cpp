#include "tethersim/simulation.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <sstream>

#include "tethersim/controller.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/plant.hpp"
#include "tethersim/sensors.hpp"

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
/// Mode switches of other segments due within this time of a switch are
/// taken with it. A slack wave can reach hundreds of segments within 1e-8 s
/// (all of them at zero force together), and each restart of IDA costs O(N).
/// 0.1 us is far below the model's fastest physical time scales (the
/// armature's L/r = 130 us, a segment's transit l/c = 57 us at N = 400 on
/// 150 m): switching that much early moves a force by |dT/dt| 1e-7 s, about
/// 0.1 mN in the paper's cases.
constexpr double kEventBatchWindow = 1e-7;
/// Events beyond this count mean a chattering mode switch: the run fails.
constexpr size_t kMaxEvents = 100000;

std::string fmt(double x) {
  std::ostringstream s;
  s.precision(9);
  s << x;
  return s.str();
}

/// One topology of the tether: its plant, discrete state and integrator.
/// Replaced whole when a bead is released or absorbed at the drum.
struct Stage {
  std::unique_ptr<Plant> plant;
  DiscreteState ds;
  std::unique_ptr<PlantDae> dae;
  std::unique_ptr<IdaIntegrator> ida;
};

void record_sample(const Plant& p, double t, const double* y, const DiscreteState& ds, double L_dep0, TimeSeries& s) {
  const StateLayout& L = p.layout();
  s.time.push_back(t);
  auto push3 = [&](std::vector<double>& v, int idx) { v.insert(v.end(), y + idx, y + idx + 3); };
  push3(s.platform_position, L.pos(0));
  push3(s.platform_velocity, L.vel(0));
  s.platform_mass.push_back(p.platform_total_mass(y));
  push3(s.target_position, L.pos(L.target_node()));
  push3(s.target_velocity, L.vel(L.target_node()));
  s.tension_drum.push_back(p.tension(y, ds, 0));
  s.tension_target.push_back(p.tension(y, ds, L.segments() - 1));
  s.deployed_length.push_back(p.deployed_length(y));
  s.drum_angle.push_back(y[L.drum_angle()]);
  s.drum_rate.push_back(y[L.drum_rate()]);
  s.motor_current.push_back(y[L.current()]);
  s.motor_voltage.push_back(p.motor_voltage(t, y, ds));
  s.tension_ref.push_back(p.tension_reference(y, ds));
  s.delta_v.push_back(p.delta_v(y));
  const bool sampled = p.sampled_control();
  s.measured_tension.push_back(sampled ? ds.held_tension : p.measured_tension(y, ds));
  s.measured_delta_v.push_back(sampled ? ds.held_delta_v : p.delta_v(y));
  s.measured_paid_out.push_back(measured_length(p.model().sensors, p.deployed_length(y) - L_dep0));
  s.total_mass.push_back(p.total_mass(y));
  const Vec3 P = p.total_momentum(y);
  s.momentum.insert(s.momentum.end(), P.data(), P.data() + 3);
  s.segment_count.push_back(L.segments());
  s.segments = std::max(s.segments, L.segments());
  s.beads = std::max(s.beads, L.beads());
  if (p.massive()) {
    for (int n = 1; n <= L.beads(); ++n) {
      push3(s.node_position, L.pos(n));
      push3(s.node_velocity, L.vel(n));
      s.node_mass.push_back(p.node_mass(y, n));
    }
    for (int k = 0; k < L.segments(); ++k) {
      s.segment_rest_length.push_back(p.rest_length(y, k));
      s.segment_tension.push_back(p.tension(y, ds, k));
    }
  }
}

/// Running metrics, observed at every internal step, output and event.
class MetricsTracker {
 public:
  void observe(const Plant& p, double t, const double* y, const DiscreteState& ds) {
    double T = 0.0, Tmin = std::numeric_limits<double>::infinity();
    for (int s = 0; s < p.layout().segments(); ++s) {
      const double Ts = p.tension(y, ds, s);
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
    m.max_motor_voltage_V = std::max(m.max_motor_voltage_V, std::abs(p.motor_voltage(t, y, ds)));
    m.max_motor_current_A = std::max(m.max_motor_current_A, std::abs(y[p.layout().current()]));
  }

  RunMetrics m;

 private:
  bool first_peak_found_ = false;
  double running_max_ = 0.0;
  double min_since_max_ = std::numeric_limits<double>::infinity();
};

/// Sampled-data control with zero-order hold: sensors and the discrete PID
/// run at t_k = k / sample_rate; the held voltage enters the DAE as an input.
class SampledController {
 public:
  explicit SampledController(const Model& m)
      : period_(1.0 / m.controller.sample_rate_hz),
        pid_(m.controller, m.motor.voltage_limit, period_),
        vision_(m.sensors, period_) {}

  double period() const { return period_; }
  double next_time() const { return static_cast<double>(k_) * period_; }

  /// Samples the sensors at y, updates the PID and the hold.
  void sample(const Plant& p, const double* y, DiscreteState& ds) {
    const Model& m = p.model();
    const uint64_t seed = static_cast<uint64_t>(m.sensors.seed);
    const double nT = m.sensors.tension_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::Tension) : 0.0;
    const double nV = m.sensors.delta_v_noise_std > 0.0 ? standard_normal(seed, k_, NoiseChannel::DeltaV) : 0.0;
    ds.held_tension = measured_tension(m.sensors, p.tension(y, ds, 0), nT);
    ds.held_delta_v = vision_.sample(p.delta_v(y), nV);
    ds.held_reference = tension_reference(m, ds.held_delta_v);
    ds.held_voltage = pid_.update(ds.held_reference - ds.held_tension);
    ++k_;
  }

 private:
  double period_;
  DiscretePid pid_;
  VisionSensor vision_;
  uint64_t k_ = 0;
};

/// Maps the state of `from` to a topology with one more segment (a bead
/// released at the drum) or one fewer (bead 1 absorbed), conserving mass
/// and linear momentum exactly.
///
/// Split: segment 0 of rest length l0 becomes l0 - l (drum side) and l; the
/// new bead sits on the segment's line at the same strain, with the velocity
/// interpolated there: that is also the velocity that conserves momentum,
/// since the new bead's mass mu l0/2 comes mu l/2 from the platform and
/// mu (l0 - l)/2 from the old bead 1.
/// Merge: bead 1 (mass mu (l0 + l)/2) goes mu l/2 to the platform and mu l0/2
/// to its outer neighbour, each an inelastic, momentum-conserving accretion.
std::vector<double> retopologise(const Plant& from, const Plant& to, const double* y) {
  const StateLayout& A = from.layout();
  const StateLayout& B = to.layout();
  std::vector<double> z(static_cast<size_t>(B.size()), 0.0);
  auto put = [&](int dst, const Vec3& v) {
    for (int i = 0; i < 3; ++i) z[static_cast<size_t>(dst + i)] = v[i];
  };
  auto get = [&](int src) { return Vec3(y[src], y[src + 1], y[src + 2]); };
  const double l = from.nominal_segment_length();
  const double l0 = from.rest_length(y, 0);
  if (B.segments() == A.segments() + 1) {
    const double f = (l0 - l) / l0;  // fraction of segment 0 from the drum end
    put(B.pos(0), get(A.pos(0)));
    put(B.vel(0), get(A.vel(0)));
    put(B.pos(1), (1 - f) * get(A.pos(0)) + f * get(A.pos(1)));
    put(B.vel(1), (1 - f) * get(A.vel(0)) + f * get(A.vel(1)));
    for (int n = 1; n <= A.target_node(); ++n) {
      put(B.pos(n + 1), get(A.pos(n)));
      put(B.vel(n + 1), get(A.vel(n)));
    }
  } else if (B.segments() == A.segments() - 1) {
    const double m0 = from.node_mass(y, 0), m2 = from.node_mass(y, 2);
    const double mu = from.model().tether.linear_density();
    const double to0 = 0.5 * mu * l, to2 = 0.5 * mu * l0;
    const Vec3 v0 = get(A.vel(0)), v1 = get(A.vel(1)), v2 = get(A.vel(2));
    put(B.pos(0), get(A.pos(0)));
    const bool fixed = from.model().platform.fixed;
    put(B.vel(0), fixed ? v0 : Vec3((m0 * v0 + to0 * v1) / (m0 + to0)));
    put(B.pos(1), get(A.pos(2)));
    put(B.vel(1), (m2 * v2 + to2 * v1) / (m2 + to2));
    for (int n = 3; n <= A.target_node(); ++n) {
      put(B.pos(n - 1), get(A.pos(n)));
      put(B.vel(n - 1), get(A.vel(n)));
    }
  } else {
    throw std::logic_error("retopologise: topologies differ by more than one segment");
  }
  for (int k = A.drum_angle(); k < A.size(); ++k) z[static_cast<size_t>(k - A.drum_angle() + B.drum_angle())] = y[k];
  return z;
}

}  // namespace

std::vector<double> TimeSeries::padded(const std::vector<double>& ragged, int width, int comps,
                                       int offset_per_sample) const {
  std::vector<double> out(samples() * static_cast<size_t>(width) * static_cast<size_t>(comps),
                          std::numeric_limits<double>::quiet_NaN());
  size_t src = 0;
  for (size_t i = 0; i < samples(); ++i) {
    const size_t n = static_cast<size_t>(segment_count[i] + offset_per_sample) * static_cast<size_t>(comps);
    std::copy(ragged.begin() + static_cast<long>(src), ragged.begin() + static_cast<long>(src + n),
              out.begin() + static_cast<long>(i * static_cast<size_t>(width * comps)));
    src += n;
  }
  return out;
}

RunResult simulate(const Case& c, const RunOptions& opt) {
  const auto wall0 = std::chrono::steady_clock::now();
  const SolverOptions& so = c.solver;
  RunResult result;
  SolverCounters finished;  // counters of integrators already replaced

  Stage st;
  st.plant = std::make_unique<Plant>(c.model);
  std::vector<double> y0, yp0;
  st.plant->initial_state(y0, yp0, st.ds);
  result.segments = st.plant->layout().segments();
  const double L_dep0 = st.plant->deployed_length(y0.data());

  std::optional<SampledController> sampler;
  if (st.plant->sampled_control()) {
    sampler.emplace(c.model);
    sampler->sample(*st.plant, y0.data(), st.ds);
  }
  // The plant's exact y' is IDACalcIC's starting guess: its Newton iteration
  // then starts converged, which also keeps it from failing on very stiff
  // tethers (N = 20000 on 150 m) where it does not converge from y' = 0.
  st.plant->consistent_derivatives(0.0, y0.data(), st.ds, yp0.data());
  const double t_end = so.t_end;
  const double dt_out = so.output_dt;
  const double ic_horizon = std::min({dt_out, t_end, sampler ? sampler->period() : t_end});
  auto stop_time = [&] { return sampler ? std::min(sampler->next_time(), t_end) : t_end; };
  // At t = 0 IDACalcIC makes y' consistent; after an event the plant gives
  // it directly (Plant::consistent_derivatives): the same y' without a
  // Newton iteration and its Jacobian.
  auto start = [&](Stage& s, double t, const std::vector<double>& y, const std::vector<double>& yp,
                   bool yp_consistent) {
    s.dae = std::make_unique<PlantDae>(*s.plant, s.ds);
    s.ida = std::make_unique<IdaIntegrator>(*s.dae, so, t, y, yp, s.plant->layout().differential_id());
    if (!yp_consistent) s.ida->calc_ic(t + ic_horizon);
    s.ida->set_stop_time(stop_time());
  };
  start(st, 0.0, y0, yp0, false);

  MetricsTracker metrics;
  auto observe = [&](double t, const double* y) { metrics.observe(*st.plant, t, y, st.ds); };
  auto sample = [&](double t, const double* y) {
    if (opt.store_series) record_sample(*st.plant, t, y, st.ds, L_dep0, result.series);
  };
  sample(0.0, st.ida->y());
  observe(0.0, st.ida->y());
  for (int s = 0; s < st.plant->layout().segments(); ++s)
    if (st.ds.segment[static_cast<size_t>(s)] == SegmentMode::Slack)
      result.events.push_back({0.0, "initially_slack", "segment " + std::to_string(s)});

  const long n_out = static_cast<long>(std::floor(t_end / dt_out * (1.0 + 1e-12)));
  long next_out = 1;
  auto out_time = [&](long k) { return k >= n_out ? t_end : k * dt_out; };
  const bool final_on_grid = std::abs(n_out * dt_out - t_end) <= kOutputTimeSlack * dt_out;
  const long last_out = final_on_grid ? n_out : n_out + 1;

  std::vector<double> buf;
  bool stop = false;
  result.end_reason = "t_end";
  auto event = [&](double t, std::string kind, std::string detail) {
    result.events.push_back({t, std::move(kind), std::move(detail)});
    if (result.events.size() > kMaxEvents)
      throw RunError("more than " + std::to_string(kMaxEvents) + " events by t = " + fmt(t) +
                     " s: a mode switch is chattering");
  };
  // Taut <-> slack for segment s of the current stage, with its event.
  auto toggle_segment = [&](double t, int s, const std::string& note) {
    SegmentMode& mode = st.ds.segment[static_cast<size_t>(s)];
    if (mode == SegmentMode::Taut) {
      mode = SegmentMode::Slack;
      if (!metrics.m.first_slack_s) metrics.m.first_slack_s = t;
      event(t, "slack", "segment " + std::to_string(s) + note);
    } else {
      mode = SegmentMode::Taut;
      event(t, "taut", "segment " + std::to_string(s) + note);
    }
  };
  auto accumulate = [&](const SolverCounters& k) {
    finished += k;
    finished.reinits += 1;  // the integrator replaced at a topology change
  };
  auto counters = [&] {
    SolverCounters k = st.ida->counters();
    const double h = k.last_step, tc = k.current_time;
    k += finished;
    k.last_step = h;
    k.current_time = tc;
    return k;
  };

  while (!stop) {
    IdaIntegrator& ida = *st.ida;
    const Plant& plant = *st.plant;
    const StateLayout& L = plant.layout();
    DiscreteState& ds = st.ds;
    const StepStatus status = ida.step(t_end);
    const double t = ida.t();
    buf.resize(static_cast<size_t>(L.size()));
    while (next_out <= last_out && out_time(next_out) <= t + kOutputTimeSlack * dt_out) {
      const double to = std::min(out_time(next_out), t);
      ida.dky(to, 0, buf.data());
      sample(to, buf.data());
      observe(to, buf.data());
      ++next_out;
    }
    observe(t, ida.y());

    int new_topology = 0;  // +1 split, -1 merge
    if (status == StepStatus::Root) {
      const std::vector<int> found = ida.roots_found();
      // Every switch restarts IDA from consistent derivatives: even where the
      // residual stays continuous (slack at zero force), the BDF history would
      // carry the old mode's curvature past the switch.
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
            if (*mode != SegmentMode::Broken) {
              toggle_segment(t, s, "");
              changed = true;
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
          case RootKind::Collision:
            metrics.m.collision = true;
            metrics.m.collision_time_s = t;
            event(t, "collision", "relative speed " + fmt(std::abs(plant.delta_v(y))) + " m/s");
            result.end_reason = "collision";
            stop = true;
            break;
          case RootKind::TetherEnd:
            if (!ds.drum_locked) {
              event(t, "tether_end",
                    "all tether off the drum; end fixed, drum stopped from " + fmt(y[L.drum_rate()]) + " rad/s");
              ds.drum_locked = true;
              y[L.drum_rate()] = 0.0;
              changed = true;
            }
            break;
          case RootKind::ReelInLimit:
            event(t, "reel_in_limit", "first segment reeled in to its minimum length");
            result.end_reason = "reel_in_limit";
            stop = true;
            break;
          case RootKind::SegmentSplit:
            new_topology = 1;
            break;
          case RootKind::SegmentMerge:
            new_topology = -1;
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
        }
      }
      if (stop) {
        if (opt.store_series && (result.series.time.empty() || result.series.time.back() < t)) sample(t, ida.y());
        break;
      }
      if (new_topology != 0) {
        // Release or absorb a bead at the drum: a new plant, state and
        // integrator (the sparsity pattern changes, so KLU is analysed anew).
        Stage next;
        next.plant = std::make_unique<Plant>(c.model, L.segments() + new_topology);
        const std::vector<double> z = retopologise(plant, *next.plant, ida.y());
        next.ds = ds;
        if (new_topology > 0) {
          next.ds.segment.insert(next.ds.segment.begin() + 1, ds.segment[0]);
        } else {
          next.ds.segment.erase(next.ds.segment.begin() + 1);
          if (next.ds.segment[0] != SegmentMode::Broken)
            next.ds.segment[0] = next.plant->mode_from_state(z.data(), 0);
        }
        event(t, new_topology > 0 ? "bead_released" : "bead_absorbed",
              std::to_string(next.plant->layout().segments()) + " segments");
        accumulate(ida.counters());
        std::vector<double> zp(z.size(), 0.0);
        next.plant->consistent_derivatives(t, z.data(), next.ds, zp.data());
        st.plant.reset();  // the DAE wrapper and integrator reference it: replace all three
        st = std::move(next);
        start(st, t, z, zp, true);
        observe(t, st.ida->y());
        continue;
      }
      if (changed) {
        plant.consistent_derivatives(t, ida.y(), ds, ida.yp_mut());
        // Segments whose own switch is due within the batch window switch now.
        bool batched = false;
        for (int s = 0; s < L.segments(); ++s) {
          const auto [g, gdot] = plant.segment_switch_function(ida.y(), ida.yp(), ds, s);
          if (!(gdot < 0.0 && g <= -gdot * kEventBatchWindow)) continue;
          toggle_segment(t, s, " (due within " + fmt(g / -gdot) + " s)");
          batched = true;
        }
        if (batched) plant.consistent_derivatives(t, ida.y(), ds, ida.yp_mut());
        // IDA estimates the first step itself: a fast mode (the armature's
        // L/r = 0.13 ms) can need a far smaller step than the one before the event.
        ida.restart(t, ida.y(), ida.yp());
        ida.set_stop_time(stop_time());
        observe(t, ida.y());
      }
    }
    if (t >= t_end) break;
    if (status == StepStatus::StopTime && sampler && t >= sampler->next_time()) {
      // A new held voltage. IDA stopped exactly at the sample instant, so the
      // kink it puts in the armature current lies on a step boundary; IDA
      // continues without re-initialisation and its error test cuts the order
      // and step where the old history no longer fits. (Checked: the Fig. 4
      // case at 200 Hz agrees with a restart at every sample, and with both at
      // rtol 1e-10, to 1e-8 relative in the paid-out length.)
      sampler->sample(plant, ida.y(), ds);
      ida.set_stop_time(stop_time());
      observe(t, ida.y());
    }

    const SolverCounters cnt = counters();
    // Where the run stood, for every failure message.
    auto where = [&] {
      return " at t = " + fmt(t) + " s (last step " + fmt(cnt.last_step) + " s, " + std::to_string(cnt.steps) +
             " steps, " + std::to_string(cnt.residual_evals) + " residual evaluations, " +
             std::to_string(cnt.error_test_fails) + " error-test failures, " +
             std::to_string(cnt.nonlinear_conv_fails) + " nonlinear convergence failures)";
    };
    if (cnt.steps > so.max_steps)
      throw RunError("step budget simulation.max_steps = " + std::to_string(so.max_steps) + " exceeded" + where());
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
    if (wall > so.max_wall_s)
      throw RunError("wall-time limit simulation.max_wall_time = " + fmt(so.max_wall_s) + " s exceeded" + where());
    if (opt.cancel && opt.cancel->load()) throw RunError("interrupted" + where());
    if (opt.progress) opt.progress(t, t_end);
  }

  const Plant& plant = *st.plant;
  const StateLayout& L = plant.layout();
  const double* y = st.ida->y();
  RunMetrics& m = metrics.m;
  m.t_final_s = st.ida->t();
  m.final_delta_v_mps = plant.delta_v(y);
  m.final_target_velocity_mps = y[L.vel(L.target_node(), 0)];
  m.deployed_length_final_m = plant.deployed_length(y) - L_dep0;
  result.metrics = m;
  result.counters = counters();
  result.segments_final = L.segments();
  result.wall_time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace tethersim
