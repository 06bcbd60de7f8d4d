#pragma once
// Running the tethersim binary from a test, as a user would from a shell.
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

namespace tethersim::testing {

struct CliResult {
  int code;             ///< exit status, -1 when the process did not exit
  std::string out, err; ///< stdout (empty when redirected elsewhere) and stderr
};

/// A scratch directory of this test process: tmp/tethersim_<tag>_<pid>. It
/// is empty at its first use in the process (what an earlier process of the
/// same pid left there is removed: a stale output would pass a test that
/// expects none) and is removed when the process exits.
inline std::filesystem::path scratch_dir(const std::string& tag) {
  struct Owned {
    std::set<std::filesystem::path> dirs;
    ~Owned() {
      for (const std::filesystem::path& d : dirs) {
        std::error_code ec;
        std::filesystem::remove_all(d, ec);
      }
    }
  };
  static Owned owned;
  std::filesystem::path d =
      std::filesystem::temp_directory_path() / ("tethersim_" + tag + "_" + std::to_string(::getpid()));
  if (owned.dirs.insert(d).second) std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

/// Runs the binary with `args` (shell words) and stdin from /dev/null; its
/// output goes through files in `dir`, stdout to `stdout_to` instead when given.
inline CliResult run_cli(const std::string& args, const std::filesystem::path& dir,
                         const std::string& stdout_to = "") {
  const std::string out = stdout_to.empty() ? (dir / "out").string() : stdout_to;
  const std::string cmd =
      std::string(TETHERSIM_BINARY) + " " + args + " >" + out + " 2>" + (dir / "err").string() + " </dev/null";
  const int st = std::system(cmd.c_str());
  return {WIFEXITED(st) ? WEXITSTATUS(st) : -1, stdout_to.empty() ? slurp(dir / "out") : "", slurp(dir / "err")};
}

}  // namespace tethersim::testing
