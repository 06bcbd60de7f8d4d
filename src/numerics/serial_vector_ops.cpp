#include "numerics/serial_vector_ops.hpp"

#include <algorithm>
#include <cmath>

namespace tethersim {
namespace {

inline sunindextype length(N_Vector v) { return NV_LENGTH_S(v); }
inline realtype* data(N_Vector v) { return NV_DATA_S(v); }

// z = f(x_i) element by element; in place (z is x) x is read through z, so
// the compiler's run-time overlap check passes and the loop is vectorised.
template <typename F>
void unary(N_Vector x, N_Vector z, F f) {
  const sunindextype n = length(x);
  realtype* zd = data(z);
  if (z == x) {
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(zd[i]);
  } else {
    const realtype* xd = data(x);
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(xd[i]);
  }
}

// z = f(x_i, y_i) element by element. IDA mostly works in place (z is x or
// y); the aliased operand is then read through z, as in unary().
template <typename F>
void binary(N_Vector x, N_Vector y, N_Vector z, F f) {
  const sunindextype n = length(x);
  realtype* zd = data(z);
  if (z == x && z == y) {
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(zd[i], zd[i]);
  } else if (z == x) {
    const realtype* yd = data(y);
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(zd[i], yd[i]);
  } else if (z == y) {
    const realtype* xd = data(x);
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(xd[i], zd[i]);
  } else {
    const realtype* xd = data(x);
    const realtype* yd = data(y);
    for (sunindextype i = 0; i < n; ++i) zd[i] = f(xd[i], yd[i]);
  }
}

// z = a x + b y. Two cases round differently from a x + b y and are kept as
// the library computes them: a == b -> a (x + y), a == -b -> a (x - y),
// each only when a is not +-1 (those cases are exact either way).
void linear_sum(realtype a, N_Vector x, realtype b, N_Vector y, N_Vector z) {
  const bool unit = a == 1.0 || a == -1.0 || b == 1.0 || b == -1.0;
  if (!unit && a == b) {
    binary(x, y, z, [a](realtype u, realtype v) { return a * (u + v); });
  } else if (!unit && a == -b) {
    binary(x, y, z, [a](realtype u, realtype v) { return a * (u - v); });
  } else {
    binary(x, y, z, [a, b](realtype u, realtype v) { return a * u + b * v; });
  }
}

void scale(realtype c, N_Vector x, N_Vector z) {
  unary(x, z, [c](realtype u) { return c * u; });
}

void constant(realtype c, N_Vector z) { std::fill(data(z), data(z) + length(z), c); }

void product(N_Vector x, N_Vector y, N_Vector z) {
  binary(x, y, z, [](realtype u, realtype v) { return u * v; });
}

void quotient(N_Vector x, N_Vector y, N_Vector z) {
  binary(x, y, z, [](realtype u, realtype v) { return u / v; });
}

void absolute(N_Vector x, N_Vector z) {
  unary(x, z, [](realtype u) { return std::abs(u); });
}

void inverse(N_Vector x, N_Vector z) {
  unary(x, z, [](realtype u) { return 1.0 / u; });
}

void add_constant(N_Vector x, realtype b, N_Vector z) {
  unary(x, z, [b](realtype u) { return u + b; });
}

// The linear combination IDA's predictor and interpolation call, computed
// as the library's fall-back composes it from the operations above
// (sundials_nvector.c), element by element in the same order, so the result
// is the fall-back's bit for bit: each of those operations is element-wise.

// z = c_0 X_0 + ... + c_{K-1} X_{K-1}: the fall-back is N_VScale(c_0, X_0, z),
// then N_VLinearSum(c_k, X_k, 1, z, z), i.e. acc = c_k x + acc (a unit
// coefficient selects a x + b y above, and 1 acc is acc). K fixed, so the
// running sum stays in a register.
template <int K>
void combine(const realtype* c, const realtype* const* x, realtype* z, sunindextype n) {
  realtype cs[K];  // local copies: a store to z cannot change them
  const realtype* xs[K];
  for (int k = 0; k < K; ++k) cs[k] = c[k], xs[k] = x[k];
  for (sunindextype i = 0; i < n; ++i) {
    realtype acc = cs[0] * xs[0][i];
    for (int k = 1; k < K; ++k) acc = cs[k] * xs[k][i] + acc;
    z[i] = acc;
  }
}

int linear_combination(int nvec, realtype* c, N_Vector* X, N_Vector z) {
  constexpr int kMaxFused = 6;  // IDA's order 5: at most 6 vectors
  bool aliased = false;         // z among X_1.. : the fall-back's writes to z are read back
  for (int k = 1; k < nvec; ++k) aliased |= X[k] == z;
  if (nvec < 1 || nvec > kMaxFused || aliased) {
    scale(c[0], X[0], z);
    for (int k = 1; k < nvec; ++k) linear_sum(c[k], X[k], 1.0, z, z);
    return 0;
  }
  const realtype* x[kMaxFused];
  for (int k = 0; k < nvec; ++k) x[k] = data(X[k]);
  const sunindextype n = length(z);
  realtype* zd = data(z);
  switch (nvec) {
    case 1: combine<1>(c, x, zd, n); break;
    case 2: combine<2>(c, x, zd, n); break;
    case 3: combine<3>(c, x, zd, n); break;
    case 4: combine<4>(c, x, zd, n); break;
    case 5: combine<5>(c, x, zd, n); break;
    default: combine<6>(c, x, zd, n); break;
  }
  return 0;
}

// Sum of (x_i w_i)^2 in index order: a reduction the compiler may not
// reorder (no -ffast-math), so it is the library's sum exactly.
realtype weighted_square_sum(N_Vector x, N_Vector w) {
  const sunindextype n = length(x);
  const realtype *xd = data(x), *wd = data(w);
  realtype sum = 0.0;
  for (sunindextype i = 0; i < n; ++i) {
    const realtype p = xd[i] * wd[i];
    sum += p * p;
  }
  return sum;
}

realtype weighted_rms_norm(N_Vector x, N_Vector w) {
  const realtype s = weighted_square_sum(x, w) / static_cast<realtype>(length(x));
  return s <= 0.0 ? 0.0 : std::sqrt(s);
}

realtype max_norm(N_Vector x) {
  const sunindextype n = length(x);
  const realtype* xd = data(x);
  realtype m = 0.0;
  for (sunindextype i = 0; i < n; ++i) m = std::max(m, std::abs(xd[i]));
  return m;
}

realtype minimum(N_Vector x) {
  const sunindextype n = length(x);
  const realtype* xd = data(x);
  realtype m = xd[0];
  for (sunindextype i = 1; i < n; ++i) m = std::min(m, xd[i]);
  return m;
}

int zero_values(SUNMatrix A) {
  std::fill(SM_DATA_S(A), SM_DATA_S(A) + SM_NNZ_S(A), 0.0);
  return 0;
}

}  // namespace

void install_sparse_zero(SUNMatrix A) { A->ops->zero = zero_values; }

void install_serial_vector_ops(N_Vector v) {
  N_Vector_Ops o = v->ops;
  o->nvlinearsum = linear_sum;
  o->nvlinearcombination = linear_combination;
  o->nvscale = scale;
  o->nvconst = constant;
  o->nvprod = product;
  o->nvdiv = quotient;
  o->nvabs = absolute;
  o->nvinv = inverse;
  o->nvaddconst = add_constant;
  o->nvwrmsnorm = weighted_rms_norm;
  o->nvwsqrsumlocal = weighted_square_sum;
  o->nvmaxnorm = max_norm;
  o->nvmin = minimum;
  o->nvminlocal = minimum;
  o->nvmaxnormlocal = max_norm;
}

}  // namespace tethersim
