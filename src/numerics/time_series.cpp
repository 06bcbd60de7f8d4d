#include "time_series.hpp"

#include <algorithm>
#include <array>

#include "tethersim/control/sensors.hpp"

namespace tethersim {

namespace {

/// The rigid bodies' part of a sample (nothing for point masses).
void record_bodies(const Plant& p, const double* y, TimeSeries& s) {
  const StateLayout& L = p.layout();
  for (int b = 0; b < 2; ++b) {
    if (!L.rigid(b)) continue;
    BodySeries& bs = s.body[static_cast<size_t>(b)];
    // In the case's body frame (the plant integrates the principal one).
    const Quat q = p.case_attitude(y, b);
    const Quat qn = q / q.norm();
    bs.attitude.insert(bs.attitude.end(), qn.data(), qn.data() + 4);
    const Vec3 w = p.case_rate(y, b);
    bs.angular_velocity.insert(bs.angular_velocity.end(), w.data(), w.data() + 3);
    bs.attachment_angle.push_back(p.attachment_angle(y, b));
    const int n = L.body_node(b);
    const Vec3 P = p.anchor_pos(y, n), V = p.anchor_vel(y, n);
    bs.attachment_position.insert(bs.attachment_position.end(), P.data(), P.data() + 3);
    bs.attachment_velocity.insert(bs.attachment_velocity.end(), V.data(), V.data() + 3);
    const Mat3 R = rotation_matrix(q);
    for (int k = 0; k < 3; ++k)
      for (int i = 0; i < 3; ++i) bs.body_axes.push_back(R(i, k));
  }
  if (L.rigid(0) || L.rigid(1)) {
    const Vec3 H = p.total_angular_momentum(y);
    s.angular_momentum.insert(s.angular_momentum.end(), H.data(), H.data() + 3);
  }
}

}  // namespace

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
  record_bodies(p, y, s);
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

namespace {

/// The series of s by what one sample adds to them: one value, three values
/// (a vector), and per bead or per segment (the ragged ones). S is TimeSeries
/// or const TimeSeries.
template <class S>
using SeriesOf = std::conditional_t<std::is_const_v<S>, const std::vector<double>, std::vector<double>>;
template <class S>
std::array<SeriesOf<S>*, 15> scalar_series(S& s) {
  return {&s.time, &s.platform_mass, &s.tension_drum, &s.tension_target, &s.deployed_length, &s.drum_angle,
          &s.drum_rate, &s.motor_current, &s.motor_voltage, &s.tension_ref, &s.delta_v, &s.measured_tension,
          &s.measured_delta_v, &s.measured_paid_out, &s.total_mass};
}
template <class S>
std::array<SeriesOf<S>*, 5> vector_series(S& s) {
  return {&s.platform_position, &s.platform_velocity, &s.target_position, &s.target_velocity, &s.momentum};
}
/// The rigid bodies' series and the angular momentum (empty for point masses):
/// reserved like the others only when in use.
template <class S>
std::array<SeriesOf<S>*, 13> body_series(S& s) {
  std::array<SeriesOf<S>*, 13> out{};
  out[0] = &s.angular_momentum;
  for (size_t b = 0; b < 2; ++b) {
    auto& bs = s.body[b];
    const std::array<SeriesOf<S>*, 6> one{&bs.attitude,           &bs.angular_velocity,    &bs.attachment_angle,
                                          &bs.attachment_position, &bs.attachment_velocity, &bs.body_axes};
    std::copy(one.begin(), one.end(), out.begin() + 1 + 6 * static_cast<std::ptrdiff_t>(b));
  }
  return out;
}
template <class S>
std::array<SeriesOf<S>*, 5> ragged_series(S& s) {
  return {&s.node_position, &s.node_velocity, &s.node_mass, &s.segment_rest_length, &s.segment_tension};
}

}  // namespace

void TimeSeries::reserve(size_t n, int nb, int ns) {
  for (std::vector<double>* v : scalar_series(*this)) v->reserve(n);
  for (std::vector<double>* v : vector_series(*this)) v->reserve(3 * n);
  segment_count.reserve(n);
  if (nb <= 0) return;
  const size_t beads = static_cast<size_t>(nb), segs = static_cast<size_t>(ns);
  node_position.reserve(3 * n * beads);
  node_velocity.reserve(3 * n * beads);
  node_mass.reserve(n * beads);
  segment_rest_length.reserve(n * segs);
  segment_tension.reserve(n * segs);
}

void TimeSeries::reserve_like(const TimeSeries& other) {
  auto like = [](auto mine, auto theirs) {
    for (size_t i = 0; i < mine.size(); ++i) mine[i]->reserve(theirs[i]->capacity());
  };
  like(scalar_series(*this), scalar_series(other));
  like(vector_series(*this), vector_series(other));
  like(ragged_series(*this), ragged_series(other));
  like(body_series(*this), body_series(other));
  segment_count.reserve(other.segment_count.capacity());
}

void TimeSeries::clear_samples() {
  for (std::vector<double>* v : scalar_series(*this)) v->clear();
  for (std::vector<double>* v : vector_series(*this)) v->clear();
  for (std::vector<double>* v : ragged_series(*this)) v->clear();
  for (std::vector<double>* v : body_series(*this)) v->clear();
  segment_count.clear();
}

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

}  // namespace tethersim
