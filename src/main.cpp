// tethersim command line: run, check, keys.
// Exit codes: 0 ok, 2 bad input, 1 run failure (solver, I/O).
#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <iostream>

#include "tethersim/case_reader.hpp"
#include "tethersim/case_schema.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/linearize.hpp"
#include "tethersim/run_writer.hpp"
#include "tethersim/simulation.hpp"
#include "tethersim/summary.hpp"

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void on_signal(int) { g_cancel.store(true); }

int cmd_run(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out, bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (!out.empty()) check_output_path(out);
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
    write_run_file(out, c, r);
    std::cerr << "tethersim: wrote " << out << "\n";
  }
  std::cerr << run_summary_text(c, r);
  if (json) std::cout << run_summary_json(c, r).dump(2) << std::endl;
  return 0;
}

int cmd_linearize(const std::string& case_path, const std::vector<std::string>& sets, const std::string& out,
                  bool json) {
  using namespace tethersim;
  const Case c = read_case(case_path, sets);
  if (!out.empty()) check_output_path(out);
  const nlohmann::json j = linearize_json(c);
  if (!out.empty()) {
    write_bode_file(out, c, transfer_function(linear_model(c.model)));
    std::cerr << "tethersim: wrote " << out << "\n";
  }
  std::cerr << linearize_text(j);
  if (json) std::cout << j.dump(2) << std::endl;
  return 0;
}

int cmd_check(const std::string& case_path, const std::vector<std::string>& sets, bool json) {
  const tethersim::Case c = tethersim::read_case(case_path, sets);
  std::cerr << case_path << ": valid case, " << c.model.tether.segments << " segment(s), t_end = " << c.solver.t_end
            << " s\n";
  if (json) std::cout << nlohmann::json{{"valid", true}, {"case", c.name}}.dump() << std::endl;
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // From the start: an interrupt ends a run with exit 1 and no output file.
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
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
    std::cerr << "tethersim: " << e.what() << "\n(see tethersim --help)\n";
    return 2;
  }
  try {
    if ((run_out->count() > 0 || lin_out->count() > 0) && out.empty())
      throw tethersim::InputError("-o: empty output path (expected a file path, e.g. -o run.h5)");
    if (*run) return cmd_run(case_path, sets, out, json);
    if (*check) return cmd_check(case_path, sets, json);
    if (*lin) return cmd_linearize(case_path, sets, out, json);
    if (*keys) {
      std::cout << tethersim::schema_markdown();
      return 0;
    }
  } catch (const tethersim::InputError& e) {
    std::cerr << "tethersim: error: " << e.what() << "\n";
    return 2;
  } catch (const tethersim::RunError& e) {
    std::cerr << "tethersim: run failed: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "tethersim: run failed: " << e.what() << "\n";
    return 1;
  }
  return 2;
}
