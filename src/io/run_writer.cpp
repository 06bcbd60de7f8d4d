#include "tethersim/io/run_writer.hpp"
#include "tethersim/io/summary.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <condition_variable>
#include <deque>
#include <exception>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <thread>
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

void write_solver(hid_t loc, const SolverCounters& k, double wall_time_s) {
  Handle g = group(loc, "solver");
  for (const SolverCounterField& f : kSolverCounterFields)
    number_attribute(g.get(), f.name, static_cast<long long>(k.*f.member));
  number_attribute(g.get(), "wall_time_s", wall_time_s);
  string_attribute(g.get(), "units", "counts; wall_time_s in s");
}

/// The time series of a run under an HDF5 location, appended block by block
/// (series_datasets of each block, in its order and under its names). Their
/// chunks go to `chunks`, to be deflated and written by whoever works on it.
struct SeriesLayout {
  explicit SeriesLayout(hid_t loc) : loc(loc) {}

  void append(const TimeSeries& block) {
    const std::vector<SeriesDataset> v = series_datasets(block);
    if (datasets.empty()) create(v);
    if (v.size() != datasets.size()) throw RunError("HDF5: a block of the time series has other datasets");
    for (size_t i = 0; i < v.size(); ++i) {
      const std::vector<hsize_t> dims(v[i].shape.begin(), v[i].shape.end());
      datasets[i]->append(dims, v[i].values());
    }
  }

  /// Queues the chunks not yet full and closes the queue.
  void flush() {
    for (auto& d : datasets) d->flush();
    chunks.close();
  }

  /// Everything appended, in the file, deflated on `threads` threads.
  void write_all(int threads) {
    flush();
    chunks.work_on_threads(threads);
  }

  void create(const std::vector<SeriesDataset>& v) {
    std::lock_guard<std::recursive_mutex> lock(chunks.hdf5_lock());
    // Groups first, in the order a reader expects them, then every series.
    for (const char* g : {"platform", "target", "tether", "invariants", "drum", "motor", "controller", "sensors"}) {
      Handle created = group(loc, g);
    }
    for (const SeriesDataset& d : v) {
      const std::vector<hsize_t> row(d.shape.begin() + 1, d.shape.end());
      // The padded per-bead and per-segment slots a tether does not use hold NaN.
      const double fill = row.empty() ? 0.0 : std::numeric_limits<double>::quiet_NaN();
      const size_t slash = d.path.rfind('/');
      std::optional<Handle> parent;  // the dataset's group, when it is not loc
      if (slash != std::string::npos) {
        const std::string dir = d.path.substr(0, slash);
        if (!exists(loc, dir)) {
          Handle created = group(loc, dir.c_str());
        }
        parent.emplace(H5Gopen2(loc, dir.c_str(), H5P_DEFAULT), H5Gclose, "opening " + dir);
      }
      const std::string name = slash == std::string::npos ? d.path : d.path.substr(slash + 1);
      datasets.push_back(std::make_unique<GrowingDataset>(parent ? parent->get() : loc, name.c_str(), row,
                                                          d.shape[0], d.unit, fill, chunks));
    }
  }

  hid_t loc;
  ChunkQueue chunks;  ///< before the datasets, which use it to the end
  std::vector<std::unique_ptr<GrowingDataset>> datasets;
};

/// Everything of a run file but its time series.
void write_summary(hid_t loc, const Case& c, const RunResult& r) {
  string_attribute(loc, "tethersim_version", version());
  string_attribute(loc, "case", c.toml);
  string_attribute(loc, "case_name", c.name);
  string_attribute(loc, "end_reason", end_reason_name(r.end_reason));
  number_attribute(loc, "segments", static_cast<long long>(r.segments));
  write_events(loc, r.events);
  write_solver(loc, r.counters, r.wall_time_s);
  // The run summary's numbers, one scalar dataset each (NaN where unset).
  Handle m = group(loc, "metrics");
  for (const RunMetricField& f : run_metric_fields())
    dataset(m.get(), f.name, {}, {f.get(r).value_or(std::numeric_limits<double>::quiet_NaN())}, f.unit);
}

}  // namespace

std::vector<SeriesDataset> series_datasets(const RunResult& r) { return series_datasets(r.series); }

