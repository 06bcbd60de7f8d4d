// The Python module `tethersim` over the C++ core (pybind11): cases read and
// set with the schema's validation, runs with every time series as numpy
// arrays named as in the HDF5 run file, the linearised model, campaigns.
// The GIL is released while a run integrates; Ctrl-C interrupts it.
#include <pybind11/complex.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <complex>
#include <condition_variable>
#include <mutex>
#include <thread>
#include <memory>
#include <sstream>
#include <toml++/toml.h>

#include "tethersim/analysis/linearize.hpp"
#include "tethersim/campaign/campaign.hpp"
#include "tethersim/errors.hpp"
#include "tethersim/io/case_reader.hpp"
#include "tethersim/io/case_schema.hpp"
#include "tethersim/io/run_writer.hpp"
#include "tethersim/io/summary.hpp"
#include "tethersim/numerics/simulation.hpp"
#include "tethersim/version.hpp"

namespace py = pybind11;
using namespace tethersim;

namespace {

/// A Python value as the TOML text of a --set override: bool (numpy's
/// too), any integer (int, numpy.int64: anything with __index__), any real
/// (float, numpy.float32), or a sequence of them.
std::string toml_text(const std::string& key, const py::handle& v) {
  const std::string type = py::str(py::type::of(v).attr("__name__")).cast<std::string>();
  if (PyBool_Check(v.ptr()) || type == "bool_") return py::bool_(py::reinterpret_borrow<py::object>(v)) ? "true" : "false";
  if (PyIndex_Check(v.ptr()) && !PyFloat_Check(v.ptr())) {
    const py::object i = py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr()));
    if (!i) throw py::error_already_set();
    int overflow = 0;
    const long long x = PyLong_AsLongLongAndOverflow(i.ptr(), &overflow);
    if (overflow != 0)
      throw py::value_error("case key '" + key + "': the integer " + py::str(i).cast<std::string>() +
                            " does not fit in 64 bits");
    return std::to_string(x);
  }
  if (PyFloat_Check(v.ptr()) || (!py::isinstance<py::str>(v) && py::hasattr(v, "__float__") &&
                                 !py::isinstance<py::sequence>(v))) {
    std::ostringstream s;
    s.precision(17);
    s << py::float_(py::reinterpret_borrow<py::object>(v)).cast<double>();
    std::string t = s.str();
    if (t.find_first_of(".eEn") == std::string::npos) t += ".0";  // a float stays a float
    return t;
  }
  if (py::isinstance<py::str>(v)) return toml_string(v.cast<std::string>());  // a choice (controller.type)
  if (py::isinstance<py::sequence>(v) && !py::isinstance<py::bytes>(v)) {
    std::string t = "[";
    for (const py::handle& x : v.cast<py::sequence>()) t += (t.size() > 1 ? ", " : "") + toml_text(key, x);
    return t + "]";
  }
  throw py::value_error("case key '" + key + "': expected a number, a boolean, a name or a list of numbers, got " +
                        py::str(py::type::of(v)).cast<std::string>());
}

/// A path argument: str, bytes or os.PathLike (pathlib.Path); ValueError
/// for an embedded NUL, which the C library would read as the path's end.
std::string path_arg(const py::object& p, const char* what) {
  py::object f;
  try {
    f = py::module_::import("os").attr("fspath")(p);
  } catch (const py::error_already_set&) {
    throw py::type_error(std::string(what) + ": expected a path (str, bytes or os.PathLike), got " +
                         py::str(py::type::of(p)).cast<std::string>());
  }
  const std::string s = py::isinstance<py::bytes>(f) ? f.cast<std::string>() : f.cast<std::string>();
  if (s.find('\0') != std::string::npos)
    throw py::value_error(std::string(what) + ": the path has an embedded NUL character");
  return s;
}

/// A validated case. Setting a key re-reads the whole case with that
/// override, so every check of the case reader applies.
class PyCase {
 public:
  explicit PyCase(Case c) : c_(std::move(c)) {}
  const Case& get() const { return c_; }

