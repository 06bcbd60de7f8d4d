#pragma once
/// @file journal.hpp
/// What the sweeps share inside the library: the checkpoint journal held
/// open while a sweep runs, and the campaign file's root attributes.
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include <hdf5.h>

#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/text.hpp"

namespace tethersim {

struct SweepSummary;
struct SweepOptions;
/// A campaign of method "subset" (subset_sweep.cpp); run_sweep hands it over.
SweepSummary run_subset_sweep(const Campaign& c, const SweepOptions& opt);

/// The root attributes of a campaign file of samples [begin, end).
void write_campaign_root(hid_t file, const Campaign& c, long long begin, long long end);

/// A sweep's checkpoint beside its campaign file OUT.h5: OUT.h5.partial.
inline std::string partial_path(const std::string& out) { return out + ".partial"; }

/// Every outcome's name in code order, comma-separated (the outcome datasets' `names`).
std::string outcome_names();

/// Writes a kept run's series under `runs` as <sample>/<arm>.
void write_kept_run(hid_t runs, long long sample, const std::string& arm, const Case& k, const RunResult& r);

/// The checkpoint file, held open and locked (flock) while the sweep runs:
/// a second sweep on the same output is refused. Records are appended with
/// one write each, so a killed process leaves whole records and at most one
/// torn one; sync() makes them durable.
class Journal {
 public:
  /// The checkpoint `path`: resumed (it must exist; its records go into
  /// `p` through p.add(row, offset)), or started anew (refused over an existing one unless `force`).
  template <class Rows>
  Journal(const std::string& path, const CheckpointHeader& h, bool resume, bool force, Rows& p,
          const std::atomic<bool>* cancel = nullptr)
      : path_(path), header_(h) {
    struct stat st {};
    const bool exists = ::lstat(path.c_str(), &st) == 0;
    if (resume && !exists)
      throw InputError("--resume: no checkpoint '" + printable(path) +
                       "' to resume (it is removed when a campaign completes)");
    if (!resume && exists && !force)
      throw InputError("'" + printable(path) + "': a checkpoint of an unfinished sweep is there; continue it with "
                       "--resume, or discard it with --force");
    fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC | O_NOFOLLOW | O_NONBLOCK | (resume ? 0 : O_CREAT), 0666);
    if (fd_ < 0) throw InputError("'" + printable(path) + "': cannot open the checkpoint: " + std::strerror(errno));
    if (::fstat(fd_, &st) != 0 || !S_ISREG(st.st_mode))
      throw InputError("'" + printable(path) + "': the checkpoint is not a regular file");
    if (::flock(fd_, LOCK_EX | LOCK_NB) != 0)
      throw InputError("'" + printable(path) + "': another sweep is writing this campaign's checkpoint (it is "
                       "locked); wait for it, or give another -o");
    if (resume) {
      // A long checkpoint (2.5 GB for 1e7 samples) is read with an ear for signals.
      const CheckpointScan scan = scan_checkpoint(buffered_reader(reader(), static_cast<uint64_t>(st.st_size)),
                                                  static_cast<uint64_t>(st.st_size), path, h,
                                                  [&](CheckpointRow&& r, uint64_t at) {
                                                    if (cancel && cancel->load())
                                                      throw InterruptedError("interrupted while reading the checkpoint '" +
                                                                             printable(path) + "'; it is unchanged");
                                                    p.add(r, at);
                                                  });
      end_ = scan.good_bytes;
      if (scan.torn_tail) {
        std::fprintf(stderr, "tethersim sweep: '%s': dropped a record cut short at byte %llu (its sample runs again)\n",
                     printable(path).c_str(), static_cast<unsigned long long>(end_));
        truncate_to_end();
      }
    } else {
      if (::ftruncate(fd_, 0) != 0) throw RunError("'" + printable(path) + "': " + std::strerror(errno));
      end_ = 0;
      write_at_end(encode_checkpoint_header(h));
      sync();
    }
  }
  ~Journal() {
    if (fd_ >= 0) ::close(fd_);
  }
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  /// Appends a row; returns its offset. A failed write (a full disk) cuts
  /// the file back to its whole records and throws.
  uint64_t append(const CheckpointRow& r) {
    const uint64_t at = end_;
    write_at_end(encode_checkpoint_row(r));
    return at;
  }
  void sync() {
    if (::fdatasync(fd_) != 0) throw RunError("syncing the checkpoint '" + printable(path_) + "': " + std::strerror(errno));
  }
  ByteReader reader() const {
    const int fd = fd_;
    return [fd](uint64_t off, void* buf, size_t n) {
      char* b = static_cast<char*>(buf);
      while (n > 0) {
        const ssize_t r = ::pread(fd, b, n, static_cast<off_t>(off));
        if (r < 0 && errno == EINTR) continue;
        if (r <= 0) return false;
        b += r;
        off += static_cast<uint64_t>(r);
        n -= static_cast<size_t>(r);
      }
      return true;
    };
  }
  CheckpointRow row_at(uint64_t at) const { return read_checkpoint_row(reader(), at, path_, header_); }
  /// Removes the checkpoint once the campaign file is in place.
  void remove() { ::unlink(path_.c_str()); }
  const std::string& path() const { return path_; }

 private:
  void write_at_end(const std::string& bytes) {
    const char* d = bytes.data();
    size_t n = bytes.size();
    uint64_t at = end_;
    while (n > 0) {
      const ssize_t w = ::pwrite(fd_, d, n, static_cast<off_t>(at));
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        const int err = errno;
        truncate_to_end();
        throw RunError("writing the checkpoint '" + printable(path_) + "': " + std::strerror(w < 0 ? err : ENOSPC));
      }
      d += w;
      at += static_cast<uint64_t>(w);
      n -= static_cast<size_t>(w);
    }
    end_ = at;
  }
  void truncate_to_end() {
    if (::ftruncate(fd_, static_cast<off_t>(end_)) != 0)
      throw RunError("cutting the checkpoint '" + printable(path_) + "' back to its whole records: " +
                     std::strerror(errno));
  }
  std::string path_;
  CheckpointHeader header_;
  int fd_ = -1;
  uint64_t end_ = 0;
};

}  // namespace tethersim
