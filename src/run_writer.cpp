#include "tethersim/run_writer.hpp"

#include <hdf5.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstdint>

#include <cmath>
#include <complex>
#include <cstring>
#include <filesystem>
#include <limits>
#include <vector>

#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace {

/// Closes an HDF5 handle when it goes out of scope.
class Handle {
 public:
  Handle(hid_t id, herr_t (*close)(hid_t), const std::string& what) : id_(id), close_(close) {
    if (id_ < 0) throw RunError("HDF5: " + what + " failed");
  }
  ~Handle() {
    if (id_ >= 0) close_(id_);
  }
  Handle(const Handle&) = delete;
  Handle& operator=(const Handle&) = delete;
  hid_t get() const { return id_; }
  void close() {
    if (id_ >= 0 && close_(id_) < 0) {
      id_ = -1;
      throw RunError("HDF5: closing a handle failed");
    }
    id_ = -1;
  }

 private:
  hid_t id_;
  herr_t (*close_)(hid_t);
};

void check(herr_t e, const std::string& what) {
  if (e < 0) throw RunError("HDF5: " + what + " failed");
}

void string_attribute(hid_t obj, const char* name, const std::string& value) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(type.get(), std::max<size_t>(1, value.size())), "H5Tset_size");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset");
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "H5Screate");
  Handle attr(H5Acreate2(obj, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("creating attribute ") + name);
  check(H5Awrite(attr.get(), type.get(), value.empty() ? "" : value.data()), "H5Awrite");
}

template <typename T>
void number_attribute(hid_t obj, const char* name, T value) {
  const hid_t type = std::is_integral<T>::value ? H5T_NATIVE_LLONG : H5T_NATIVE_DOUBLE;
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "H5Screate");
  Handle attr(H5Acreate2(obj, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("creating attribute ") + name);
  if constexpr (std::is_integral<T>::value) {
    const long long v = value;
    check(H5Awrite(attr.get(), type, &v), "H5Awrite");
  } else {
    const double v = value;
    check(H5Awrite(attr.get(), type, &v), "H5Awrite");
  }
}

Handle group(hid_t parent, const char* name) {
  return Handle(H5Gcreate2(parent, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                std::string("creating group ") + name);
}

/// A double dataset of shape dims with its units attribute.
void dataset(hid_t parent, const char* name, const std::vector<hsize_t>& dims, const std::vector<double>& data,
             const std::string& units) {
  hsize_t n = 1;
  for (hsize_t d : dims) n *= d;
  if (n != data.size()) throw RunError(std::string("HDF5: dataset ") + name + " has the wrong size");
  Handle space(H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr), H5Sclose, "H5Screate_simple");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate");
  if (n > 4096 && dims[0] > 1) {
    std::vector<hsize_t> chunk = dims;
    chunk[0] = std::max<hsize_t>(1, std::min<hsize_t>(dims[0], (1u << 16) / std::max<hsize_t>(1, n / dims[0])));
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk");
    check(H5Pset_deflate(dcpl.get(), 4), "H5Pset_deflate");
  }
  Handle ds(H5Dcreate2(parent, name, H5T_NATIVE_DOUBLE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
            H5Dclose, std::string("creating dataset ") + name);
  if (n > 0) check(H5Dwrite(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), "H5Dwrite");
  string_attribute(ds.get(), "units", units);
}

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
    std::strncpy(rows[i].kind, events[i].kind.c_str(), sizeof(rows[i].kind) - 1);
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
  string_attribute(file, "tethersim_version", TETHERSIM_VERSION);
  string_attribute(file, "case", c.toml);
  string_attribute(file, "case_name", c.name);
  string_attribute(file, "end_reason", r.end_reason);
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

/// Longest file name the directory's file system takes.
size_t name_max(const fs::path& dir) {
  errno = 0;
  const long n = ::pathconf(dir.c_str(), _PC_NAME_MAX);
  return n > 0 ? static_cast<size_t>(n) : static_cast<size_t>(NAME_MAX);
}

fs::path directory_of(const fs::path& p) { return p.has_parent_path() ? p.parent_path() : fs::path("."); }

/// ".NAME.tmp-XXXXXX" beside the target, the name cut so the whole fits the
/// file system's name limit.
std::string temp_template(const fs::path& target) {
  constexpr size_t kSuffix = 12;  // "." + ".tmp-XXXXXX"
  const std::string name = target.filename().string();
  const size_t room = name_max(directory_of(target)) - kSuffix;
  return (directory_of(target) / ("." + name.substr(0, std::min(name.size(), room)) + ".tmp-XXXXXX")).string();
}

}  // namespace

