#include "tethersim/numerics/ida_integrator.hpp"

#include <ida/ida.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include <algorithm>
#include <cstring>
#include <sstream>

#include "numerics/serial_vector_ops.hpp"
#include "tethersim/errors.hpp"

namespace tethersim {

static_assert(sizeof(sunindextype) == sizeof(int64_t), "tethersim expects SUNDIALS with 64-bit indices");

/// SUNLinSol_KLUSetOrdering's code for AMD (sunlinsol_klu.h names only the default).
constexpr int kKluOrderingAmd = 0;

struct IdaIntegrator::Impl {
  DaeSystem* sys = nullptr;
  SUNContext ctx = nullptr;
  N_Vector yy = nullptr, yp = nullptr, id = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;
  void* mem = nullptr;
  std::exception_ptr pending;     ///< exception caught inside a callback
  std::string last_message;       ///< IDA's last error message
  SolverCounters done;            ///< counters of finished segments (before the last reinit)

  // Every SUNDIALS return code goes through here.
  void check(int flag, const char* fn) const {
    if (flag >= 0) return;
    std::ostringstream s;
    s << fn << " failed with flag " << flag;
    if (!last_message.empty()) s << ": " << last_message;
    throw RunError(s.str());
  }
  void rethrow_pending() {
    if (pending) {
      auto p = pending;
      pending = nullptr;
      std::rethrow_exception(p);
    }
  }
  SolverCounters live() const {
    SolverCounters c;
    long v = 0;
    IDAGetNumSteps(mem, &v), c.steps = v;
    IDAGetNumResEvals(mem, &v), c.residual_evals = v;
    IDAGetNumJacEvals(mem, &v), c.jacobian_evals = v;
    IDAGetNumNonlinSolvIters(mem, &v), c.nonlinear_iters = v;
    IDAGetNumNonlinSolvConvFails(mem, &v), c.nonlinear_conv_fails = v;
    IDAGetNumErrTestFails(mem, &v), c.error_test_fails = v;
    IDAGetNumLinSolvSetups(mem, &v), c.linear_setups = v;
    IDAGetNumGEvals(mem, &v), c.root_evals = v;
    IDAGetLastStep(mem, &c.last_step);
    IDAGetCurrentTime(mem, &c.current_time);
    return c;
  }
};

namespace {

int residual_cb(realtype t, N_Vector y, N_Vector yp, N_Vector r, void* data) {
  auto* impl = static_cast<IdaIntegrator::Impl*>(data);
  try {
    return impl->sys->residual(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), N_VGetArrayPointer(r));
  } catch (...) {
    impl->pending = std::current_exception();
    return -1;
  }
}

int jacobian_cb(realtype t, realtype cj, N_Vector y, N_Vector yp, N_Vector, SUNMatrix J, void* data,
                N_Vector, N_Vector, N_Vector) {
  auto* impl = static_cast<IdaIntegrator::Impl*>(data);
  try {
    // The fixed pattern, written each time (the library's SUNMatZero would
    // have cleared it; install_sparse_zero's keeps it, but KLU reads it).
    const auto& cp = impl->sys->jacobian_col_ptr();
    const auto& ri = impl->sys->jacobian_row_index();
    std::copy(cp.begin(), cp.end(), SUNSparseMatrix_IndexPointers(J));
    std::copy(ri.begin(), ri.end(), SUNSparseMatrix_IndexValues(J));
    return impl->sys->jacobian(t, cj, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), SUNSparseMatrix_Data(J));
  } catch (...) {
    impl->pending = std::current_exception();
    return -1;
  }
}

int roots_cb(realtype t, N_Vector y, N_Vector yp, realtype* g, void* data) {
  auto* impl = static_cast<IdaIntegrator::Impl*>(data);
  try {
    return impl->sys->roots(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), g);
  } catch (...) {
    impl->pending = std::current_exception();
    return -1;
  }
}

// IDA calls the linear solver's initialize at its first step after every
// IDAReInit, and SUNLinSol_KLU's initialize discards the symbolic analysis.
// The sparsity pattern never changes within one integrator (slack segments
// keep their slots), so the analysis is kept and KLU only refactors.
int klu_initialize_keep_analysis(SUNLinearSolver S) {
  auto* content = static_cast<SUNLinearSolverContent_KLU>(S->content);
  if (content->symbolic == nullptr || content->numeric == nullptr) return SUNLinSolInitialize_KLU(S);
  content->last_flag = SUNLS_SUCCESS;
  return SUNLS_SUCCESS;
}

