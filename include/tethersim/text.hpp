#pragma once
/// @file text.hpp
/// Text that reaches a terminal from user input, and process-wide facts
/// read once.
#include <string>
#include <string_view>
#include <sys/types.h>

namespace tethersim {

/// `s` made safe to print in a message: C0 and C1 control characters, DEL
/// and NUL become \xNN escapes (no terminal escape sequence gets through),
/// and text longer than `max_bytes` is cut at a character boundary with a
/// note of its full length.
std::string printable(std::string_view s, size_t max_bytes = 200);

/// A number for a message: `precision` significant digits, "inf"/"-inf" spelled out.
std::string number_text(double x, int precision = 6);

/// A number at full precision (%.17g): TOML, XML and a message read it back
/// to the same double.
std::string exact_number_text(double x);

/// The process's umask, read once (from /proc/self/status where it is given)
/// without changing it, so threads never see a umask of 0.
mode_t process_umask();

}  // namespace tethersim
