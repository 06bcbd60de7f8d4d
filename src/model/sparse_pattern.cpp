#include "tethersim/model/sparse_pattern.hpp"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace tethersim {

void SparsePattern::add(int row, int col) {
  if (finalized_) throw std::logic_error("SparsePattern::add after finalize");
  if (row < 0 || col < 0 || row >= n_ || col >= n_)
    throw std::out_of_range("SparsePattern::add(" + std::to_string(row) + ", " + std::to_string(col) + ")");
  pending_.push_back(key(row, col));
}

void SparsePattern::add_block(int row0, int col0, int rows, int cols) {
  for (int c = 0; c < cols; ++c)
    for (int r = 0; r < rows; ++r) add(row0 + r, col0 + c);
}

void SparsePattern::finalize() {
  // The diagonal is always present: IDA's iteration matrix dF/dy + cj dF/dy'.
  for (int i = 0; i < n_; ++i) pending_.push_back(key(i, i));
  std::sort(pending_.begin(), pending_.end());  // column-major order by construction of key()
  pending_.erase(std::unique(pending_.begin(), pending_.end()), pending_.end());
  col_ptr_.assign(static_cast<size_t>(n_) + 1, 0);
  row_index_.resize(pending_.size());
  slots_.reserve(pending_.size() * 2);
  for (size_t s = 0; s < pending_.size(); ++s) {
    const int col = static_cast<int>(pending_[s] >> 32);
    const int row = static_cast<int>(pending_[s] & 0xffffffff);
    row_index_[s] = row;
    col_ptr_[static_cast<size_t>(col) + 1]++;
    slots_.emplace(pending_[s], static_cast<int>(s));
  }
  for (int c = 0; c < n_; ++c) col_ptr_[static_cast<size_t>(c) + 1] += col_ptr_[static_cast<size_t>(c)];
  pending_.clear();
  pending_.shrink_to_fit();
  finalized_ = true;
}

int SparsePattern::slot(int row, int col) const {
  auto it = slots_.find(key(row, col));
  if (it == slots_.end())
    throw std::out_of_range("SparsePattern::slot: (" + std::to_string(row) + ", " + std::to_string(col) +
                            ") is not in the pattern");
  return it->second;
}

bool SparsePattern::contains(int row, int col) const { return slots_.count(key(row, col)) != 0; }

}  // namespace tethersim
