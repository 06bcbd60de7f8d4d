#pragma once
/// @file hdf5_io.hpp
/// HDF5 helpers shared by the run, Bode and campaign writers (private to
/// src/: only the writers include HDF5). Every failure is a RunError.
#include <hdf5.h>

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "tethersim/errors.hpp"

namespace tethersim::h5 {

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
  Handle(Handle&& o) noexcept : id_(o.id_), close_(o.close_) { o.id_ = -1; }
  Handle& operator=(Handle&&) = delete;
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

void check(herr_t e, const std::string& what);
void string_attribute(hid_t obj, const char* name, const std::string& value);
void number_attribute(hid_t obj, const char* name, long long value);
void number_attribute(hid_t obj, const char* name, double value);
Handle group(hid_t parent, const char* name);
/// A double dataset of shape dims with its units attribute (chunked and
/// deflated when large).
void dataset(hid_t parent, const char* name, const std::vector<hsize_t>& dims, const std::vector<double>& data,
             const std::string& units);
/// A 1-D 64-bit integer dataset with its units attribute.
void int_dataset(hid_t parent, const char* name, const std::vector<long long>& data, const std::string& units);
/// A 1-D dataset of fixed-length UTF-8 strings (as long as the longest, at least 1).
void string_dataset(hid_t parent, const char* name, const std::vector<std::string>& data);

/// A file written under a unique temporary name beside `path` (created
/// exclusively, so a link planted there is never followed and two writers
/// never share it) and renamed over `path` only by commit(): a failure, an
/// interrupt or a crash leaves `path` as it was.
class AtomicFile {
 public:
  explicit AtomicFile(std::string path);
  ~AtomicFile();  ///< removes the temporary file unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  /// Appends; throws RunError with the system's reason (a full disk).
  void write(const char* data, size_t n);
  /// Syncs, closes and renames over `path`, unless `cancel` became true.
  void commit(const std::atomic<bool>* cancel);
  const std::string& temp_path() const { return temp_; }

 private:
  std::string path_, temp_;
  int fd_ = -1;
};

/// Removes the temporary files an AtomicFile of `path` leaves when its
/// process is killed (".NAME.tmp-XXXXXX" beside it, regular files only);
/// returns how many. Call only while `path` is this process's alone (a
/// sweep holding its checkpoint's lock).
int remove_stale_temporaries(const std::string& path);

/// An HDF5 file written on disk (HDF5's sec2 driver: memory is HDF5's
/// caches, not the file) under an AtomicFile's temporary name, renamed over
/// `path` by commit(). Destroyed before that, it removes its temporary file.
class DiskFile {
 public:
  explicit DiskFile(const std::string& path);
  ~DiskFile();
  DiskFile(const DiskFile&) = delete;
  DiskFile& operator=(const DiskFile&) = delete;
  hid_t get() const { return id_; }
  /// Closes the file, syncs it and renames it over `path`, unless `cancel` became true.
  void commit(const std::atomic<bool>* cancel);

 private:
  AtomicFile file_;
  hid_t id_ = -1;
};

/// A 1-D dataset of `n` elements of `type` created whole and written in
/// slabs. Doubles of more than 4096 elements are chunked and deflated like
/// dataset()'s.
class SlabDataset {
 public:
  SlabDataset(hid_t parent, const char* name, hid_t type, hsize_t n, const std::string& units);
  void write(hsize_t offset, hsize_t count, const void* data);
  hid_t get() const { return ds_->get(); }

 private:
  std::unique_ptr<Handle> ds_;
  hid_t type_;
  hsize_t n_;
};

/// A fixed-length UTF-8 string type of `width` bytes (at least 1).
Handle string_type(size_t width);

/// Elements [offset, offset + count) of a 1-D dataset, read as `memtype`;
/// RunError naming the dataset when it is not 1-D or shorter.
void read_slab(hid_t loc, const std::string& path, hid_t memtype, hsize_t offset, hsize_t count, void* data);

/// An HDF5 file built in memory (HDF5's core driver: HDF5 itself never
/// touches the disk, so a full disk cannot leave it with an open file it
/// fails to close at exit) and committed to its path in one piece.
class CoreFile {
 public:
  static constexpr size_t kDefaultIncrement = 4u << 20;
  /// `increment`: the bytes the in-memory image grows by (each is cleared).
  explicit CoreFile(size_t increment = kDefaultIncrement);
  ~CoreFile();
  CoreFile(const CoreFile&) = delete;
  CoreFile& operator=(const CoreFile&) = delete;
  hid_t get() const;
  /// Writes the image to a temporary file beside `path`, syncs it and renames
  /// it over `path`, unless `cancel` became true meanwhile. Every failure
  /// removes the temporary file and leaves `path` as it was. Call once.
  void commit(const std::string& path, const std::atomic<bool>* cancel);

