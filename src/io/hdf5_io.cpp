#include "io/hdf5_io.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <climits>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <system_error>
#include <thread>

#include <zlib.h>

#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/text.hpp"

namespace fs = std::filesystem;

namespace tethersim {
namespace h5 {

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

namespace {
template <typename T>
void scalar_attribute(hid_t obj, const char* name, hid_t type, T v) {
  Handle space(H5Screate(H5S_SCALAR), H5Sclose, "H5Screate");
  Handle attr(H5Acreate2(obj, name, type, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("creating attribute ") + name);
  check(H5Awrite(attr.get(), type, &v), "H5Awrite");
}
}  // namespace

void number_attribute(hid_t obj, const char* name, long long value) {
  scalar_attribute(obj, name, H5T_NATIVE_LLONG, value);
}
void number_attribute(hid_t obj, const char* name, double value) {
  scalar_attribute(obj, name, H5T_NATIVE_DOUBLE, value);
}

Handle group(hid_t parent, const char* name) {
  return Handle(H5Gcreate2(parent, name, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose,
                std::string("creating group ") + name);
}

namespace {

/// zlib level of every chunked dataset: level 1 deflates the run files'
/// doubles to within 1 % of level 4's size, in less time (measured: README,
/// "Benchmarks", process and output).
constexpr unsigned kDeflateLevel = 1;

/// Rows of a chunk: at most 64 Ki values (512 KiB of doubles) and no more
/// than `rows`, since a chunk is allocated and compressed whole.
hsize_t chunk_rows(hsize_t rows, hsize_t values_per_row) {
  return std::max<hsize_t>(1, std::min<hsize_t>(rows, (1u << 16) / std::max<hsize_t>(1, values_per_row)));
}

}  // namespace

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
    chunk[0] = chunk_rows(dims[0], n / dims[0]);
    check(H5Pset_chunk(dcpl.get(), static_cast<int>(chunk.size()), chunk.data()), "H5Pset_chunk");
    check(H5Pset_deflate(dcpl.get(), kDeflateLevel), "H5Pset_deflate");
  }
  Handle ds(H5Dcreate2(parent, name, H5T_NATIVE_DOUBLE, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
            H5Dclose, std::string("creating dataset ") + name);
  if (n > 0) check(H5Dwrite(ds.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), "H5Dwrite");
  string_attribute(ds.get(), "units", units);
}

void int_dataset(hid_t parent, const char* name, const std::vector<long long>& data, const std::string& units) {
  const hsize_t n = data.size();
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose, "H5Screate_simple");
  Handle ds(H5Dcreate2(parent, name, H5T_NATIVE_LLONG, space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT),
            H5Dclose, std::string("creating dataset ") + name);
  if (n > 0) check(H5Dwrite(ds.get(), H5T_NATIVE_LLONG, H5S_ALL, H5S_ALL, H5P_DEFAULT, data.data()), "H5Dwrite");
  string_attribute(ds.get(), "units", units);
}

void string_dataset(hid_t parent, const char* name, const std::vector<std::string>& data) {
  size_t width = 1;
  for (const std::string& s : data) width = std::max(width, s.size());
  std::vector<char> buf(data.size() * width, '\0');
  for (size_t i = 0; i < data.size(); ++i) std::memcpy(buf.data() + i * width, data[i].data(), data[i].size());
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(type.get(), width), "H5Tset_size");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset");
  const hsize_t n = data.size();
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose, "H5Screate_simple");
  Handle ds(H5Dcreate2(parent, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose,
            std::string("creating dataset ") + name);
  if (n > 0) check(H5Dwrite(ds.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "H5Dwrite");
}

Handle open_read(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // Refused before anything opens it: a FIFO would block open() until a
  // writer comes, a device node would be read as a file.
  check_input_regular_file(path, "file");
  const hid_t id = H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  if (id < 0)
    throw InputError("'" + printable(path) + "': not a readable HDF5 file (truncated, damaged or another format)");
  return Handle(id, H5Fclose, "opening '" + printable(path) + "'");
}

bool exists(hid_t loc, const std::string& path) {
  // Each link of the path must exist before the next is asked about.
  size_t pos = 0;
  while (true) {
    pos = path.find('/', pos + 1);
    const std::string part = path.substr(0, pos);
    if (H5Lexists(loc, part.c_str(), H5P_DEFAULT) <= 0) return false;
    if (pos == std::string::npos) return true;
  }
}

namespace {
template <typename T>
std::vector<T> read_1d(hid_t loc, const std::string& path, hid_t type) {
  Handle ds(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + path);
  Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) throw RunError("HDF5: the size of " + path + " is unreadable");
  std::vector<T> v(static_cast<size_t>(n));
  if (n > 0) check(H5Dread(ds.get(), type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), "reading " + path);
  return v;
}
}  // namespace

std::vector<double> read_doubles(hid_t loc, const std::string& path) {
  return read_1d<double>(loc, path, H5T_NATIVE_DOUBLE);
}

std::vector<hsize_t> dataset_dims(hid_t loc, const std::string& path) {
  Handle ds(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + path);
  Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
  const int rank = H5Sget_simple_extent_ndims(space.get());
  if (rank < 0) throw RunError("HDF5: the shape of " + path + " is unreadable");
  std::vector<hsize_t> d(static_cast<size_t>(rank));
  if (rank > 0) H5Sget_simple_extent_dims(space.get(), d.data(), nullptr);
  return d;
}

std::vector<long long> read_ints(hid_t loc, const std::string& path) {
  return read_1d<long long>(loc, path, H5T_NATIVE_LLONG);
}

std::vector<std::string> read_strings(hid_t loc, const std::string& path) {
  Handle ds(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + path);
  Handle ftype(H5Dget_type(ds.get()), H5Tclose, "H5Dget_type");
  if (H5Tget_class(ftype.get()) != H5T_STRING || H5Tis_variable_str(ftype.get()) > 0)
    throw RunError("HDF5: " + path + " is not a fixed-length string dataset");
  const size_t width = H5Tget_size(ftype.get());
  Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
  const hssize_t n = H5Sget_simple_extent_npoints(space.get());
  if (n < 0) throw RunError("HDF5: the size of " + path + " is unreadable");
  std::vector<char> buf(static_cast<size_t>(n) * width);
  Handle mtype(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(mtype.get(), width), "H5Tset_size");
  check(H5Tset_cset(mtype.get(), H5Tget_cset(ftype.get())), "H5Tset_cset");
  if (n > 0) check(H5Dread(ds.get(), mtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()), "reading " + path);
  std::vector<std::string> out(static_cast<size_t>(n));
  for (size_t i = 0; i < out.size(); ++i) {
    const char* p = buf.data() + i * width;
    out[i].assign(p, strnlen(p, width));
  }
  return out;
}

long long read_int_attribute(hid_t loc, const std::string& obj, const char* name) {
  Handle attr(H5Aopen_by_name(loc, obj.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("opening attribute ") + name);
  long long v = 0;
  check(H5Aread(attr.get(), H5T_NATIVE_LLONG, &v), std::string("reading attribute ") + name);
  return v;
}

std::string read_string_attribute(hid_t loc, const std::string& obj, const char* name) {
  Handle attr(H5Aopen_by_name(loc, obj.c_str(), name, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
              std::string("opening attribute ") + name);
  Handle ftype(H5Aget_type(attr.get()), H5Tclose, "H5Aget_type");
  const size_t width = H5Tget_size(ftype.get());
  std::vector<char> buf(width + 1, '\0');
  Handle mtype(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(mtype.get(), width), "H5Tset_size");
  check(H5Tset_cset(mtype.get(), H5Tget_cset(ftype.get())), "H5Tset_cset");
  check(H5Aread(attr.get(), mtype.get(), buf.data()), std::string("reading attribute ") + name);
  return std::string(buf.data(), strnlen(buf.data(), width));
}

namespace {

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
}  // namespace h5

void prepare_hdf5() { H5dont_atexit(); }

void check_output_path(const std::string& path, const std::vector<std::string>& inputs) {
  using namespace h5;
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
  // By name too: an input not written yet (the run file beside its sidecar)
  // or named through another path.
  std::error_code ec;
  const fs::path self = fs::weakly_canonical(fs::absolute(p, ec), ec);
  for (const std::string& in : inputs) {
    if (in.empty()) continue;
    std::error_code ei;
    const fs::path other = fs::weakly_canonical(fs::absolute(in, ei), ei);
    if (!ec && !ei && self == other)
      throw InputError(shown + ": is the name of the input or output '" + printable(in) +
                       "' itself; refusing to overwrite it");
  }
}

namespace h5 {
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

}  // namespace

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  const fs::path target(path_);
  std::string tmpl = temp_template(target);
  std::vector<char> name(tmpl.begin(), tmpl.end());
  name.push_back('\0');
  fd_ = ::mkstemp(name.data());
  if (fd_ < 0)
    throw RunError("cannot create a temporary file in '" + printable(directory_of(target).string()) + "': " +
                   std::strerror(errno));
  temp_ = name.data();
  // mkstemp creates the file 0600; give it the mode a plain create would.
  ::fchmod(fd_, 0666 & ~process_umask());
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) ::close(fd_);
  if (!temp_.empty()) ::unlink(temp_.c_str());
}

void AtomicFile::write(const char* data, size_t n) {
  write_all(fd_, data, n, "'" + printable(temp_) + "' for '" + printable(path_) + "'");
}

void AtomicFile::commit(const std::atomic<bool>* cancel) {
  const std::string what = "'" + printable(temp_) + "' for '" + printable(path_) + "'";
  if (::fsync(fd_) != 0) throw RunError("writing " + what + ": " + std::strerror(errno));
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) throw RunError("writing " + what + ": " + std::strerror(errno));
  if (cancel && cancel->load()) throw RunError("interrupted while writing '" + printable(path_) + "'; nothing written");
  if (::rename(temp_.c_str(), path_.c_str()) != 0)
    throw RunError("cannot rename '" + printable(temp_) + "' to '" + printable(path_) + "': " + std::strerror(errno));
  temp_.clear();
}

