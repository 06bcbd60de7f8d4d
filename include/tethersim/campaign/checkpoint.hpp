#pragma once
/// @file checkpoint.hpp
/// A sweep's checkpoint, OUT.h5.partial: an append-only journal of finished
/// samples. A header names the campaign (its hash), the sample range and the
/// row layout; each finished sample is one record, appended as it finishes
/// and checked by its CRC-32. Appending costs one record, whatever the
/// campaign's size; a process killed mid-append leaves at most a torn last
/// record, which resume drops (the sample runs again).
///
/// Every value read back is checked against its enum and the campaign's
/// layout before it is used: a damaged or edited file is an InputError naming
/// the file, the byte offset, the record and the field.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tethersim/campaign/campaign.hpp"

namespace tethersim {

struct CheckpointHeader {
  std::string campaign_hash;
  long long begin = 0, end = 0;  ///< the sample range [begin, end)
  uint32_t arms = 0, fields = 0, inputs = 0;
  long long samples = 0;    ///< the campaign's samples ([campaign] samples or --samples)
  std::string design_hash;  ///< Campaign::hash(false): the campaign without its samples
};

/// The header a sweep of samples [begin, end) of campaign c writes and expects.
CheckpointHeader checkpoint_header_of(const Campaign& c, long long begin, long long end);

/// One finished sample: its draw (grid point, inputs) and its result per arm.
struct CheckpointRow {
  long long index = 0;
  long long grid_point = 0;
  std::vector<double> inputs;
  std::vector<SampleResult> arms;
};

/// Largest record accepted back (a message is at most kMaxMessageBytes).
inline constexpr uint32_t kMaxRecordBytes = 16u << 20;
inline constexpr size_t kMaxMessageBytes = 1u << 20;

std::string encode_checkpoint_header(const CheckpointHeader& h);
/// The record of one row (length, CRC-32 and payload).
std::string encode_checkpoint_row(const CheckpointRow& r);

/// Throws InputError, `where` first, unless r is a result tethersim writes:
/// a status of RunStatus (never Interrupted), an outcome of Outcome that
/// agrees with it (a finished run: captured .. not_settled; an invalid draw:
/// invalid_draw; a failed run: failed), `fields` metrics, a message of at
/// most kMaxMessageBytes.
void check_sample_result(const SampleResult& r, size_t fields, const std::string& where);

/// Reads `size` bytes at `offset` into `buf`; false when fewer are there.
using ByteReader = std::function<bool(uint64_t offset, void* buf, size_t size)>;

/// `raw` read through a 1 MiB window: a scan's many small reads become a
/// few large ones. Not for several threads at once.
ByteReader buffered_reader(ByteReader raw, uint64_t size);

struct CheckpointScan {
  CheckpointHeader header;
  uint64_t good_bytes = 0;  ///< where the last whole record ends
  bool torn_tail = false;   ///< bytes after it: a record cut short by a kill or a full disk
  long long rows = 0;
};

/// Reads a checkpoint of `size` bytes: the header, then every record, in
/// file order, handed to `row` with its offset. `expect` is the layout the
/// reader's campaign writes (its hash, range, arms, fields, inputs): another
/// is an InputError. A damaged record followed by whole ones, an index
/// outside the range, a sample twice, a value outside its enum: InputError
/// naming `origin`. Only the bytes after the last whole record, when no
/// whole record follows them, are a torn tail (reported, not an error).
CheckpointScan scan_checkpoint(const ByteReader& read, uint64_t size, const std::string& origin,
                               const CheckpointHeader& expect,
                               const std::function<void(CheckpointRow&&, uint64_t offset)>& row);

/// The header of a checkpoint, checked but not compared with a campaign's
/// (what `tethersim check OUT.h5.partial` reports); InputError when it is none.
CheckpointHeader read_checkpoint_header(const ByteReader& read, uint64_t size, const std::string& origin);

/// Whether the first bytes are a checkpoint's.
bool is_checkpoint(const ByteReader& read, uint64_t size);

/// Whether `path` is a regular file that begins as a checkpoint does.
bool is_checkpoint_file(const std::string& path);

/// A checkpoint file on disk, read whole with scan_checkpoint against its own
/// header: what it holds, for `tethersim check`.
struct CheckpointSummary {
  CheckpointHeader header;
  long long rows = 0;
  bool torn_tail = false;
};
CheckpointSummary summarize_checkpoint_file(const std::string& path);

/// Decodes the record whose payload starts at `offset` + 8 (as scan_checkpoint
/// found it), checked the same way.
CheckpointRow read_checkpoint_row(const ByteReader& read, uint64_t offset, const std::string& origin,
                                  const CheckpointHeader& expect);

}  // namespace tethersim