void check_output_path(const std::string& path, const std::vector<std::string>& inputs) {
  if (path.empty()) throw InputError("-o: empty output path (expected a file path ending in .h5)");
  const std::string shown = "-o '" + printable(path) + "'";
  if (path.size() >= PATH_MAX)
    throw InputError(shown + ": the path is " + std::to_string(path.size()) + " bytes, longer than the limit of " +
                     std::to_string(PATH_MAX - 1));
  const fs::path p(path);
  const std::string name = p.filename().string();
  if (name.empty() || name == "." || name == "..") throw InputError(shown + ": is a directory (expected a file path)");
  const fs::path dir = directory_of(p);
  struct stat ds {};
  if (::stat(dir.c_str(), &ds) != 0) {
    if (errno == ENOENT) throw InputError(shown + ": directory '" + printable(dir.string()) + "' does not exist");
    if (errno == ENOTDIR)
      throw InputError(shown + ": '" + printable(dir.string()) + "' is not a directory (a part of it is a file)");
    throw InputError(shown + ": directory '" + printable(dir.string()) + "': " + std::strerror(errno));
  }
  if (!S_ISDIR(ds.st_mode)) throw InputError(shown + ": '" + printable(dir.string()) + "' is not a directory");
  if (::access(dir.c_str(), W_OK) != 0)
    throw InputError(shown + ": directory '" + printable(dir.string()) + "' is not writable");
  const size_t limit = name_max(dir);
  if (name.size() > limit)
    throw InputError(shown + ": the file name is " + std::to_string(name.size()) +
                     " bytes, longer than the file system's limit of " + std::to_string(limit));
  struct stat st {};
  if (::lstat(path.c_str(), &st) == 0) {
    if (S_ISDIR(st.st_mode)) throw InputError(shown + ": is a directory (expected a file path)");
    // Only a regular file is ever replaced: never a device node, a FIFO, a
    // socket, or what a symbolic link points to.
    if (!S_ISREG(st.st_mode))
      throw InputError(shown + ": exists and is not a regular file (" +
                       (S_ISLNK(st.st_mode) ? "a symbolic link" : S_ISFIFO(st.st_mode) ? "a FIFO"
                        : S_ISSOCK(st.st_mode) ? "a socket" : "a device node") +
                       "); refusing to replace it");
    for (const std::string& in : inputs) {
      struct stat si {};
      if (::stat(in.c_str(), &si) == 0 && si.st_dev == st.st_dev && si.st_ino == st.st_ino)
        throw InputError(shown + ": is the input file '" + printable(in) + "' itself; refusing to overwrite it");
    }
  } else if (errno != ENOENT) {
    throw InputError(shown + ": " + std::strerror(errno));
  }
}

namespace {

/// Writes all of `data` to fd, or throws with the system's reason.
void write_all(int fd, const char* data, size_t n, const std::string& what) {
  while (n > 0) {
    const ssize_t w = ::write(fd, data, n);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) throw RunError("writing " + what + ": " + std::strerror(errno));
    data += w;
    n -= static_cast<size_t>(w);
  }
}

/// Removes a temporary file when it goes out of scope unless released.
struct TempFile {
  std::string path;
  int fd = -1;
  ~TempFile() {
    if (fd >= 0) ::close(fd);
    if (!path.empty()) ::unlink(path.c_str());
  }
};

/// Builds an HDF5 file through `contents` in memory (HDF5's core driver:
/// HDF5 itself never touches the disk, so a full disk cannot leave it with an
/// open file it fails to close at exit), writes the image to a temporary file
/// beside `path`, syncs it and renames it over `path`, unless `cancel` became
/// true meanwhile. Every failure removes the temporary file and leaves `path`
/// as it was.
template <typename Contents>
void write_atomically(const std::string& path, const std::atomic<bool>* cancel, Contents contents) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions, not stderr noise
  std::vector<char> image;
  {
    constexpr size_t kIncrement = 4u << 20;  // the in-memory file grows 4 MiB at a time
    Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate");
    check(H5Pset_fapl_core(fapl.get(), kIncrement, 0), "H5Pset_fapl_core");
    const std::string mem_name = "tethersim-" + std::to_string(::getpid()) + "-" +
                                 std::to_string(reinterpret_cast<uintptr_t>(&image));
    Handle file(H5Fcreate(mem_name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose,
                "creating the in-memory file");
    contents(file.get());
    check(H5Fflush(file.get(), H5F_SCOPE_GLOBAL), "H5Fflush");
    const ssize_t n = H5Fget_file_image(file.get(), nullptr, 0);
    if (n < 0) throw RunError("HDF5: H5Fget_file_image failed");
    image.resize(static_cast<size_t>(n));
    if (H5Fget_file_image(file.get(), image.data(), image.size()) != n)
      throw RunError("HDF5: H5Fget_file_image failed");
    file.close();
  }
  const fs::path target(path);
  TempFile tmp;
  std::string tmpl = temp_template(target);
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  tmp.fd = ::mkstemp(name.data());
  if (tmp.fd < 0)
    throw RunError("cannot create a temporary file in '" + directory_of(target).string() + "': " +
                   std::strerror(errno));
  tmp.path = name.data();
  // mkstemp creates the file 0600; give it the mode a plain create would.
  ::fchmod(tmp.fd, 0666 & ~process_umask());
  const std::string what = "'" + printable(tmp.path) + "' for '" + printable(path) + "'";
  write_all(tmp.fd, image.data(), image.size(), what);
  if (::fsync(tmp.fd) != 0) throw RunError("writing " + what + ": " + std::strerror(errno));
  const int fd = tmp.fd;
  tmp.fd = -1;
  if (::close(fd) != 0) throw RunError("writing " + what + ": " + std::strerror(errno));
  if (cancel && cancel->load()) throw RunError("interrupted while writing '" + printable(path) + "'; nothing written");
  if (::rename(tmp.path.c_str(), path.c_str()) != 0)
    throw RunError("cannot rename '" + printable(tmp.path) + "' to '" + printable(path) + "': " + std::strerror(errno));
  tmp.path.clear();
}

}  // namespace

void write_run_file(const std::string& path, const Case& c, const RunResult& r, const std::atomic<bool>* cancel) {
  write_atomically(path, cancel, [&](hid_t file) { write_contents(file, c, r); });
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
  write_atomically(path, cancel, [&](hid_t file) {
    string_attribute(file, "tethersim_version", TETHERSIM_VERSION);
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