  py::object item(const std::string& key) const {
    // "key[i]": one component of a vector key, as --set and the dispersions name it.
    if (const size_t lb = key.find('['); lb != std::string::npos) {
      const std::string name = key.substr(0, lb), index = key.substr(lb + 1);
      const KeySpec* k = find_key(name);
      if (!k || (k->kind != KeyKind::Vector3 && k->kind != KeyKind::Vector4))
        throw py::key_error("'" + name + "' is not a vector case key; key[i] names one component of one");
      const py::list v = item(name).cast<py::list>();
      if (index.size() != 2 || index[1] != ']' || index[0] < '0' || index[0] - '0' >= static_cast<int>(v.size()))
        throw py::key_error("'" + key + "': expected a component index in [0, " + std::to_string(v.size() - 1) + "]");
      return v[static_cast<size_t>(index[0] - '0')];
    }
    if (!find_key(key)) throw py::key_error("unknown case key '" + key + "' (tethersim keys lists them)");
    const toml::table t = toml::parse(c_.toml);
    const toml::node_view<const toml::node> n = t.at_path(key);
    if (!n) {
      const KeySpec* k = find_key(key);
      if (!k->default_value) return py::none();
      return std::visit(
          [k](const auto& x) -> py::object {
            using T = std::decay_t<decltype(x)>;
            if constexpr (std::is_arithmetic_v<T> || std::is_same_v<T, std::string>) {
              return py::cast(x);
            } else {  // an Eigen vector: a list, as a value from the file (a diagonal tensor: 3 numbers)
              const Eigen::Index n = k->kind == KeyKind::Inertia && x.tail(3).isZero(0.0) ? 3 : x.size();
              py::list l;
              for (Eigen::Index i = 0; i < n; ++i) l.append(x[i]);
              return std::move(l);
            }
          },
          *k->default_value);
    }
    if (auto b = n.value<bool>(); n.is_boolean()) return py::bool_(*b);
    if (n.is_integer()) return py::int_(*n.value<int64_t>());
    if (n.is_floating_point()) return py::float_(*n.value<double>());
    if (n.is_string()) return py::str(*n.value<std::string>());
    if (const toml::array* a = n.as_array()) {
      py::list l;
      for (const toml::node& x : *a) l.append(x.value<double>().value_or(0.0));
      return std::move(l);
    }
    return py::none();
  }

  void set_item(const std::string& key, const py::handle& value) {
    c_ = parse(c_.toml, c_.source_path, {key + "=" + toml_text(key, value)});
  }

  static Case parse(const std::string& text, const std::string& origin, const std::vector<std::string>& sets) {
    return parse_case(text, origin, sets);
  }

 private:
  Case c_;
};

std::vector<std::string> overrides_of(const py::dict& d) {
  std::vector<std::string> sets;
  for (const auto& [k, v] : d) {
    const std::string key = py::str(k);
    sets.push_back(key + "=" + toml_text(key, v));
  }
  return sets;
}

PyCase read_case_py(const py::object& path, const py::dict& overrides) {
  return PyCase(read_case(path_arg(path, "path"), overrides_of(overrides)));
}

py::object json_to_py(const nlohmann::json& j) { return py::module_::import("json").attr("loads")(j.dump()); }

/// Runs with the GIL released. On the main thread a Ctrl-C (SIGINT) is seen
/// every 50 ms of wall time, ends the run, and raises KeyboardInterrupt.
RunResult run_released(const Case& c, bool store_series) {
  const py::object threading = py::module_::import("threading");
  const bool main_thread = threading.attr("current_thread")().is(threading.attr("main_thread")());
  std::atomic<bool> cancel{false};
  bool interrupted = false;
  RunOptions opt;
  opt.cancel = &cancel;
  opt.store_series = store_series;
  auto last = std::chrono::steady_clock::now();
  if (main_thread)
    opt.progress = [&](double, double) {
      const auto now = std::chrono::steady_clock::now();
      if (now - last < std::chrono::milliseconds(50)) return;
      last = now;
      py::gil_scoped_acquire gil;
      if (PyErr_CheckSignals() != 0) {
        interrupted = true;
        cancel = true;
      }
    };
  RunResult r;
  std::string failure;
  bool input_error = false;
  {
    py::gil_scoped_release release;
    try {
      r = simulate(c, opt);
    } catch (const InterruptedError& e) {
      failure = e.what();
    } catch (const InputError& e) {
      input_error = true;
      failure = e.what();
    } catch (const std::exception& e) {
      failure = e.what();
    }
  }
  if (interrupted) throw py::error_already_set();  // the KeyboardInterrupt PyErr_CheckSignals set
  if (input_error) throw py::value_error(failure);
  if (!failure.empty()) throw std::runtime_error("run failed: " + failure);
  return r;
}