CoreFile::CoreFile(size_t increment) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // errors become exceptions, not stderr noise
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate");
  check(H5Pset_fapl_core(fapl.get(), increment, 0), "H5Pset_fapl_core");
  const std::string mem_name =
      "tethersim-" + std::to_string(::getpid()) + "-" + std::to_string(reinterpret_cast<uintptr_t>(this));
  file_ = std::make_unique<Handle>(H5Fcreate(mem_name.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get()), H5Fclose,
                                   "creating the in-memory file");
}

CoreFile::~CoreFile() = default;

hid_t CoreFile::get() const { return file_->get(); }

void CoreFile::commit(const std::string& path, const std::atomic<bool>* cancel) {
  // The image is written from the core driver's own buffer (its VFD handle is
  // that buffer), not from a copy: a run file costs its size in memory once.
  check(H5Fflush(file_->get(), H5F_SCOPE_GLOBAL), "H5Fflush");
  const ssize_t n = H5Fget_file_image(file_->get(), nullptr, 0);
  if (n < 0) throw RunError("HDF5: H5Fget_file_image failed");
  void* handle = nullptr;
  check(H5Fget_vfd_handle(file_->get(), H5P_DEFAULT, &handle), "H5Fget_vfd_handle");
  const char* image = handle ? *static_cast<const char* const*>(handle) : nullptr;
  if (!image && n > 0) throw RunError("HDF5: the in-memory file has no buffer");
  AtomicFile out(path);
  out.write(image, static_cast<size_t>(n));
  file_->close();
  out.commit(cancel);
}

