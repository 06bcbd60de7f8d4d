// The checkpoint journal: encoding, decoding and the checks of every value
// read back.
#include "tethersim/campaign/checkpoint.hpp"

#include <sys/stat.h>
#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <memory>
#include <vector>

#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/text.hpp"

namespace tethersim {
namespace {

constexpr size_t kReadWindow = 1u << 20;  ///< buffered_reader's window
/// Layout 2: a record's arms end with their performance (layout 1 had none).
constexpr char kMagic[8] = {'T', 'S', 'I', 'M', 'C', 'K', 'P', '2'};
constexpr char kMagicLayout1[8] = {'T', 'S', 'I', 'M', 'C', 'K', 'P', '1'};

uint32_t crc_of(const std::string& payload) {
  return static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(payload.data()), static_cast<uInt>(payload.size())));
}

class Writer {
 public:
  template <class T>
  void put(T v) {
    char b[sizeof(T)];
    std::memcpy(b, &v, sizeof(T));
    s.append(b, sizeof(T));
  }
  void put_string(const std::string& x) {
    put(static_cast<uint32_t>(x.size()));
    s += x;
  }
  std::string s;
};

/// Reads a payload, each value named for the message when it is short.
class Reader {
 public:
  Reader(const std::string& b, std::string where) : b_(b), where_(std::move(where)) {}
  template <class T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, b_.data() + at_, sizeof(T));
    at_ += sizeof(T);
    return v;
  }
  std::string get_string(const char* what, size_t limit) {
    const uint32_t n = get<uint32_t>(what);
    if (n > limit) fail(std::string(what) + " of " + std::to_string(n) + " bytes, more than " + std::to_string(limit));
    need(n, what);
    std::string v = b_.substr(at_, n);
    at_ += n;
    return v;
  }
  void end() const {
    if (at_ != b_.size()) fail(std::to_string(b_.size() - at_) + " bytes after the record's last field");
  }
  [[noreturn]] void fail(const std::string& why) const { throw InputError(where_ + ": " + why); }

 private:
  void need(size_t n, const char* what) const {
    if (b_.size() - at_ < n) fail(std::string("the record ends inside ") + what);
  }
  const std::string& b_;
  std::string where_;
  size_t at_ = 0;
};

std::string framed(const std::string& payload) {
  Writer w;
  w.put(static_cast<uint32_t>(payload.size()));
  w.put(crc_of(payload));
  return w.s + payload;
}

CheckpointRow decode_row(const std::string& payload, const std::string& where, const CheckpointHeader& h) {
  Reader r(payload, where);
  CheckpointRow row;
  row.index = r.get<long long>("index");
  if (row.index < h.begin || row.index >= h.end)
    r.fail("sample index " + std::to_string(row.index) + " outside the checkpoint's range " +
           std::to_string(h.begin) + ":" + std::to_string(h.end));
  row.grid_point = r.get<long long>("grid_point");
  if (row.grid_point < 0) r.fail("grid_point " + std::to_string(row.grid_point) + " is negative");
  const uint32_t inputs = r.get<uint32_t>("the input count");
  if (inputs != h.inputs) r.fail(std::to_string(inputs) + " inputs where the campaign has " + std::to_string(h.inputs));
  row.inputs.resize(inputs);
  for (double& v : row.inputs) v = r.get<double>("an input");
  const uint32_t arms = r.get<uint32_t>("the arm count");
  if (arms != h.arms) r.fail(std::to_string(arms) + " arms where the campaign has " + std::to_string(h.arms));
  row.arms.resize(arms);
  for (uint32_t a = 0; a < arms; ++a) {
    SampleResult& s = row.arms[a];
    // Both enums have int as their underlying type: any value read is
    // representable, and check_sample_result refuses those outside them.
    s.status = static_cast<RunStatus>(r.get<int32_t>("status"));
    s.outcome = static_cast<Outcome>(r.get<int32_t>("outcome"));
    s.message = r.get_string("message", kMaxMessageBytes);
    const uint32_t fields = r.get<uint32_t>("the metric count");
    if (fields != h.fields) r.fail(std::to_string(fields) + " metrics where the campaign has " + std::to_string(h.fields));
    s.metrics.resize(fields);
    for (double& v : s.metrics) v = r.get<double>("a metric");
    s.performance = r.get<double>("the performance");
    check_sample_result(s, h.fields, where + ", arm " + std::to_string(a));
  }
  r.end();
  return row;
}