/// What tethersim.run returns: the run --json metrics, the solver counters,
/// the events, and every series as a read-only numpy array over the C++
/// result (no copy), named as in the HDF5 run file.
py::dict run_py(const PyCase& pc) {
  auto result = std::make_shared<RunResult>(run_released(pc.get(), true));
  auto datasets = std::make_shared<std::vector<SeriesDataset>>(series_datasets(*result));
  // The capsule keeps the result and the owned (padded) arrays alive as long as any array.
  auto* keep = new std::pair<std::shared_ptr<RunResult>, std::shared_ptr<std::vector<SeriesDataset>>>(result, datasets);
  py::capsule owner(keep, [](void* p) {
    delete static_cast<std::pair<std::shared_ptr<RunResult>, std::shared_ptr<std::vector<SeriesDataset>>>*>(p);
  });
  py::dict series, units;
  for (const SeriesDataset& d : *datasets) {
    std::vector<py::ssize_t> shape(d.shape.begin(), d.shape.end());
    py::array_t<double> a(shape, d.values().data(), owner);
    a.attr("flags").attr("writeable") = false;
    series[py::str(d.path)] = a;
    units[py::str(d.path)] = d.unit;
  }
  const nlohmann::json summary = run_summary_json(pc.get(), *result);
  py::dict out;
  out["metrics"] = json_to_py(summary);
  out["solver"] = json_to_py(summary.at("solver"));
  py::list events;
  for (const Event& e : result->events)
    events.append(py::dict(py::arg("time") = e.time, py::arg("kind") = event_kind_name(e.kind), py::arg("detail") = e.detail));
  out["events"] = events;
  out["series"] = series;
  out["units"] = units;
  return out;
}

py::dict linearize_py(const PyCase& pc) {
  const nlohmann::json j = linearize_json(pc.get());
  py::dict d = json_to_py(j);
  const py::object np = py::module_::import("numpy");
  for (const char* k : {"A", "B", "C"}) d[k] = np.attr("array")(d[k]);
  py::list poles;
  for (const auto& p : j.at("poles")) poles.append(std::complex<double>(p.at(0).get<double>(), p.at(1).get<double>()));
  d["poles"] = np.attr("array")(poles);
  return d;
}

/// Runs a sweep on a thread of its own while this thread, holding the GIL
/// only to look, sees a Ctrl-C (SIGINT) every 50 ms of wall time: the sweep
/// stops as `tethersim sweep` does on SIGINT, its checkpoint resumable
/// (resume=True), and KeyboardInterrupt is raised.
/// run_sweep on a thread of its own, the GIL released; Python's signals are
/// checked every 50 ms, and a Ctrl-C sets `cancel` and raises
/// KeyboardInterrupt once the sweep has stopped.
SweepSummary sweep_interruptibly(const Campaign& c, const SweepOptions& opt, std::atomic<bool>& cancel) {
  SweepSummary s;
  std::exception_ptr failure;
  bool interrupted = false;
  {
    std::mutex m;
    std::condition_variable cv;
    bool finished = false;
    py::gil_scoped_release release;
    std::thread worker([&] {
      try {
        s = run_sweep(c, opt);
      } catch (...) {
        failure = std::current_exception();
      }
      std::lock_guard<std::mutex> l(m);
      finished = true;
      cv.notify_all();
    });
    std::unique_lock<std::mutex> l(m);
    while (!cv.wait_for(l, std::chrono::milliseconds(50), [&] { return finished; })) {
      if (interrupted) continue;
      l.unlock();
      {
        py::gil_scoped_acquire gil;
        if (PyErr_CheckSignals() != 0) {
          interrupted = true;
          cancel = true;
        }
      }
      l.lock();
    }
    l.unlock();
    worker.join();
  }
  if (interrupted) throw py::error_already_set();  // the KeyboardInterrupt PyErr_CheckSignals set
  if (failure) std::rethrow_exception(failure);
  if (s.interrupted) throw std::runtime_error("sweep interrupted; the checkpoint resumes with resume=True");
  return s;
}