int remove_stale_temporaries(const std::string& path) {
  const fs::path target(path);
  const std::string tmpl = fs::path(temp_template(target)).filename().string();
  const std::string prefix = tmpl.substr(0, tmpl.size() - 6);  // without XXXXXX
  int removed = 0;
  std::error_code ec;
  for (fs::directory_iterator it(directory_of(target), ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    struct stat st {};
    if (name.size() == tmpl.size() && name.compare(0, prefix.size(), prefix) == 0 &&
        ::lstat(it->path().c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::unlink(it->path().c_str()) == 0)
      ++removed;
  }
  return removed;
}

DiskFile::DiskFile(const std::string& path) : file_(path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  // Closing with objects still open fails (H5F_CLOSE_SEMI) instead of
  // deferring the close, and its last writes, past the sync and the rename.
  Handle fapl(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "H5Pcreate");
  check(H5Pset_fclose_degree(fapl.get(), H5F_CLOSE_SEMI), "H5Pset_fclose_degree");
  id_ = H5Fcreate(file_.temp_path().c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, fapl.get());
  if (id_ < 0) throw RunError("HDF5: creating '" + printable(file_.temp_path()) + "' for '" + printable(path) + "' failed");
}

DiskFile::~DiskFile() {
  if (id_ >= 0) H5Fclose(id_);  // a failed write: the temporary file goes with file_
}

void DiskFile::commit(const std::atomic<bool>* cancel) {
  const hid_t id = id_;
  id_ = -1;
  if (H5Fflush(id, H5F_SCOPE_GLOBAL) < 0 || H5Fclose(id) < 0)
    throw RunError("HDF5: writing '" + printable(file_.temp_path()) + "' failed: " + std::strerror(errno));
  file_.commit(cancel);
}

SlabDataset::SlabDataset(hid_t parent, const char* name, hid_t type, hsize_t n, const std::string& units)
    : type_(type), n_(n) {
  Handle space(H5Screate_simple(1, &n, nullptr), H5Sclose, "H5Screate_simple");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate");
  if (H5Tequal(type, H5T_NATIVE_DOUBLE) > 0 && n > 4096) {
    const hsize_t chunk = chunk_rows(n, 1);
    check(H5Pset_chunk(dcpl.get(), 1, &chunk), "H5Pset_chunk");
    check(H5Pset_deflate(dcpl.get(), kDeflateLevel), "H5Pset_deflate");
  }
  ds_ = std::make_unique<Handle>(H5Dcreate2(parent, name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
                                 H5Dclose, std::string("creating dataset ") + name);
  if (!units.empty()) string_attribute(ds_->get(), "units", units);
}

void SlabDataset::write(hsize_t offset, hsize_t count, const void* data) {
  if (count == 0) return;
  if (offset + count > n_) throw RunError("HDF5: a slab past the end of its dataset");
  Handle file_space(H5Dget_space(ds_->get()), H5Sclose, "H5Dget_space");
  check(H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, &offset, nullptr, &count, nullptr), "H5Sselect_hyperslab");
  Handle mem_space(H5Screate_simple(1, &count, nullptr), H5Sclose, "H5Screate_simple");
  check(H5Dwrite(ds_->get(), type_, mem_space.get(), file_space.get(), H5P_DEFAULT, data), "H5Dwrite");
}

Handle string_type(size_t width) {
  Handle type(H5Tcopy(H5T_C_S1), H5Tclose, "H5Tcopy");
  check(H5Tset_size(type.get(), std::max<size_t>(1, width)), "H5Tset_size");
  check(H5Tset_cset(type.get(), H5T_CSET_UTF8), "H5Tset_cset");
  return type;
}

void read_slab(hid_t loc, const std::string& path, hid_t memtype, hsize_t offset, hsize_t count, void* data) {
  Handle ds(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), H5Dclose, "opening dataset " + path);
  Handle space(H5Dget_space(ds.get()), H5Sclose, "H5Dget_space");
  hsize_t dims[1] = {0};
  if (H5Sget_simple_extent_ndims(space.get()) != 1 || H5Sget_simple_extent_dims(space.get(), dims, nullptr) != 1 ||
      dims[0] < offset + count)
    throw RunError("dataset " + path + " is not 1-D of at least " + std::to_string(offset + count) + " elements");
  if (count == 0) return;
  check(H5Sselect_hyperslab(space.get(), H5S_SELECT_SET, &offset, nullptr, &count, nullptr), "H5Sselect_hyperslab");
  Handle mem(H5Screate_simple(1, &count, nullptr), H5Sclose, "H5Screate_simple");
  check(H5Dread(ds.get(), memtype, mem.get(), space.get(), H5P_DEFAULT, data), "reading " + path);
}

void write_atomically(const std::string& path, const std::atomic<bool>* cancel,
                      const std::function<void(hid_t)>& contents) {
  CoreFile file;
  contents(file.get());
  file.commit(path, cancel);
}

void ChunkQueue::push(RawChunk c) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    chunks_.push_back(std::move(c));
  }
  pushed_.notify_one();
}

