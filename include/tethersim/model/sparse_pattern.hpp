#pragma once
/// @file sparse_pattern.hpp
/// A compressed-sparse-column pattern built once from the model's topology.
/// Entries are declared with add(row, col); finalize() sorts them into CSC;
/// slot(row, col) then gives the fixed position of an entry in the value
/// array, so each Jacobian evaluation only writes values. Entries that are
/// structurally present but momentarily zero (a slack segment) keep their slot:
/// KLU refactors on a fixed pattern.
#include <cstdint>
#include <unordered_map>
#include <vector>

namespace tethersim {

class SparsePattern {
 public:
  explicit SparsePattern(int n = 0) : n_(n) {}

  void add(int row, int col);                  ///< declare an entry (duplicates are merged)
  void add_block(int row0, int col0, int rows, int cols);
  void finalize();                             ///< build CSC; no add() afterwards

  int size() const { return n_; }
  int nnz() const { return static_cast<int>(row_index_.size()); }
  /// Position of (row, col) in the value array; throws if absent.
  int slot(int row, int col) const;
  bool contains(int row, int col) const;
  const std::vector<int64_t>& col_ptr() const { return col_ptr_; }
  const std::vector<int64_t>& row_index() const { return row_index_; }

 private:
  static int64_t key(int row, int col) { return (static_cast<int64_t>(col) << 32) | static_cast<uint32_t>(row); }
  int n_;
  bool finalized_ = false;
  std::vector<int64_t> pending_;
  std::vector<int64_t> col_ptr_;
  std::vector<int64_t> row_index_;
  std::unordered_map<int64_t, int> slots_;
};

}  // namespace tethersim
