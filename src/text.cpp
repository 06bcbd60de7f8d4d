#include "tethersim/text.hpp"

#include <sys/stat.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

namespace tethersim {

std::string exact_number_text(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.17g", x);
  return b;
}

std::string number_text(double x, int precision) {
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}

std::string printable(std::string_view s, size_t max_bytes) {
  std::string out;
  size_t end = s.size();
  if (end > max_bytes) {
    end = max_bytes;
    // Back off to the start of a UTF-8 sequence: never cut one in half.
    while (end > 0 && (static_cast<unsigned char>(s[end]) & 0xC0) == 0x80) --end;
  }
  out.reserve(end + 16);
  char esc[8];
  for (size_t i = 0; i < end; ++i) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    const bool c1 = c == 0xC2 && i + 1 < end && static_cast<unsigned char>(s[i + 1]) >= 0x80 &&
                    static_cast<unsigned char>(s[i + 1]) <= 0x9F;  // U+0080..U+009F
    if (c < 0x20 || c == 0x7F) {
      std::snprintf(esc, sizeof esc, "\\x%02X", c);
      out += esc;
    } else if (c1) {
      std::snprintf(esc, sizeof esc, "\\u%04X", static_cast<unsigned char>(s[i + 1]));
      out += esc;
      ++i;
    } else {
      out += static_cast<char>(c);
    }
  }
  if (end < s.size()) out += "... (" + std::to_string(s.size()) + " bytes)";
  return out;
}

mode_t process_umask() {
  static const mode_t mask = [] {
    std::ifstream in("/proc/self/status");
    std::string line;
    while (std::getline(in, line))
      if (line.rfind("Umask:", 0) == 0) return static_cast<mode_t>(std::stoul(line.substr(6), nullptr, 8));
    // No /proc: the classic read, which sets the umask for an instant.
    const mode_t m = ::umask(022);
    ::umask(m);
    return m;
  }();
  return mask;
}

}  // namespace tethersim