void ChunkQueue::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  pushed_.notify_all();
}

bool ChunkQueue::pop(RawChunk& c, bool wait) {
  std::unique_lock<std::mutex> lock(mutex_);
  if (wait) pushed_.wait(lock, [&] { return !chunks_.empty() || closed_; });
  if (chunks_.empty()) return false;
  c = std::move(chunks_.front());
  chunks_.pop_front();
  return true;
}

void ChunkQueue::work_until_closed() {
  RawChunk c;
  while (pop(c, true)) write(c);
}

void ChunkQueue::work_queued() {
  RawChunk c;
  while (pop(c, false)) write(c);
}

void ChunkQueue::work_on_threads(int threads) {
  // No more threads than cores or chunks; a thread the system refuses is
  // one fewer, not a failure.
  size_t waiting = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    waiting = chunks_.size();
  }
  const size_t cores = std::max(1u, std::thread::hardware_concurrency());
  const size_t n = std::max<size_t>(1, std::min({static_cast<size_t>(std::max(1, threads)), cores, waiting}));
  std::vector<std::exception_ptr> failed(n);
  auto work = [this, &failed](size_t k) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);  // HDF5's error stack is per thread
    try {
      work_until_closed();
    } catch (...) {
      failed[k] = std::current_exception();
    }
  };
  std::vector<std::thread> helpers;
  try {
    for (size_t k = 1; k < failed.size(); ++k) helpers.emplace_back(work, k);
  } catch (const std::system_error&) {
  }
  work(0);
  for (std::thread& h : helpers) h.join();
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
}