py::dict sweep_py(const py::object& campaign_arg, const py::object& output_arg, const py::object& threads_arg,
                  const py::object& samples_arg, bool resume, bool force) {
  const std::string campaign = path_arg(campaign_arg, "campaign");
  const std::string output = path_arg(output_arg, "output");
  auto count = [](const py::object& v, const char* name, long long hi) {
    if (PyBool_Check(v.ptr()) || !PyIndex_Check(v.ptr()))
      throw py::type_error(std::string(name) + ": expected an integer, got " + py::str(py::type::of(v)).cast<std::string>());
    int overflow = 0;
    const long long x = PyLong_AsLongLongAndOverflow(py::reinterpret_steal<py::object>(PyNumber_Index(v.ptr())).ptr(), &overflow);
    if (overflow != 0 || x < 1 || x > hi)
      throw py::value_error(std::string(name) + ": expected an integer in [1, " + std::to_string(hi) + "], got " +
                            py::str(v).cast<std::string>());
    return x;
  };
  const int threads = static_cast<int>(count(threads_arg, "threads", 1024));
  const long long samples = samples_arg.is_none() ? 0 : count(samples_arg, "samples", 10000000);
  const Campaign c = read_campaign(campaign, samples);
  check_output_path(output, {campaign, c.case_path});
  std::atomic<bool> cancel{false};
  SweepOptions opt;
  opt.output = output;
  opt.threads = threads;
  opt.resume = resume;
  opt.force = force;
  opt.cancel = &cancel;
  const SweepSummary s = sweep_interruptibly(c, opt, cancel);
  py::dict counts;
  for (size_t m = 0; m < c.arms.size(); ++m) {
    py::dict k;
    for (Outcome o : c.loss.outcomes()) k[outcome_name(o)] = s.counts[m][static_cast<size_t>(o)];
    counts[c.arms[m].name.c_str()] = k;
  }
  py::dict out;
  out["output"] = output;
  out["samples"] = s.total;
  out["samples_run_now"] = s.run_now;
  out["wall_time_s"] = s.wall_time_s;
  out["outcomes"] = counts;
  return out;
}

}  // namespace

PYBIND11_MODULE(tethersim, m) {
  prepare_hdf5();
  m.doc() = "tethersim: anti-impact tension control of a space-tethered combination (SI units throughout)";
  m.attr("__version__") = version();
  // Bad input (exit 2 on the command line) is a ValueError naming the key.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });
  py::class_<PyCase>(m, "Case", "A validated case; c[key] reads a case key, c[key] = value sets it with the "
                                 "reader's validation (ValueError naming the key and the expected range).")
      .def("__getitem__", &PyCase::item, py::arg("key"))
      .def("__setitem__", &PyCase::set_item, py::arg("key"), py::arg("value"))
      .def("keys", [](const PyCase&) {
        std::vector<std::string> k;
        for (const KeySpec& s : case_schema()) k.push_back(s.path);
        return k;
      }, "every case key, in the order of `tethersim keys`")
      .def_property_readonly("name", [](const PyCase& c) { return c.get().name; })
      .def_property_readonly("toml", [](const PyCase& c) { return c.get().toml; }, "the whole case as TOML")
      .def("__repr__", [](const PyCase& c) { return "<tethersim.Case '" + c.get().name + "'>"; });
  m.def("read_case", &read_case_py, py::arg("path"), py::arg("overrides") = py::dict(),
        "Reads a case file; overrides maps case keys to values (numbers, booleans, lists of 3 numbers). "
        "Raises ValueError naming the key for a bad key or value.");
  m.def("unit", [](const std::string& key) {
    const KeySpec* k = find_key(key);
    if (!k) throw py::key_error("unknown case key '" + key + "'");
    return k->unit;
  }, py::arg("key"), "SI unit of a case key");
  m.def("run", &run_py, py::arg("case"),
        "Simulates a case. Returns a dict: metrics (the run --json summary, units in the names), solver "
        "(IDA's counters), events (time [s], kind, detail), series (read-only numpy arrays named as in the "
        "HDF5 run file, e.g. 'tether/tension_drum' [N], time first) and units (per series). The GIL is "
        "released while it integrates; Ctrl-C raises KeyboardInterrupt.");
  m.def("linearize", &linearize_py, py::arg("case"),
        "The linearised model of eq. 11 (tethersim linearize --json): A, B, C and poles as numpy arrays, "
        "with the transfer function W(s), ranks and the cross-check.");
  m.def("sweep", &sweep_py, py::arg("campaign"), py::arg("output"), py::arg("threads") = 2,
        py::arg("samples") = py::none(), py::arg("resume") = false, py::arg("force") = false,
        "Runs a campaign file into the campaign HDF5 file `output` (str or os.PathLike) on `threads` OpenMP "
        "threads (1-1024); `samples` (1-1e7) replaces [campaign] samples. resume=True continues from the "
        "checkpoint OUTPUT.partial, force=True discards one. Ctrl-C stops it within 50 ms, leaves the "
        "checkpoint and raises KeyboardInterrupt. Returns the outcome counts per arm.");
}