bool all_zero(const ByteReader& read, uint64_t from, uint64_t size) {
  char buf[4096];
  for (uint64_t at = from; at < size;) {
    const size_t n = static_cast<size_t>(std::min<uint64_t>(sizeof buf, size - at));
    if (!read(at, buf, n)) return false;
    for (size_t k = 0; k < n; ++k)
      if (buf[k] != 0) return false;
    at += n;
  }
  return true;
}

CheckpointHeader parse_header(const ByteReader& read, uint64_t size, const std::string& shown, uint64_t& bytes) {
  auto bad = [&](const std::string& why) { return InputError(shown + ": " + why); };
  char magic[sizeof kMagic];
  if (size >= sizeof magic && read(0, magic, sizeof magic) && std::memcmp(magic, kMagicLayout1, sizeof magic) == 0)
    throw bad("a checkpoint of an earlier tethersim (record layout 1, without the runs' performance): finish it "
              "with that version, or run with --force to start over");
  if (size < sizeof magic + 8 || !read(0, magic, sizeof magic) || std::memcmp(magic, kMagic, sizeof magic) != 0)
    throw bad("not a tethersim checkpoint (no checkpoint header): give another -o, or --force to write over it");
  uint32_t frame[2];
  if (!read(sizeof magic, frame, sizeof frame)) throw bad("the checkpoint header is cut short");
  if (frame[0] > 4096 || sizeof magic + 8 + frame[0] > size) throw bad("the checkpoint header is cut short or damaged");
  std::string payload(frame[0], '\0');
  if (!read(sizeof magic + 8, payload.data(), payload.size()) || crc_of(payload) != frame[1])
    throw bad("the checkpoint header is damaged (its CRC-32 does not match)");
  CheckpointHeader h;
  Reader r(payload, shown + ", header");
  h.campaign_hash = r.get_string("campaign_hash", 256);
  h.begin = r.get<long long>("range begin");
  h.end = r.get<long long>("range end");
  h.arms = r.get<uint32_t>("arms");
  h.fields = r.get<uint32_t>("fields");
  h.inputs = r.get<uint32_t>("inputs");
  h.samples = r.get<long long>("samples");
  h.design_hash = r.get_string("design_hash", 256);
  r.end();
  if (h.begin < 0 || h.end <= h.begin || h.end - h.begin > (1LL << 40) || h.arms == 0 || h.arms > 4096 ||
      h.fields > 4096 || h.inputs > 4096)
    throw bad("the checkpoint header's range or layout is impossible");
  bytes = sizeof magic + 8 + frame[0];
  return h;
}

}  // namespace

ByteReader buffered_reader(ByteReader raw, uint64_t size) {
  struct Window {
    std::vector<char> bytes;
    uint64_t start = 0;
  };
  auto w = std::make_shared<Window>();
  return [raw = std::move(raw), size, w](uint64_t at, void* buf, size_t n) {
    if (n > kReadWindow) return raw(at, buf, n);
    if (at < w->start || at + n > w->start + w->bytes.size()) {
      if (at >= size) return false;
      w->bytes.resize(static_cast<size_t>(std::min<uint64_t>(kReadWindow, size - at)));
      w->start = at;
      if (!raw(at, w->bytes.data(), w->bytes.size())) {
        w->bytes.clear();
        return false;
      }
      if (at + n > w->start + w->bytes.size()) return false;
    }
    std::memcpy(buf, w->bytes.data() + (at - w->start), n);
    return true;
  };
}

CheckpointHeader read_checkpoint_header(const ByteReader& read, uint64_t size, const std::string& origin) {
  uint64_t bytes = 0;
  return parse_header(read, size, printable(origin), bytes);
}

bool is_checkpoint(const ByteReader& read, uint64_t size) {
  char magic[sizeof kMagic];
  return size >= sizeof magic && read(0, magic, sizeof magic) &&
         (std::memcmp(magic, kMagic, sizeof magic) == 0 || std::memcmp(magic, kMagicLayout1, sizeof magic) == 0);
}