namespace {

/// A zlib stream for the chunks deflated on this thread: compress2's
/// stream, set up once and reset for each chunk (the same bytes, without
/// allocating and clearing its quarter megabyte of state every time).
class Deflater {
 public:
  Deflater() {
    if (deflateInit(&z_, static_cast<int>(kDeflateLevel)) != Z_OK) throw RunError("zlib: deflateInit failed");
  }
  ~Deflater() { deflateEnd(&z_); }
  Deflater(const Deflater&) = delete;
  Deflater& operator=(const Deflater&) = delete;
  /// Deflates `in` into `out`; false when the stream would not be shorter than `in`.
  bool deflate_into(const void* in, size_t n, std::vector<Bytef>& out) {
    if (deflateReset(&z_) != Z_OK) throw RunError("zlib: deflateReset failed");
    out.resize(deflateBound(&z_, static_cast<uLong>(n)));
    z_.next_in = static_cast<Bytef*>(const_cast<void*>(in));
    z_.avail_in = static_cast<uInt>(n);
    z_.next_out = out.data();
    z_.avail_out = static_cast<uInt>(out.size());
    if (deflate(&z_, Z_FINISH) != Z_STREAM_END) return false;
    out.resize(z_.total_out);
    return out.size() < n;
  }

 private:
  z_stream z_{};
};

}  // namespace

void ChunkQueue::write(RawChunk& c) {
  // What HDF5's deflate filter writes: the zlib stream of the chunk's bytes
  // (compress2). A chunk deflate would make larger is stored as it is, with
  // the filter marked skipped, as HDF5 does for an optional filter.
  thread_local Deflater deflater;
  thread_local std::vector<Bytef> out;
  const size_t raw = c.values.size() * sizeof(double);
  const bool deflated = deflater.deflate_into(c.values.data(), raw, out);
  std::lock_guard<std::recursive_mutex> lock(hdf5_);
  check(H5Dwrite_chunk(c.dataset, H5P_DEFAULT, deflated ? 0u : 1u, c.offset.data(), deflated ? out.size() : raw,
                       deflated ? static_cast<const void*>(out.data()) : static_cast<const void*>(c.values.data())),
        "writing a chunk");
}