 private:
  std::unique_ptr<Handle> file_;
};

/// Builds an HDF5 file through `contents` in a CoreFile and commits it.
void write_atomically(const std::string& path, const std::atomic<bool>* cancel,
                      const std::function<void(hid_t)>& contents);

/// A chunk of a GrowingDataset, whole and not yet compressed: its dataset,
/// the chunk's offset in it and its values (row-major, the chunk's shape).
struct RawChunk {
  hid_t dataset = -1;
  std::vector<hsize_t> offset;
  std::vector<double> values;
};

/// The chunks waiting to be deflated and written, by whichever threads work
/// on them. Deflating takes no lock; every HDF5 call on a file written this
/// way is made holding hdf5_lock() (the chunks' writes included), so
/// threads may share the work whatever the HDF5 build.
class ChunkQueue {
 public:
  void push(RawChunk c);
  /// Says no chunk will be pushed any more.
  void close();
  /// Deflates and writes the chunks as they come, until the queue is closed
  /// and empty. Several threads may work at once.
  void work_until_closed();
  /// Deflates and writes the chunks waiting now.
  void work_queued();
  /// work_until_closed on this thread and threads - 1 others; rethrows the
  /// first failure once all have ended.
  void work_on_threads(int threads);
  std::recursive_mutex& hdf5_lock() { return hdf5_; }

 private:
  bool pop(RawChunk& c, bool wait);
  void write(RawChunk& c);
  std::mutex mutex_;
  std::condition_variable pushed_;
  std::recursive_mutex hdf5_;
  std::deque<RawChunk> chunks_;
  bool closed_ = false;
};

/// A chunked, deflated double dataset that grows by blocks of rows along its
/// first dimension (time) and, where a block is wider, along the others:
/// cells no block wrote hold `fill`. Rows are gathered into whole chunks,
/// which go to a ChunkQueue as they fill (HDF5's direct chunk write: the
/// file is what HDF5's own deflate filter would write, and the deflating
/// can run on other threads). Its HDF5 calls are made holding the queue's
/// hdf5_lock().
class GrowingDataset {
 public:
  /// `row_shape`: the dimensions after the first (empty for a 1-D series);
  /// `rows_hint`: the rows a block is expected to bring (sets the chunks).
  GrowingDataset(hid_t parent, const char* name, const std::vector<hsize_t>& row_shape, hsize_t rows_hint,
                 const std::string& units, double fill, ChunkQueue& queue);
  ~GrowingDataset();
  /// Appends a block of block_dims[0] rows (row-major `data`).
  void append(const std::vector<hsize_t>& block_dims, const std::vector<double>& data);
  /// Queues the rows of a chunk not yet full (the cells after them hold fill).
  void flush();

 private:
  void widen(const std::vector<hsize_t>& row_dims);
  void queue_chunks();
  std::unique_ptr<Handle> ds_;
  ChunkQueue& queue_;
  std::vector<hsize_t> dims_;   ///< the dataset's extent
  std::vector<hsize_t> chunk_;  ///< a chunk's shape
  double fill_;
  std::vector<double> rows_;    ///< the rows since the last whole chunk, at the extent's width
  hsize_t buffered_ = 0;        ///< rows in rows_
  hsize_t chunk_row_ = 0;       ///< the first row of rows_ in the dataset
};

/// An HDF5 file opened read-only, closed when it goes out of scope.
Handle open_read(const std::string& path);
bool exists(hid_t loc, const std::string& path);
std::vector<double> read_doubles(hid_t loc, const std::string& path);
/// The shape of a dataset.
std::vector<hsize_t> dataset_dims(hid_t loc, const std::string& path);
std::vector<long long> read_ints(hid_t loc, const std::string& path);
std::vector<std::string> read_strings(hid_t loc, const std::string& path);
std::string read_string_attribute(hid_t loc, const std::string& obj, const char* name);
long long read_int_attribute(hid_t loc, const std::string& obj, const char* name);

}  // namespace tethersim::h5