namespace {

/// Reads of an open file stream at any offset.
ByteReader stream_reader(std::ifstream& in) {
  return [&in](uint64_t at, void* buf, size_t n) {
    in.clear();
    in.seekg(static_cast<std::streamoff>(at));
    in.read(static_cast<char*>(buf), static_cast<std::streamsize>(n));
    return static_cast<size_t>(in.gcount()) == n;
  };
}

}  // namespace

bool is_checkpoint_file(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return false;
  std::ifstream in(path, std::ios::binary);
  return in && is_checkpoint(stream_reader(in), static_cast<uint64_t>(st.st_size));
}

CheckpointSummary summarize_checkpoint_file(const std::string& path) {
  const long long size = check_input_regular_file(path, "checkpoint");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(printable(path) + ": cannot open the checkpoint");
  const ByteReader read = stream_reader(in);
  CheckpointSummary s;
  const ByteReader read_fast = buffered_reader(read, static_cast<uint64_t>(size));
  s.header = read_checkpoint_header(read_fast, static_cast<uint64_t>(size), path);
  const CheckpointScan scan =
      scan_checkpoint(read_fast, static_cast<uint64_t>(size), path, s.header, [](CheckpointRow&&, uint64_t) {});
  s.rows = scan.rows;
  s.torn_tail = scan.torn_tail;
  return s;
}

CheckpointHeader checkpoint_header_of(const Campaign& c, long long begin, long long end) {
  CheckpointHeader h;
  h.campaign_hash = c.hash();
  h.begin = begin;
  h.end = end;
  h.arms = static_cast<uint32_t>(c.arms.size());
  h.fields = static_cast<uint32_t>(metric_fields().size());
  h.inputs = static_cast<uint32_t>(c.input_names().size());
  h.samples = c.samples;
  h.design_hash = c.hash(false);
  return h;
}

std::string encode_checkpoint_header(const CheckpointHeader& h) {
  Writer w;
  w.put_string(h.campaign_hash);
  w.put(h.begin);
  w.put(h.end);
  w.put(h.arms);
  w.put(h.fields);
  w.put(h.inputs);
  w.put(h.samples);
  w.put_string(h.design_hash);
  return std::string(kMagic, sizeof kMagic) + framed(w.s);
}

std::string encode_checkpoint_row(const CheckpointRow& row) {
  Writer w;
  w.put(row.index);
  w.put(row.grid_point);
  w.put(static_cast<uint32_t>(row.inputs.size()));
  for (double v : row.inputs) w.put(v);
  w.put(static_cast<uint32_t>(row.arms.size()));
  for (const SampleResult& s : row.arms) {
    w.put(static_cast<int32_t>(s.status));
    w.put(static_cast<int32_t>(s.outcome));
    w.put_string(s.message.size() > kMaxMessageBytes ? s.message.substr(0, kMaxMessageBytes) : s.message);
    w.put(static_cast<uint32_t>(s.metrics.size()));
    for (double v : s.metrics) w.put(v);
    w.put(s.performance);
  }
  return framed(w.s);
}

void check_sample_result(const SampleResult& r, size_t fields, const std::string& where) {
  const int status = static_cast<int>(r.status), outcome = static_cast<int>(r.outcome);
  if (status < 0 || status > static_cast<int>(RunStatus::BudgetExceeded))
    throw InputError(where + ": status " + std::to_string(status) + " is not a run status (0-3)");
  if (outcome < 0 || outcome >= kOutcomes)
    throw InputError(where + ": outcome " + std::to_string(outcome) + " is not an outcome (0-" +
                     std::to_string(kOutcomes - 1) + ")");
  const Outcome expected_failure = r.status == RunStatus::InvalidInput ? Outcome::InvalidDraw : Outcome::Failed;
  const bool ok = r.status == RunStatus::Ok ? r.outcome != Outcome::Failed && r.outcome != Outcome::InvalidDraw
                                            : r.outcome == expected_failure;
  static const char* const kStatus[] = {"ok", "invalid input", "solver failure", "budget exceeded"};
  if (!ok)
    throw InputError(where + ": outcome " + outcome_name(r.outcome) + " cannot go with status " +
                     std::to_string(status) + " (" + kStatus[status] + ")");
  if (r.metrics.size() != fields)
    throw InputError(where + ": " + std::to_string(r.metrics.size()) + " metrics where the campaign has " +
                     std::to_string(fields));
  if (r.message.size() > kMaxMessageBytes)
    throw InputError(where + ": a message of " + std::to_string(r.message.size()) + " bytes");
}