std::vector<SeriesDataset> series_datasets(const TimeSeries& s) {
  const size_t nt = s.samples();
  std::vector<SeriesDataset> v;
  auto view = [&](const std::string& path, std::vector<size_t> shape, const std::vector<double>& data, const char* unit) {
    v.push_back({path, std::move(shape), &data, {}, unit});
  };
  auto own = [&](const char* path, std::vector<size_t> shape, std::vector<double> data, const char* unit) {
    v.push_back({path, std::move(shape), nullptr, std::move(data), unit});
  };
  view("time", {nt}, s.time, "s");
  view("platform/position", {nt, 3}, s.platform_position, "m");
  view("platform/velocity", {nt, 3}, s.platform_velocity, "m/s");
  view("platform/mass", {nt}, s.platform_mass, "kg");
  view("target/position", {nt, 3}, s.target_position, "m");
  view("target/velocity", {nt, 3}, s.target_velocity, "m/s");
  view("tether/tension_drum", {nt}, s.tension_drum, "N");
  view("tether/tension_target", {nt}, s.tension_target, "N");
  view("tether/deployed_length", {nt}, s.deployed_length, "m");
  view("tether/delta_v", {nt}, s.delta_v, "m/s");
  if (!s.segment_rest_length.empty()) {
    // Beads are released and absorbed at the drum: nb and ns are the largest
    // counts, unused slots hold NaN, tether/segments/count says how many live.
    const size_t nb = static_cast<size_t>(s.beads), ns = static_cast<size_t>(s.segments);
    own("tether/nodes/position", {nt, nb, 3}, s.padded(s.node_position, s.beads, 3, -1), "m");
    own("tether/nodes/velocity", {nt, nb, 3}, s.padded(s.node_velocity, s.beads, 3, -1), "m/s");
    own("tether/nodes/mass", {nt, nb}, s.padded(s.node_mass, s.beads, 1, -1), "kg");
    own("tether/segments/rest_length", {nt, ns}, s.padded(s.segment_rest_length, s.segments, 1, 0), "m");
    own("tether/segments/tension", {nt, ns}, s.padded(s.segment_tension, s.segments, 1, 0), "N");
    own("tether/segments/count", {nt}, std::vector<double>(s.segment_count.begin(), s.segment_count.end()), "-");
  }
  for (size_t b = 0; b < 2; ++b) {
    const BodySeries& bs = s.body[b];
    if (bs.attitude.empty()) continue;
    const std::string g = b == 0 ? "platform/" : "target/";
    view(g + "attitude", {nt, 4}, bs.attitude, "-");
    view(g + "angular_velocity", {nt, 3}, bs.angular_velocity, "rad/s");
    view(g + "attachment_angle", {nt}, bs.attachment_angle, "rad");
    view(g + "attachment_position", {nt, 3}, bs.attachment_position, "m");
    view(g + "attachment_velocity", {nt, 3}, bs.attachment_velocity, "m/s");
    view(g + "body_axes", {nt, 3, 3}, bs.body_axes, "-");
  }
  if (!s.angular_momentum.empty()) view("invariants/angular_momentum", {nt, 3}, s.angular_momentum, "kg m^2/s");
  view("invariants/total_mass", {nt}, s.total_mass, "kg");
  view("invariants/momentum", {nt, 3}, s.momentum, "kg m/s");
  view("drum/angle", {nt}, s.drum_angle, "rad");
  view("drum/rate", {nt}, s.drum_rate, "rad/s");
  view("motor/current", {nt}, s.motor_current, "A");
  view("motor/voltage", {nt}, s.motor_voltage, "V");
  view("controller/tension_ref", {nt}, s.tension_ref, "N");
  view("sensors/tension", {nt}, s.measured_tension, "N");
  view("sensors/delta_v", {nt}, s.measured_delta_v, "m/s");
  view("sensors/paid_out", {nt}, s.measured_paid_out, "m");
  return v;
}

void write_run_group(long long loc, const Case& c, const RunResult& r, int threads) {
  SeriesLayout series(static_cast<hid_t>(loc));
  series.append(r.series);
  series.write_all(threads);
  write_summary(static_cast<hid_t>(loc), c, r);
}

/// The writer's thread: the series blocks are written into the image on a
/// thread of their own while the run goes on, and their chunks deflated
/// there; at the end the caller's thread shares the deflating. Every HDF5
/// call while the thread runs holds the chunk queue's HDF5 lock.
struct RunFileWriter::Impl {
  Impl(std::string p, const std::atomic<bool>* c, double expected_values)
      : path(std::move(p)), cancel(c), file(increment(expected_values)), series(file.get()),
        thread([this] { write_blocks(); }) {}

  ~Impl() { stop(true); }

  /// The core driver clears every byte it grows by: 4 MiB of page faults for
  /// a file of a few hundred KiB is a tenth of a short run's process. The
  /// image is allocated before the run (a large block, so it grows by
  /// remapping rather than copying).
  static size_t increment(double expected_values) {
    constexpr size_t kMin = 64u << 10, kMax = h5::CoreFile::kDefaultIncrement;
    constexpr double kDeflateRatio = 4.0;  // raw / compressed, 4-6 measured on run files
    if (!(expected_values > 0.0)) return kMax;
    const double want = std::min(expected_values * sizeof(double) / kDeflateRatio, static_cast<double>(kMax));
    return std::clamp((static_cast<size_t>(want) + kMin - 1) / kMin * kMin, kMin, kMax);
  }

  /// Queues a block for the thread, unless the blocks it has not written
  /// yet hold kQueueValues already: then the run waits. The run goes on
  /// filling storage the thread has emptied.
  void hand_over(TimeSeries& block) {
    const double values = stored_values(block);
    std::unique_lock<std::mutex> lock(mutex);
    idle.wait(lock, [&] { return queued.empty() || queued_values + values <= kQueueValues || error; });
    if (error) std::rethrow_exception(error);
    TimeSeries storage;
    if (!spare.empty()) {
      storage = std::move(spare.back());
      spare.pop_back();
    } else {
      storage.reserve_like(block);
    }
    const int beads = block.beads, segments = block.segments;
    std::swap(storage, block);
    block.beads = beads;  // the run's largest counts so far stay with the run
    block.segments = segments;
    queued.push_back(std::move(storage));
    queued_values += values;
    lock.unlock();
    wake.notify_one();
  }

