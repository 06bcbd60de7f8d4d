#include "tethersim/io/run_writer.hpp"

#include <cmath>
#include <complex>
#include <cstring>
#include <vector>

#include "io/hdf5_io.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/version.hpp"

namespace tethersim {
namespace {

using namespace h5;

void write_events(hid_t file, const std::vector<Event>& events) {
  struct Row {
    double time;
    char kind[32];
    char detail[128];
  };
  std::vector<Row> rows(events.size());
  for (size_t i = 0; i < events.size(); ++i) {
    std::memset(&rows[i], 0, sizeof(Row));
    rows[i].time = events[i].time;
    std::strncpy(rows[i].kind, event_kind_name(events[i].kind), sizeof(rows[i].kind) - 1);
    std::strncpy(rows[i].detail, events[i].detail.c_str(), sizeof(rows[i].detail) - 1);
  }
  Handle kind_t(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(kind_t.get(), 32), "H5Tset_size");
  Handle detail_t(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(detail_t.get(), 128), "H5Tset_size");
  Handle row_t(H5Tcreate(H5T_COMPOUND, sizeof(Row)), H5Tclose, "H5Tcreate");
  check(H5Tinsert(row_t.get(), "time", HOFFSET(Row, time), H5T_NATIVE_DOUBLE), "H5Tinsert");
  check(H5Tinsert(row_t.get(), "kind", HOFFSET(Row, kind), kind_t.get()), "H5Tinsert");
  check(H5Tinsert(row_t.get(), "detail", HOFFSET(Row, detail), detail_t.get()), "H5Tinsert");
  const hsize_t n = rows.size();
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose, "H5Screate_simple");
  Handle ds(H5Dcreate2(file, "events", row_t.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose,
            "creating dataset events");
  if (n > 0) check(H5Dwrite(ds.get(), row_t.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, rows.data()), "H5Dwrite events");
  string_attribute(ds.get(), "units", "time: s; kind, detail: text");
}

void write_contents(hid_t file, const Case& c, const RunResult& r) {
  const TimeSeries& s = r.series;
  const hsize_t nt = s.samples();
  string_attribute(file, "tethersim_version", version());
  string_attribute(file, "case", c.toml);
  string_attribute(file, "case_name", c.name);
  string_attribute(file, "end_reason", end_reason_name(r.end_reason));
  number_attribute(file, "segments", static_cast<long long>(r.segments));

  dataset(file, "time", {nt}, s.time, "s");
  {
    Handle g = group(file, "platform");
    dataset(g.get(), "position", {nt, 3}, s.platform_position, "m");
    dataset(g.get(), "velocity", {nt, 3}, s.platform_velocity, "m/s");
    dataset(g.get(), "mass", {nt}, s.platform_mass, "kg");
  }
  {
    Handle g = group(file, "target");
    dataset(g.get(), "position", {nt, 3}, s.target_position, "m");
    dataset(g.get(), "velocity", {nt, 3}, s.target_velocity, "m/s");
  }
  {
    Handle g = group(file, "tether");
    dataset(g.get(), "tension_drum", {nt}, s.tension_drum, "N");
    dataset(g.get(), "tension_target", {nt}, s.tension_target, "N");
    dataset(g.get(), "deployed_length", {nt}, s.deployed_length, "m");
    dataset(g.get(), "delta_v", {nt}, s.delta_v, "m/s");
    if (!s.segment_rest_length.empty()) {
      // Beads are released and absorbed at the drum: nb and ns are the largest
      // counts, unused slots hold NaN, /tether/segments/count says how many live.
      const hsize_t nb = static_cast<hsize_t>(s.beads), ns = static_cast<hsize_t>(s.segments);
      Handle nodes = group(g.get(), "nodes");
      dataset(nodes.get(), "position", {nt, nb, 3}, s.padded(s.node_position, s.beads, 3, -1), "m");
      dataset(nodes.get(), "velocity", {nt, nb, 3}, s.padded(s.node_velocity, s.beads, 3, -1), "m/s");
      dataset(nodes.get(), "mass", {nt, nb}, s.padded(s.node_mass, s.beads, 1, -1), "kg");
      Handle seg = group(g.get(), "segments");
      dataset(seg.get(), "rest_length", {nt, ns}, s.padded(s.segment_rest_length, s.segments, 1, 0), "m");
      dataset(seg.get(), "tension", {nt, ns}, s.padded(s.segment_tension, s.segments, 1, 0), "N");
      std::vector<double> count(s.segment_count.begin(), s.segment_count.end());
      dataset(seg.get(), "count", {nt}, count, "-");
    }
  }
  {
    Handle g = group(file, "invariants");
    dataset(g.get(), "total_mass", {nt}, s.total_mass, "kg");
    dataset(g.get(), "momentum", {nt, 3}, s.momentum, "kg m/s");
  }
  {
    Handle g = group(file, "drum");
    dataset(g.get(), "angle", {nt}, s.drum_angle, "rad");
    dataset(g.get(), "rate", {nt}, s.drum_rate, "rad/s");
  }
  {
    Handle g = group(file, "motor");
    dataset(g.get(), "current", {nt}, s.motor_current, "A");
    dataset(g.get(), "voltage", {nt}, s.motor_voltage, "V");
  }
  {
    Handle g = group(file, "controller");
    dataset(g.get(), "tension_ref", {nt}, s.tension_ref, "N");
  }
  {
    Handle g = group(file, "sensors");
    dataset(g.get(), "tension", {nt}, s.measured_tension, "N");
    dataset(g.get(), "delta_v", {nt}, s.measured_delta_v, "m/s");
    dataset(g.get(), "paid_out", {nt}, s.measured_paid_out, "m");
  }
  write_events(file, r.events);
  {
    Handle g = group(file, "solver");
    const SolverCounters& k = r.counters;
    number_attribute(g.get(), "steps", static_cast<long long>(k.steps));
    number_attribute(g.get(), "residual_evals", static_cast<long long>(k.residual_evals));
    number_attribute(g.get(), "jacobian_evals", static_cast<long long>(k.jacobian_evals));
    number_attribute(g.get(), "nonlinear_iters", static_cast<long long>(k.nonlinear_iters));
    number_attribute(g.get(), "nonlinear_conv_fails", static_cast<long long>(k.nonlinear_conv_fails));
    number_attribute(g.get(), "error_test_fails", static_cast<long long>(k.error_test_fails));
    number_attribute(g.get(), "linear_setups", static_cast<long long>(k.linear_setups));
    number_attribute(g.get(), "root_evals", static_cast<long long>(k.root_evals));
    number_attribute(g.get(), "reinits", static_cast<long long>(k.reinits));
    number_attribute(g.get(), "wall_time_s", r.wall_time_s);
    string_attribute(g.get(), "units", "counts; wall_time_s in s");
  }
}

}  // namespace

void write_run_group(long long loc, const Case& c, const RunResult& r) { write_contents(static_cast<hid_t>(loc), c, r); }

void write_run_file(const std::string& path, const Case& c, const RunResult& r, const std::atomic<bool>* cancel) {
  h5::write_atomically(path, cancel, [&](hid_t file) { write_contents(file, c, r); });
}

void write_bode_file(const std::string& path, const Case& c, const std::vector<std::vector<Rational>>& W,
                     const std::atomic<bool>* cancel) {
  constexpr int kPoints = 400;
  constexpr double kLogMin = -3.0, kLogMax = 5.0;  // 1e-3 .. 1e5 rad/s
  std::vector<double> w(kPoints), mag(kPoints * 4), phase(kPoints * 4);
  double prev[4] = {0, 0, 0, 0};
  for (int k = 0; k < kPoints; ++k) {
    w[static_cast<size_t>(k)] = std::pow(10.0, kLogMin + (kLogMax - kLogMin) * k / (kPoints - 1));
    for (int e = 0; e < 4; ++e) {
      const std::complex<double> v = W[static_cast<size_t>(e / 2)][static_cast<size_t>(e % 2)](
          std::complex<double>(0.0, w[static_cast<size_t>(k)]));
      double ph = std::arg(v) * 180.0 / 3.14159265358979323846;
      if (k > 0)  // unwrap
        while (ph - prev[e] > 180.0) ph -= 360.0;
      if (k > 0)
        while (ph - prev[e] < -180.0) ph += 360.0;
      prev[e] = ph;
      mag[static_cast<size_t>(4 * k + e)] = std::abs(v);
      phase[static_cast<size_t>(4 * k + e)] = ph;
    }
  }
  h5::write_atomically(path, cancel, [&](hid_t file) {
    using namespace h5;
    string_attribute(file, "tethersim_version", version());
    string_attribute(file, "case", c.toml);
    string_attribute(file, "case_name", c.name);
    string_attribute(file, "description", "W(s) = C (sI - A)^-1 B of paper eq. 11-12; u = [F, U_s], y = [delta_v, F_T]");
    const hsize_t n = kPoints;
    dataset(file, "frequency", {n}, w, "rad/s");
    dataset(file, "magnitude", {n, 2, 2}, mag, "W11 (m/s)/N; W12 (m/s)/V; W21 N/N; W22 N/V");
    dataset(file, "phase", {n, 2, 2}, phase, "deg");
  });
}

}  // namespace tethersim