void error_cb(int, const char* module, const char* function, char* msg, void* data) {
  auto* impl = static_cast<IdaIntegrator::Impl*>(data);
  impl->last_message = std::string(module) + "::" + function + ": " + msg;
}

}  // namespace

IdaIntegrator::IdaIntegrator(DaeSystem& sys, const SolverOptions& opt, double t0, const std::vector<double>& y0,
                             const std::vector<double>& yp0, const std::vector<double>& differential_id,
                             const std::vector<double>& abs_tol)
    : impl_(std::make_unique<Impl>()), t_(t0) {
  Impl& m = *impl_;
  m.sys = &sys;
  const sunindextype n = sys.size();
  if (static_cast<sunindextype>(y0.size()) != n || static_cast<sunindextype>(yp0.size()) != n ||
      static_cast<sunindextype>(differential_id.size()) != n)
    throw RunError("IdaIntegrator: state vectors do not match the system size");
  m.check(SUNContext_Create(nullptr, &m.ctx), "SUNContext_Create");
  m.yy = N_VNew_Serial(n, m.ctx);
  m.yp = N_VNew_Serial(n, m.ctx);
  m.id = N_VNew_Serial(n, m.ctx);
  if (!m.yy || !m.yp || !m.id) throw RunError("N_VNew_Serial failed (out of memory?)");
  // Before IDAInit: IDA clones its work vectors from yy, with its operations.
  for (N_Vector v : {m.yy, m.yp, m.id}) install_serial_vector_ops(v);
  std::copy(y0.begin(), y0.end(), N_VGetArrayPointer(m.yy));
  std::copy(yp0.begin(), yp0.end(), N_VGetArrayPointer(m.yp));
  std::copy(differential_id.begin(), differential_id.end(), N_VGetArrayPointer(m.id));
  m.mem = IDACreate(m.ctx);
  if (!m.mem) throw RunError("IDACreate failed");
  m.check(IDASetErrHandlerFn(m.mem, error_cb, &m), "IDASetErrHandlerFn");
  m.check(IDAInit(m.mem, residual_cb, t0, m.yy, m.yp), "IDAInit");
  if (abs_tol.empty()) {
    m.check(IDASStolerances(m.mem, opt.rtol, opt.atol), "IDASStolerances");
  } else {
    if (static_cast<sunindextype>(abs_tol.size()) != n) throw RunError("IdaIntegrator: abs_tol does not match the system size");
    N_Vector av = N_VNew_Serial(n, m.ctx);
    if (!av) throw RunError("N_VNew_Serial failed (out of memory?)");
    std::copy(abs_tol.begin(), abs_tol.end(), N_VGetArrayPointer(av));
    const int flag = IDASVtolerances(m.mem, opt.rtol, av);  // IDA keeps its own copy
    N_VDestroy(av);
    m.check(flag, "IDASVtolerances");
  }
  m.check(IDASetUserData(m.mem, &m), "IDASetUserData");
  m.check(IDASetId(m.mem, m.id), "IDASetId");
  m.check(IDASetMaxNumSteps(m.mem, 100000), "IDASetMaxNumSteps");
  const sunindextype nnz = static_cast<sunindextype>(sys.jacobian_row_index().size());
  m.A = SUNSparseMatrix(n, n, nnz, CSC_MAT, m.ctx);
  if (!m.A) throw RunError("SUNSparseMatrix failed");
  install_sparse_zero(m.A);
  m.LS = SUNLinSol_KLU(m.yy, m.A, m.ctx);
  if (!m.LS) throw RunError("SUNLinSol_KLU failed");
  m.LS->ops->initialize = klu_initialize_keep_analysis;
  // AMD rather than SUNDIALS' default COLAMD: on the tether's block-banded
  // pattern it factors with less fill (measured: docs/benchmarks.md).
  m.check(SUNLinSol_KLUSetOrdering(m.LS, kKluOrderingAmd), "SUNLinSol_KLUSetOrdering");
  m.check(IDASetLinearSolver(m.mem, m.LS, m.A), "IDASetLinearSolver");
  m.check(IDASetJacFn(m.mem, jacobian_cb), "IDASetJacFn");
  if (sys.num_roots() > 0) {
    m.check(IDARootInit(m.mem, sys.num_roots(), roots_cb), "IDARootInit");
    // Events are falling crossings only (see DaeSystem::roots).
    std::vector<int> dir(static_cast<size_t>(sys.num_roots()), -1);
    m.check(IDASetRootDirection(m.mem, dir.data()), "IDASetRootDirection");
  }
}

