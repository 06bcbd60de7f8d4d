#pragma once
/// @file case_reader.hpp
/// Strict TOML case reading: an unknown or missing key, a wrong type, a
/// non-finite or out-of-range value is an InputError naming the file, the key
/// and what was expected. `--set KEY=VALUE` overrides are applied first.
#include <memory>
#include <string>
#include <vector>

#include "tethersim/io/case_schema.hpp"
#include "tethersim/model.hpp"

namespace tethersim {

/// A typed value of one case key, as a campaign's draw gives it: the same as
/// `--set KEY=setting_text(...)`, without the text.
struct KeySetting {
  std::string key;  ///< "section.key"
  KeyValue value;   ///< of the key's kind (double for a Real key, long long for an Integer, ...)
};

/// The "KEY=VALUE" text of a setting as `--set` takes it: numbers at full
/// precision (%.17g, which reads back to the same double), integers exact,
/// vectors as "[x, y, z]".
std::string setting_text(const KeySetting& s);

/// `s` as a TOML basic string, quoted and escaped (a choice's value).
std::string toml_string(const std::string& s);

/// Reads and validates a case file. `overrides` are "KEY=VALUE" strings whose
/// VALUE is a TOML value ("64", "[-2.0, 0, 0]", "true").
Case read_case(const std::string& path, const std::vector<std::string>& overrides = {});

/// A case file's TOML parsed once, for many cases that differ by their
/// overrides (a campaign's samples): with(o) is parse_case(text, origin, o),
/// the same case and the same messages, without parsing the text again.
/// Copies share the parsed table; with() may be called from several threads.
class ParsedCase {
 public:
  /// InputError on a TOML syntax error, as parse_case.
  ParsedCase(const std::string& toml_text, const std::string& origin);
  Case with(const std::vector<std::string>& overrides) const;

  /// This case with `fixed` applied before every later override: the base
  /// of one campaign arm. Its keys are read and range-checked here, once, so
  /// that with_settings() only checks the settings and the cross-key rules.
  ParsedCase overridden(const std::vector<std::string>& fixed) const;

  /// with(texts of `settings`), without formatting, parsing or printing TOML:
  /// the same case, the same checks and the same messages, except that
  /// Case::toml is left empty (ask with() for a case that is to be written).
  /// A setting of the wrong kind or an unknown key, or a base that is not
  /// valid on its own, takes the text path and gives its message.
  Case with_settings(const std::vector<KeySetting>& settings) const;

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

/// The key of a "KEY=VALUE" override as the reader applies it: the text
/// before the first '=', spaces around it trimmed.
std::string override_key(const std::string& text);

/// Throws InputError naming `path` and the `what` ("run file") unless it
/// exists and is a regular file (a FIFO would block the open, a device node
/// would be read as a file); returns its size in bytes.
long long check_input_regular_file(const std::string& path, const std::string& what);

/// The text of an input file (`what` names it in messages: "case file"):
/// stat first, a regular file of at most 16 MiB, read in chunks; otherwise an
/// InputError with the system's reason.
std::string read_input_file(const std::string& path, const std::string& what);

/// As read_case, from TOML text; `origin` names the source in messages.
Case parse_case(const std::string& toml_text, const std::string& origin,
                const std::vector<std::string>& overrides = {});

}  // namespace tethersim
