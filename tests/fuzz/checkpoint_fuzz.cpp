// libFuzzer target: the checkpoint journal's reader.
//
// Input: the bytes of a checkpoint file (the corpus holds checkpoints of a
// two-arm campaign of 64 samples whose hash is "fuzz-campaign"). Any outcome
// but a scan, whose every row reads back the same at its offset, or an
// InputError (exit 2 at the command line) is a bug.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>

#include "tethersim/campaign/checkpoint.hpp"
#include "tethersim/errors.hpp"

namespace {

tethersim::CheckpointHeader expected() {
  tethersim::CheckpointHeader h;
  h.campaign_hash = "fuzz-campaign";
  h.begin = 0;
  h.end = 64;
  h.arms = 2;
  h.fields = static_cast<uint32_t>(tethersim::metric_fields().size());
  h.inputs = 1;
  return h;
}

}  // namespace

// With TETHERSIM_FUZZ_SEEDS=DIR set, writes seed checkpoints made by the
// project's own encoder (so they follow the layout) into DIR and exits.
extern "C" int LLVMFuzzerInitialize(int*, char***) {
  using namespace tethersim;
  const char* dir = std::getenv("TETHERSIM_FUZZ_SEEDS");
  if (!dir) return 0;
  const CheckpointHeader h = expected();
  std::string whole = encode_checkpoint_header(h);
  for (int k = 0; k < 6; ++k) {
    CheckpointRow r;
    r.index = 7 * k;
    r.inputs = {100.0 + k};
    for (int a = 0; a < 2; ++a) {
      SampleResult s;
      s.status = k == 3 ? RunStatus::SolverFailure : RunStatus::Ok;
      s.outcome = k == 3 ? Outcome::Failed : static_cast<Outcome>(k % 5);
      s.message = k == 3 ? "IDA failed at t = 1.5 s" : "";
      s.metrics.assign(h.fields, 0.25 * k);
      r.arms.push_back(s);
    }
    whole += encode_checkpoint_row(r);
    std::ofstream(std::string(dir) + "/rows" + std::to_string(k + 1), std::ios::binary) << whole;
  }
  std::ofstream(std::string(dir) + "/header_only", std::ios::binary) << encode_checkpoint_header(h);
  std::exit(0);
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace tethersim;
  const CheckpointHeader expect = expected();
  const ByteReader read = [&](uint64_t at, void* buf, size_t n) {
    if (at > size || n > size - at) return false;
    std::memcpy(buf, data + at, n);
    return true;
  };
  try {
    std::vector<std::pair<uint64_t, CheckpointRow>> rows;
    const CheckpointScan scan = scan_checkpoint(read, size, "fuzz.partial", expect, [&](CheckpointRow&& r, uint64_t at) {
      rows.emplace_back(at, std::move(r));
    });
    if (scan.good_bytes > size || static_cast<size_t>(scan.rows) != rows.size()) std::abort();
    for (const auto& [at, r] : rows) {
      const CheckpointRow again = read_checkpoint_row(read, at, "fuzz.partial", expect);
      if (again.index != r.index || again.arms.size() != expect.arms || r.index < 0 || r.index >= 64) std::abort();
      if (encode_checkpoint_row(again) != encode_checkpoint_row(r)) std::abort();
    }
  } catch (const InputError&) {
    // expected for a damaged or foreign checkpoint
  }
  return 0;
}
