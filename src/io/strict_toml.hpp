#pragma once
/// @file strict_toml.hpp
/// The strict reading both input files share, cases and campaigns: TOML
/// parsed with the syntax error placed at its line and column, unknown keys
/// refused with the list of the known ones, and every value of the expected
/// type or an InputError naming the file, the key and what was expected.
#include <set>
#include <string>
#include <vector>

#define TOML_EXCEPTIONS 1
#include <toml++/toml.h>

namespace tethersim::strict_toml {

/// The table of `text`; InputError "ORIGIN:LINE:COLUMN: TOML syntax error: ..." otherwise.
toml::table parse(const std::string& text, const std::string& origin);

/// "a number", "an array", ... for messages.
std::string type_name(const toml::node& n);

/// InputError "ORIGIN: key 'KEY': WHAT".
[[noreturn]] void fail(const std::string& origin, const std::string& key, const std::string& what);

/// Refuses a key of `t` (at `where`, "" for the root) not in `allowed`.
void only_keys(const toml::table& t, const std::string& origin, const std::string& where,
               const std::set<std::string>& allowed);

/// The finite number at t[name] (an integer or a float).
double number(const toml::table& t, const std::string& origin, const std::string& where, const char* name);

/// The finite numbers of the array at t[name].
std::vector<double> numbers(const toml::table& t, const std::string& origin, const std::string& where,
                            const char* name);

/// The strings of the array at `n`; the message names `key` and `what` the array holds.
std::vector<std::string> strings(const toml::node& n, const std::string& origin, const std::string& key,
                                 const std::string& what);

}  // namespace tethersim::strict_toml
