#pragma once
/// @file serial_vector_ops.hpp
/// Optimised kernels for the serial N_Vector operations IDA spends its
/// per-step time in, installed into a vector's operation table.
///
/// Debian's SUNDIALS 6.4.1 builds its serial N_Vector without optimisation:
/// objdump of libsundials_ida.so shows every loop index kept on the stack,
/// about 20 instructions per element for N_VLinearSum (callgrind on the
/// README's lumped release: 45 % of the run inside IDA's vector loops).
/// These kernels compute the same operations in the same order as the
/// library's (including its special cases that round differently, such as
/// a (x + y) for a == b), so every result is bit for bit the library's
/// (tests/unit/serial_vector_ops_test.cpp); this file is built with
/// -ffp-contract=off so no multiply-add is fused.
#include <nvector/nvector_serial.h>
#include <sunmatrix/sunmatrix_sparse.h>

namespace tethersim {

/// Replaces the element-wise, norm and linear-combination operations of
/// serial vector `v`.
/// IDA clones its work vectors from the vector it is initialised with, so
/// installing on that one covers all of them.
void install_serial_vector_ops(N_Vector v);

/// Replaces the sparse matrix's zero operation (IDA calls it before every
/// Jacobian) by one that clears the values only, in one memset: the
/// library's also clears the index arrays, element by element, which the
/// Jacobian callback writes back in full (ida_integrator.cpp).
void install_sparse_zero(SUNMatrix A);

}  // namespace tethersim
