// libFuzzer target: the case parser and the --set parser.
//
// Input: TOML text, optionally followed by a line "#--set" and then one
// KEY=VALUE override per line. Any outcome but a valid Case or an
// InputError (exit 2 at the command line) is a bug: another exception
// aborts, and the sanitizers catch memory and undefined-behaviour errors.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "tethersim/io/case_reader.hpp"
#include "tethersim/errors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size > (1u << 16)) return 0;
  const std::string input(reinterpret_cast<const char*>(data), size);
  std::string toml = input;
  std::vector<std::string> sets;
  const auto marker = input.find("\n#--set\n");
  if (marker != std::string::npos) {
    toml = input.substr(0, marker);
    size_t pos = marker + 8;
    while (pos <= input.size()) {
      const auto nl = input.find('\n', pos);
      const std::string line = input.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
      if (!line.empty()) sets.push_back(line);
      if (nl == std::string::npos) break;
      pos = nl + 1;
    }
  }
  try {
    const tethersim::Case c = tethersim::parse_case(toml, "fuzz.toml", sets);
    // A valid case re-reads from its own TOML to the same key values.
    const tethersim::Case again = tethersim::parse_case(c.toml, "fuzz-again.toml");
    if (again.model.tether.segments != c.model.tether.segments || again.solver.t_end != c.solver.t_end) std::abort();
  } catch (const tethersim::InputError&) {
    // expected for bad input
  }
  return 0;
}
