// libFuzzer target: the campaign parser and the sample draws.
//
// Input: campaign TOML text (its case path is resolved as given; the corpus
// points at the shipped cases). Any outcome but a valid Campaign or an
// InputError (exit 2 at the command line) is a bug. For a valid campaign the
// first samples are drawn and their cases built: a draw may be invalid (an
// InputError), never anything else.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "tethersim/campaign/campaign.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > (1u << 16)) return 0;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const tethersim::Campaign c = tethersim::parse_campaign(text, TETHERSIM_SOURCE_DIR "/cases/fuzz.toml");
    for (long long i = 0; i < std::min<long long>(3, c.total_samples()); ++i) {
      const tethersim::Draw d = tethersim::draw_sample(c, i);
      if (d.inputs.size() != c.input_names().size()) std::abort();
      std::vector<std::string> set = c.case_set;
      for (const tethersim::KeySetting& s : d.settings) set.push_back(tethersim::setting_text(s));
      try {
        tethersim::parse_case(c.case_text, c.case_path, set);
      } catch (const tethersim::InputError&) {
        // an invalid draw: recorded by the sweep
      }
    }
  } catch (const tethersim::InputError&) {
    // expected for bad input
  }
  return 0;
}
