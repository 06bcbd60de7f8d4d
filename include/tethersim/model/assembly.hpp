#pragma once
/// @file assembly.hpp
/// The Jacobian's sparsity pattern and every slot a part of the plant writes.
///
/// Each part of the plant (model/parts.hpp) declares the blocks of entries
/// its rows depend on, dense (a list of rows by a list of columns) or a list
/// of single entries. The assembly merges them into one pattern, and after
/// finalize() gives each block's slots in the value array, so a part writes
/// J[slot(b, i, j)] += value and never computes an index of the CSC storage.
#include <cstddef>
#include <initializer_list>
#include <utility>
#include <vector>

#include "tethersim/model/sparse_pattern.hpp"

namespace tethersim {

/// A block of entries declared by one part: `rows` x `cols`, column-major
/// (a list of single entries has cols = 1).
struct Block {
  int offset = -1;  ///< first slot of the block in the assembly's table
  int rows = 0;
  int cols = 0;
};

class Assembly {
 public:
  explicit Assembly(int size = 0) : pattern_(size) {}

  /// Declares the dense block rows x cols (state indices).
  Block dense(const std::vector<int>& rows, const std::vector<int>& cols);
  /// Declares the single entries (row, col).
  Block entries(const std::vector<std::pair<int, int>>& rc);
  /// Builds the pattern (with the full diagonal) and resolves every block's slots.
  void finalize();

  const SparsePattern& pattern() const { return pattern_; }
  /// Slot of entry (i, j) of block b (entry i of a list); after finalize().
  int slot(const Block& b, int i, int j = 0) const {
    return slots_[static_cast<std::size_t>(b.offset + j * b.rows + i)];
  }

 private:
  SparsePattern pattern_;
  std::vector<std::pair<int, int>> requested_;  ///< (row, col) of each slot until finalize()
  std::vector<int> slots_;
  bool finalized_ = false;
};

/// The three consecutive indices first, first + 1, first + 2 (a node's position or velocity).
inline std::vector<int> axes(int first) { return {first, first + 1, first + 2}; }
/// The concatenation of index lists, in order.
std::vector<int> concat(std::initializer_list<std::vector<int>> parts);

}  // namespace tethersim