namespace {

/// Copies the box of `count` cells from `off` of a row of shape src_dims
/// (nd dimensions; nd = 0: one value) to the start of a row of shape dst_dims.
void copy_box(const double* src, const hsize_t* src_dims, const hsize_t* off, const hsize_t* count, double* dst,
              const hsize_t* dst_dims, size_t nd) {
  if (nd == 0) {
    *dst = *src;
    return;
  }
  if (nd == 1) {
    std::copy(src + off[0], src + off[0] + count[0], dst);
    return;
  }
  hsize_t inner_src = 1, inner_dst = 1;
  for (size_t i = 1; i < nd; ++i) {
    inner_src *= src_dims[i];
    inner_dst *= dst_dims[i];
  }
  for (hsize_t k = 0; k < count[0]; ++k)
    copy_box(src + (off[0] + k) * inner_src, src_dims + 1, off + 1, count + 1, dst + k * inner_dst, dst_dims + 1,
             nd - 1);
}

}  // namespace

GrowingDataset::GrowingDataset(hid_t parent, const char* name, const std::vector<hsize_t>& row_shape,
                               hsize_t rows_hint, const std::string& units, double fill, ChunkQueue& queue)
    : queue_(queue), dims_(row_shape), fill_(fill) {
  std::lock_guard<std::recursive_mutex> lock(queue_.hdf5_lock());
  dims_.insert(dims_.begin(), 0);
  const int rank = static_cast<int>(dims_.size());
  const std::vector<hsize_t> maxdims(dims_.size(), H5S_UNLIMITED);
  hsize_t row = 1;
  for (hsize_t d : row_shape) row *= std::max<hsize_t>(1, d);
  chunk_.assign(dims_.size(), 1);
  // A block's rows, but at least 4 Ki values: the narrow series (one or
  // three values a row) then take one chunk for several blocks, not one
  // deflate call each.
  constexpr hsize_t kMinChunkValues = 1u << 12;
  chunk_[0] = chunk_rows(std::max(rows_hint, (kMinChunkValues + row - 1) / row), row);
  for (size_t i = 1; i < dims_.size(); ++i) chunk_[i] = std::max<hsize_t>(1, dims_[i]);
  Handle space(H5Screate_simple(rank, dims_.data(), maxdims.data()), H5Sclose, "H5Screate_simple");
  Handle dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose, "H5Pcreate");
  check(H5Pset_chunk(dcpl.get(), rank, chunk_.data()), "H5Pset_chunk");
  check(H5Pset_deflate(dcpl.get(), kDeflateLevel), "H5Pset_deflate");
  check(H5Pset_fill_value(dcpl.get(), H5T_NATIVE_DOUBLE, &fill), "H5Pset_fill_value");
  ds_ = std::make_unique<Handle>(H5Dcreate2(parent, name, H5T_NATIVE_DOUBLE, space.get(), H5P_DEFAULT, dcpl.get(),
                                            H5P_DEFAULT),
                                 H5Dclose, std::string("creating dataset ") + name);
  string_attribute(ds_->get(), "units", units);
}

GrowingDataset::~GrowingDataset() {
  std::lock_guard<std::recursive_mutex> lock(queue_.hdf5_lock());
  ds_.reset();
}

void GrowingDataset::widen(const std::vector<hsize_t>& row_dims) {
  const std::vector<hsize_t> old_row(dims_.begin() + 1, dims_.end());
  hsize_t old_width = 1, width = 1;
  for (size_t i = 0; i < row_dims.size(); ++i) {
    old_width *= old_row[i];
    width *= row_dims[i];
  }
  // Each row whole into the wider one; the new cells hold fill.
  std::vector<double> rows(buffered_ * width, fill_);
  const std::vector<hsize_t> origin(old_row.size(), 0);
  for (hsize_t r = 0; r < buffered_; ++r)
    copy_box(rows_.data() + r * old_width, old_row.data(), origin.data(), old_row.data(), rows.data() + r * width,
             row_dims.data(), old_row.size());
  rows_ = std::move(rows);
  std::copy(row_dims.begin(), row_dims.end(), dims_.begin() + 1);
}