CheckpointScan scan_checkpoint(const ByteReader& read, uint64_t size, const std::string& origin,
                               const CheckpointHeader& expect,
                               const std::function<void(CheckpointRow&&, uint64_t offset)>& row) {
  const std::string shown = printable(origin);
  auto bad = [&](const std::string& why) { return InputError(shown + ": " + why); };
  uint64_t header_bytes = 0;
  CheckpointScan scan;
  scan.header = parse_header(read, size, shown, header_bytes);
  const CheckpointHeader& h = scan.header;
  if (h.campaign_hash != expect.campaign_hash && h.design_hash == expect.design_hash && h.samples != expect.samples)
    throw bad("checkpoint of this campaign with samples = " + std::to_string(h.samples) + ", where this sweep has " +
              std::to_string(expect.samples) + ": resume it with --samples " + std::to_string(h.samples) +
              " (as it was started), or run the new count into another -o; --force starts over and discards its "
              "finished samples");
  if (h.campaign_hash != expect.campaign_hash)
    throw bad("checkpoint of a different campaign (campaign_hash " + printable(h.campaign_hash) + ", this one " +
              expect.campaign_hash + ": the campaign file, its base case or the tethersim version changed): resume it "
              "with what it was started with, or run this campaign into another -o; --force starts over and discards "
              "its finished samples");
  if (h.begin != expect.begin || h.end != expect.end)
    throw bad("checkpoint of samples " + std::to_string(h.begin) + ":" + std::to_string(h.end) + ", this sweep runs " +
              std::to_string(expect.begin) + ":" + std::to_string(expect.end) + "; resume with the same --range");
  if (h.arms != expect.arms || h.fields != expect.fields || h.inputs != expect.inputs)
    throw bad("checkpoint of another layout (arms, metrics or inputs differ: another version?)");
  uint64_t at = header_bytes;
  scan.good_bytes = at;
  std::vector<unsigned char> seen(static_cast<size_t>(h.end - h.begin), 0);
  while (at < size) {
    const std::string where = shown + ", record " + std::to_string(scan.rows) + " at byte " + std::to_string(at);
    uint32_t f[2];
    const bool framed_whole = size - at >= 8 && read(at, f, sizeof f) && f[0] <= kMaxRecordBytes && at + 8 + f[0] <= size;
    std::string body;
    bool crc_ok = false;
    if (framed_whole) {
      body.assign(f[0], '\0');
      crc_ok = read(at + 8, body.data(), body.size()) && crc_of(body) == f[1] && f[0] > 0;
    }
    if (!crc_ok) {
      // A record cut short, or the zeros a crash leaves past the data: the tail.
      if (!framed_whole || at + 8 + f[0] == size || all_zero(read, at, size)) {
        scan.torn_tail = true;
        break;
      }
      throw InputError(where + ": damaged (its CRC-32 does not match) with whole records after it");
    }
    CheckpointRow r = decode_row(body, where, h);
    unsigned char& s = seen[static_cast<size_t>(r.index - h.begin)];
    if (s) throw InputError(where + ": sample " + std::to_string(r.index) + " appears twice");
    s = 1;
    row(std::move(r), at);
    at += 8 + f[0];
    scan.good_bytes = at;
    ++scan.rows;
  }
  return scan;
}

CheckpointRow read_checkpoint_row(const ByteReader& read, uint64_t offset, const std::string& origin,
                                  const CheckpointHeader& expect) {
  const std::string where = printable(origin) + ", record at byte " + std::to_string(offset);
  uint32_t f[2];
  if (!read(offset, f, sizeof f) || f[0] > kMaxRecordBytes) throw InputError(where + ": cut short");
  std::string body(f[0], '\0');
  if (!read(offset + 8, body.data(), body.size()) || crc_of(body) != f[1])
    throw InputError(where + ": damaged (its CRC-32 does not match)");
  return decode_row(body, where, expect);
}

}  // namespace tethersim