  /// Lets the thread write what is queued and the chunks not yet full,
  /// deflates with it, and ends it; rethrows its failure.
  void drain() {
    {
      std::lock_guard<std::mutex> lock(mutex);
      ending = true;
    }
    wake.notify_one();
    std::exception_ptr mine;
    try {
      series.chunks.work_until_closed();
    } catch (...) {
      mine = std::current_exception();
    }
    stop(false);
    if (mine) std::rethrow_exception(mine);
    if (error) std::rethrow_exception(error);
  }

  /// Ends the thread; `abandon`: without writing what is left.
  void stop(bool abandon) {
    if (!thread.joinable()) return;
    {
      std::lock_guard<std::mutex> lock(mutex);
      ending = true;
      abandoned = abandon;
    }
    wake.notify_one();
    thread.join();
  }

  /// The thread: writes the queued blocks in order, deflating their chunks,
  /// until told to end; then the chunks not yet full, with the caller.
  void write_blocks() {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // HDF5's error stack is per thread
    try {
      std::unique_lock<std::mutex> lock(mutex);
      while (true) {
        wake.wait(lock, [&] { return !queued.empty() || ending; });
        if (abandoned || error) break;
        if (queued.empty()) {
          lock.unlock();
          series.write_all(1);  // with the caller, who works on the same chunks
          return;
        }
        TimeSeries block = std::move(queued.front());
        queued.pop_front();
        lock.unlock();
        series.append(block);
        series.chunks.work_queued();
        const double values = stored_values(block);
        block.clear_samples();
        lock.lock();
        queued_values -= values;
        spare.push_back(std::move(block));
        idle.notify_one();
      }
    } catch (const std::bad_alloc&) {
      fail(std::make_exception_ptr(RunError("out of memory writing the run file's time series")));
    } catch (...) {
      fail(std::current_exception());
    }
    series.chunks.close();  // the caller waits for it
  }

  void fail(std::exception_ptr e) {
    std::lock_guard<std::mutex> lock(mutex);
    error = std::move(e);
    idle.notify_one();
  }

  /// The values a block holds: the sample's scalars and vectors (31) and the ragged series.
  static double stored_values(const TimeSeries& s) {
    return static_cast<double>(s.samples()) * stored_values_per_sample(false, 1) +
           static_cast<double>(s.node_position.size() + s.node_velocity.size() + s.node_mass.size() +
                               s.segment_rest_length.size() + s.segment_tension.size());
  }

  /// Values the unwritten blocks may hold before the run waits: 8 MiB of doubles.
  static constexpr double kQueueValues = 1 << 20;

  std::string path;
  const std::atomic<bool>* cancel;
  h5::CoreFile file;
  SeriesLayout series;
  std::mutex mutex;
  std::condition_variable wake, idle;
  std::deque<TimeSeries> queued;   ///< blocks the thread has not written, oldest first
  double queued_values = 0.0;      ///< the values they hold
  std::vector<TimeSeries> spare;   ///< emptied blocks, their storage kept for the run
  bool ending = false;
  bool abandoned = false;
  std::exception_ptr error;  ///< the thread's failure, rethrown to the run
  std::thread thread;        ///< last: it starts once everything above exists
};

RunFileWriter::RunFileWriter(std::string path, const std::atomic<bool>* cancel, double expected_values)
    : impl_(std::make_unique<Impl>(std::move(path), cancel, expected_values)) {}

RunFileWriter::~RunFileWriter() = default;

void RunFileWriter::append(TimeSeries& block) { impl_->hand_over(block); }

double RunFileWriter::block_values(double expected_values) {
  // At most half the default block: two in flight hold what one did. A run
  // in 8 blocks rather than 32: each block has an overhead (peak memory and
  // timings measured: docs/benchmarks.md, process and output).
  constexpr double kMin = 1 << 14, kMax = kSinkBlockValues / 2, kBlocksPerRun = 8.0;
  if (!(expected_values > 0.0)) return kMax;
  return std::clamp(expected_values / kBlocksPerRun, kMin, kMax);
}

void RunFileWriter::finish(const Case& c, const RunResult& r) {
  try {
    if (r.series.samples() > 0) {
      TimeSeries rest = r.series;
      impl_->hand_over(rest);
    }
    impl_->drain();
    write_summary(impl_->file.get(), c, r);
    impl_->file.commit(impl_->path, impl_->cancel);
  } catch (const std::bad_alloc&) {
    throw RunError("out of memory writing the run file");
  }
}

void write_run_file(const std::string& path, const Case& c, const RunResult& r, const std::atomic<bool>* cancel) {
  h5::write_atomically(path, cancel, [&](hid_t file) { write_run_group(file, c, r); });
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