IdaIntegrator::~IdaIntegrator() {
  Impl& m = *impl_;
  if (m.mem) IDAFree(&m.mem);
  if (m.LS) SUNLinSolFree(m.LS);
  if (m.A) SUNMatDestroy(m.A);
  if (m.yy) N_VDestroy(m.yy);
  if (m.yp) N_VDestroy(m.yp);
  if (m.id) N_VDestroy(m.id);
  if (m.ctx) SUNContext_Free(&m.ctx);
}

void IdaIntegrator::calc_ic(double t_next) {
  Impl& m = *impl_;
  const int flag = IDACalcIC(m.mem, IDA_YA_YDP_INIT, t_next);
  m.rethrow_pending();
  m.check(flag, "IDACalcIC");
  m.check(IDAGetConsistentIC(m.mem, m.yy, m.yp), "IDAGetConsistentIC");
}

void IdaIntegrator::restart(double t, const double* y, const double* yp, double initial_step) {
  Impl& m = *impl_;
  m.done += m.live();
  m.done.reinits += 1;
  const sunindextype n = m.sys->size();
  if (y != N_VGetArrayPointer(m.yy)) std::copy(y, y + n, N_VGetArrayPointer(m.yy));
  if (yp != N_VGetArrayPointer(m.yp)) std::copy(yp, yp + n, N_VGetArrayPointer(m.yp));
  m.check(IDAReInit(m.mem, t, m.yy, m.yp), "IDAReInit");
  // 0 lets IDA estimate the first step; set every time so no value sticks.
  m.check(IDASetInitStep(m.mem, initial_step), "IDASetInitStep");
  t_ = t;
}

void IdaIntegrator::set_stop_time(double t) { impl_->check(IDASetStopTime(impl_->mem, t), "IDASetStopTime"); }

StepStatus IdaIntegrator::step(double tout) {
  Impl& m = *impl_;
  realtype tret = t_;
  const int flag = IDASolve(m.mem, tout, &tret, m.yy, m.yp, IDA_ONE_STEP);
  m.rethrow_pending();
  if (flag < 0) {
    const SolverCounters c = counters();
    std::ostringstream s;
    s << "IDASolve failed with flag " << flag << " at t = " << c.current_time << " s (last step "
      << c.last_step << " s, " << c.steps << " steps, " << c.residual_evals << " residual evaluations, "
      << c.error_test_fails << " error-test failures, " << c.nonlinear_conv_fails
      << " nonlinear convergence failures)";
    if (!m.last_message.empty()) s << ": " << m.last_message;
    throw LocatedRunError(s.str());
  }
  t_ = tret;
  if (flag == IDA_ROOT_RETURN) return StepStatus::Root;
  if (flag == IDA_TSTOP_RETURN) return StepStatus::StopTime;
  return StepStatus::Ok;
}

void IdaIntegrator::dky(double t, int k, double* out) const {
  Impl& m = *impl_;
  N_Vector v = N_VMake_Serial(m.sys->size(), out, m.ctx);
  if (!v) throw RunError("N_VMake_Serial failed (out of memory?)");
  install_serial_vector_ops(v);
  const int flag = IDAGetDky(m.mem, t, k, v);
  N_VDestroy(v);
  m.check(flag, "IDAGetDky");
}

std::vector<int> IdaIntegrator::roots_found() const {
  std::vector<int> r(static_cast<size_t>(impl_->sys->num_roots()), 0);
  if (!r.empty()) impl_->check(IDAGetRootInfo(impl_->mem, r.data()), "IDAGetRootInfo");
  return r;
}

const double* IdaIntegrator::y() const { return N_VGetArrayPointer(impl_->yy); }
const double* IdaIntegrator::yp() const { return N_VGetArrayPointer(impl_->yp); }
double* IdaIntegrator::y_mut() { return N_VGetArrayPointer(impl_->yy); }
double* IdaIntegrator::yp_mut() { return N_VGetArrayPointer(impl_->yp); }

SolverCounters IdaIntegrator::counters() const {
  const SolverCounters l = impl_->live();
  SolverCounters c = impl_->done;
  c += l;
  c.last_step = l.last_step;
  c.current_time = l.current_time;
  return c;
}

}  // namespace tethersim