void GrowingDataset::append(const std::vector<hsize_t>& block_dims, const std::vector<double>& data) {
  if (block_dims.size() != dims_.size()) throw RunError("HDF5: appended block has the wrong rank");
  hsize_t n = 1;
  for (hsize_t d : block_dims) n *= d;
  if (n != data.size()) throw RunError("HDF5: appended block has the wrong size");
  if (block_dims[0] == 0) return;
  std::vector<hsize_t> row_dims(dims_.begin() + 1, dims_.end());
  bool wider = false;
  for (size_t i = 1; i < dims_.size(); ++i)
    if (block_dims[i] > row_dims[i - 1]) {
      row_dims[i - 1] = block_dims[i];
      wider = true;
    }
  if (wider) widen(row_dims);
  const std::vector<hsize_t> block_row(block_dims.begin() + 1, block_dims.end()), origin(block_row.size(), 0);
  hsize_t width = 1, block_width = 1;
  for (size_t i = 0; i < row_dims.size(); ++i) {
    width *= row_dims[i];
    block_width *= block_row[i];
  }
  {
    std::lock_guard<std::recursive_mutex> lock(queue_.hdf5_lock());
    std::vector<hsize_t> grown = dims_;
    grown[0] += block_dims[0];
    check(H5Dset_extent(ds_->get(), grown.data()), "H5Dset_extent");
    dims_[0] = grown[0];
  }
  for (hsize_t r = 0; r < block_dims[0];) {
    // The block's rows up to the end of the chunk being filled.
    const hsize_t n = std::min(block_dims[0] - r, chunk_[0] - buffered_);
    rows_.resize((buffered_ + n) * width, fill_);
    if (block_row == row_dims)
      std::copy(data.data() + r * width, data.data() + (r + n) * width, rows_.data() + buffered_ * width);
    else  // a narrower block: its cells into the row, the others hold fill
      for (hsize_t k = 0; k < n; ++k)
        copy_box(data.data() + (r + k) * block_width, block_row.data(), origin.data(), block_row.data(),
                 rows_.data() + (buffered_ + k) * width, row_dims.data(), block_row.size());
    r += n;
    buffered_ += n;
    if (buffered_ == chunk_[0]) queue_chunks();
  }
}

void GrowingDataset::flush() {
  if (buffered_ > 0) queue_chunks();
}

void GrowingDataset::queue_chunks() {
  // The chunks of these rows: one per chunk-sized part of the row's extent,
  // each chunk_ in shape, the cells outside the data holding fill.
  const size_t rank = dims_.size();
  const std::vector<hsize_t> row_dims(dims_.begin() + 1, dims_.end()), chunk_row(chunk_.begin() + 1, chunk_.end());
  hsize_t width = 1, chunk_width = 1;
  for (size_t i = 1; i < rank; ++i) {
    width *= dims_[i];
    chunk_width *= chunk_[i];
  }
  std::vector<hsize_t> at(rank, 0);  // the chunk's index along each dimension after the first
  std::vector<hsize_t> off(rank - 1), count(rank - 1);
  while (true) {
    RawChunk c;
    c.dataset = ds_->get();
    c.offset.assign(rank, 0);
    c.offset[0] = chunk_row_;
    for (size_t i = 1; i < rank; ++i) {
      c.offset[i] = at[i] * chunk_[i];
      off[i - 1] = c.offset[i];
      count[i - 1] = std::min(chunk_[i], dims_[i] - c.offset[i]);
    }
    c.values.assign(chunk_[0] * chunk_width, fill_);
    for (hsize_t r = 0; r < buffered_; ++r)
      copy_box(rows_.data() + r * width, row_dims.data(), off.data(), count.data(), c.values.data() + r * chunk_width,
               chunk_row.data(), rank - 1);
    queue_.push(std::move(c));
    size_t i = rank;
    while (--i > 0 && ++at[i] * chunk_[i] >= dims_[i]) at[i] = 0;
    if (i == 0) break;
  }
  chunk_row_ += chunk_[0];
  buffered_ = 0;
  rows_.clear();
}

}  // namespace h5

void write_text_file(const std::string& path, const std::string& text, const std::atomic<bool>* cancel) {
  h5::AtomicFile out(path);
  out.write(text.data(), text.size());
  out.commit(cancel);
}

}  // namespace tethersim
