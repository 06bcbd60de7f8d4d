// tethersim command line: run, check, keys.
// Exit codes: 0 ok, 2 bad input, 1 run failure (solver, I/O).
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <iostream>

#include "tethersim/case_reader.hpp"
#include "tethersim/case_schema.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/linearize.hpp"
#include "tethersim/run_writer.hpp"
#include "tethersim/simulation.hpp"
#include "tethersim/summary.hpp"
#include "tethersim/text.hpp"

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void on_signal(int) { g_cancel.store(true); }

/// Writes to stdout and flushes; a failed write (a full disk, a closed pipe)
/// is a run failure, not a silent exit 0.
void emit(const std::string& text) {
  std::cout << text;
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0 || std::ferror(stdout))
    throw tethersim::RunError(std::string("cannot write to standard output: ") + std::strerror(errno));
}

int cmd_run(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out, bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (!out.empty()) check_output_path(out, {case_path});
  RunOptions opt;
  opt.cancel = &g_cancel;
  auto last = std::chrono::steady_clock::now();
  const auto start = last;
  opt.progress = [&](double t, double t_end) {
    const auto now = std::chrono::steady_clock::now();
    if (now - last < std::chrono::seconds(5)) return;
    last = now;
    const double el = std::chrono::duration<double>(now - start).count();
    std::fprintf(stderr, "tethersim: t = %.4g / %.4g s (%.0f%%), %.0f s elapsed\n", t, t_end, 100.0 * t / t_end, el);
  };
  opt.store_series = !out.empty();
  const RunResult r = simulate(c, opt);
  if (!out.empty()) {
    try {
      write_run_file(out, c, r, &g_cancel);
    } catch (const RunError& e) {
      throw RunError(std::string(e.what()) + " (after the run ended at t = " + std::to_string(r.metrics.t_final_s) +
                     " s, " + std::to_string(r.counters.steps) + " steps)");
    }
    std::cerr << "tethersim: wrote " << printable(out) << "\n";
  }
  std::cerr << run_summary_text(c, r);
  if (json) emit(run_summary_json(c, r).dump(2) + "\n");
  return 0;
}

int cmd_linearize(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out,
                  bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (!out.empty()) check_output_path(out, {case_path});
  const nlohmann::json j = linearize_json(c);
  const bool finite = j["finite"].get<bool>();
  const bool agrees = j["jacobian_check"]["agrees"].get<bool>();
  if (!out.empty() && finite) {
    write_bode_file(out, c, transfer_function(linear_model(c.model)), &g_cancel);
    std::cerr << "tethersim: wrote " << printable(out) << "\n";
  }
  std::cerr << linearize_text(j);
  if (json) emit(j.dump(2) + "\n");
  if (!finite) throw RunError("the linear model is not finite (NaN or infinity in A, B, C or W(s))" +
                              std::string(out.empty() ? "" : "; no Bode file written"));
  if (!agrees) {
    const bool at_rest = j["operating_point"]["drum_rate_rad_s"].get<double>() == 0.0;
    throw RunError("A disagrees with the Jacobian of the nonlinear residual (jacobian_check)" +
                   std::string(at_rest ? ": the drum is at rest at this operating point (delta v = 0), where the "
                                         "Coulomb friction's regularisation tanh(omega/omega_s) has a slope "
                                         "1/omega_s that eq. 11's constant sgn(omega) leaves out"
                                       : ""));
  }
  return 0;
}

int cmd_check(const std::string& case_path, const std::vector<std::string>& sets, bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  // What check accepts starts: the plant, its initial state and IDA's
  // consistent initial conditions are built as a run builds them.
  try {
    check_start(c);
  } catch (const RunError& e) {
    throw InputError(printable(case_path) + ": the case cannot start: " + e.what());
  }
  std::cerr << printable(case_path) << ": valid case, " << c.model.tether.segments << " segment(s), t_end = " << c.solver.t_end
            << " s\n";
  if (json) emit(nlohmann::json{{"valid", true}, {"case", c.name}}.dump() + "\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // From the start: an interrupt ends a run with exit 1 and no output file.
  // A closed terminal (SIGHUP) is an interrupt too.
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGHUP, on_signal);
  tethersim::process_umask();  // read once, before anything could run in threads
  CLI::App app{"tethersim: anti-impact tension control of a space-tethered combination"};
  app.require_subcommand(1);
  app.set_version_flag("--version", TETHERSIM_VERSION);

  std::string case_path, out;
  std::vector<std::string> sets;
  bool json = false;

  auto* run = app.add_subcommand("run", "simulate a case; write HDF5 with -o");
  run->add_option("case", case_path, "case file (TOML)")->required();
  auto* run_out = run->add_option("-o,--output", out, "HDF5 run file to write");
  run->add_option("--set", sets, "override a case key: KEY=VALUE (TOML value)")->take_all();
  run->add_flag("--json", json, "print the run summary as one JSON object on stdout");

  auto* lin = app.add_subcommand("linearize", "linearised model, controllability, observability, W(s) (paper §3)");
  lin->add_option("case", case_path, "case file (TOML)")->required();
  auto* lin_out = lin->add_option("-o,--output", out, "HDF5 file for the Bode data of W(s)");
  lin->add_option("--set", sets, "override a case key: KEY=VALUE")->take_all();
  lin->add_flag("--json", json, "print the analysis as one JSON object on stdout");

  auto* check = app.add_subcommand("check", "validate a case, run nothing");
  check->add_option("case", case_path, "case file (TOML)")->required();
  check->add_option("--set", sets, "override a case key: KEY=VALUE")->take_all();
  check->add_flag("--json", json, "print {\"valid\": true} on success");

  auto* keys = app.add_subcommand("keys", "print the case-key reference as a Markdown table");

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::cerr << "tethersim: " << tethersim::printable(e.what(), 2000) << "\n(see tethersim --help)\n";
    return 2;
  }
  try {
    if ((run_out->count() > 0 || lin_out->count() > 0) && out.empty())
      throw tethersim::InputError("-o: empty output path (expected a file path, e.g. -o run.h5)");
    if (*run) return cmd_run(case_path, sets, out, json);
    if (*check) return cmd_check(case_path, sets, json);
    if (*lin) return cmd_linearize(case_path, sets, out, json);
    if (*keys) {
      emit(tethersim::schema_markdown());
      return 0;
    }
  } catch (const tethersim::InputError& e) {
    std::cerr << "tethersim: error: " << tethersim::printable(e.what(), 4000) << "\n";
    return 2;
  } catch (const tethersim::RunError& e) {
    std::cerr << "tethersim: run failed: " << tethersim::printable(e.what(), 4000) << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "tethersim: run failed: " << tethersim::printable(e.what(), 4000) << "\n";
    return 1;
  }
  return 2;
}
