#pragma once
/// @file ida_integrator.hpp
/// SUNDIALS IDA with a sparse KLU direct solver, behind an interface that
/// knows nothing of the physics. Only ida_integrator.cpp (and its vector
/// kernels, serial_vector_ops.cpp) include SUNDIALS.
/// One integrator (and its SUNContext) per thread.
#include <array>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include "tethersim/model.hpp"

namespace tethersim {

/// A DAE F(t, y, y') = 0 with an analytic sparse Jacobian and root functions.
/// Callbacks return 0 on success, > 0 for a recoverable failure (IDA retries
/// with a smaller step), < 0 for a fatal one. They must not throw.
class DaeSystem {
 public:
  virtual ~DaeSystem() = default;
  virtual int size() const = 0;
  virtual const std::vector<int64_t>& jacobian_col_ptr() const = 0;
  virtual const std::vector<int64_t>& jacobian_row_index() const = 0;
  virtual int residual(double t, const double* y, const double* yp, double* F) = 0;
  /// Values of dF/dy + cj dF/dy' in the pattern's order.
  virtual int jacobian(double t, double cj, const double* y, const double* yp, double* values) = 0;
  virtual int num_roots() const = 0;
  /// Root functions; an event is a falling zero crossing (rising ones are ignored).
  virtual int roots(double t, const double* y, const double* yp, double* g) = 0;
};

/// IDA's counters, accumulated over re-initialisations.
struct SolverCounters {
  long steps = 0;
  long residual_evals = 0;
  long jacobian_evals = 0;
  long nonlinear_iters = 0;
  long nonlinear_conv_fails = 0;
  long error_test_fails = 0;
  long linear_setups = 0;
  long root_evals = 0;
  long reinits = 0;
  double last_step = 0.0;   ///< last internal step size [s]
  double current_time = 0.0;  ///< time reached [s]

  /// Adds the counts of `o` (last_step and current_time stay).
  SolverCounters& operator+=(const SolverCounters& o);
};

/// One count of SolverCounters, by the name the run file, `run --json` and a
/// campaign's per-run datasets give it.
struct SolverCounterField {
  const char* name;
  long SolverCounters::*member;
  bool summarised;  ///< in `run --json` and a campaign's per-run metrics too
};

/// Every count, in the order of a campaign's datasets (the run file has all).
inline constexpr std::array<SolverCounterField, 9> kSolverCounterFields{{
    {"steps", &SolverCounters::steps, true},
    {"residual_evals", &SolverCounters::residual_evals, true},
    {"jacobian_evals", &SolverCounters::jacobian_evals, true},
    {"nonlinear_iters", &SolverCounters::nonlinear_iters, true},
    {"error_test_fails", &SolverCounters::error_test_fails, true},
    {"nonlinear_conv_fails", &SolverCounters::nonlinear_conv_fails, true},
    {"reinits", &SolverCounters::reinits, true},
    {"linear_setups", &SolverCounters::linear_setups, false},
    {"root_evals", &SolverCounters::root_evals, false},
}};

inline SolverCounters& SolverCounters::operator+=(const SolverCounters& o) {
  for (const SolverCounterField& f : kSolverCounterFields) this->*f.member += o.*f.member;
  return *this;
}

enum class StepStatus { Ok, StopTime, Root };

class IdaIntegrator {
 public:
  /// `abs_tol`, when not empty, holds one absolute tolerance per component
  /// (IDASVtolerances); otherwise opt.atol applies to all.
  IdaIntegrator(DaeSystem& sys, const SolverOptions& opt, double t0, const std::vector<double>& y0,
                const std::vector<double>& yp0, const std::vector<double>& differential_id,
                const std::vector<double>& abs_tol = {});
  ~IdaIntegrator();
  IdaIntegrator(const IdaIntegrator&) = delete;
  IdaIntegrator& operator=(const IdaIntegrator&) = delete;

  /// Consistent y' (differential states held) through IDACalcIC.
  void calc_ic(double t_next);
  /// Restart from a consistent (t, y, y') (IDAReInit, no IDACalcIC): after an
  /// event, with y' from the system itself. initial_step 0 lets IDA choose.
  void restart(double t, const double* y, const double* yp, double initial_step = 0.0);
  /// One internal step toward tout, never past the stop time.
  StepStatus step(double tout);
  void set_stop_time(double t);
  /// The k-th derivative of the interpolating polynomial at t (within the last step).
  void dky(double t, int k, double* out) const;
  /// Which roots were found at the last Root status: +1 rising, -1 falling, 0 none.
  std::vector<int> roots_found() const;

  double t() const { return t_; }
  const double* y() const;
  const double* yp() const;
  double* y_mut();
  double* yp_mut();
  SolverCounters counters() const;

  struct Impl;  ///< SUNDIALS objects; public only so the C callbacks can reach it

 private:
  std::unique_ptr<Impl> impl_;
  double t_ = 0.0;
};

}  // namespace tethersim
