#include "tethersim/model/assembly.hpp"

#include <stdexcept>

namespace tethersim {

Block Assembly::dense(const std::vector<int>& rows, const std::vector<int>& cols) {
  if (finalized_) throw std::logic_error("Assembly: a block declared after finalize");
  const Block b{static_cast<int>(requested_.size()), static_cast<int>(rows.size()), static_cast<int>(cols.size())};
  for (int c : cols)
    for (int r : rows) {
      pattern_.add(r, c);
      requested_.emplace_back(r, c);
    }
  return b;
}

Block Assembly::entries(const std::vector<std::pair<int, int>>& rc) {
  if (finalized_) throw std::logic_error("Assembly: a block declared after finalize");
  const Block b{static_cast<int>(requested_.size()), static_cast<int>(rc.size()), 1};
  for (const auto& [r, c] : rc) {
    pattern_.add(r, c);
    requested_.emplace_back(r, c);
  }
  return b;
}

void Assembly::finalize() {
  pattern_.finalize();
  slots_.reserve(requested_.size());
  for (const auto& [r, c] : requested_) slots_.push_back(pattern_.slot(r, c));
  requested_.clear();
  requested_.shrink_to_fit();
  finalized_ = true;
}

std::vector<int> concat(std::initializer_list<std::vector<int>> parts) {
  std::vector<int> out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

}  // namespace tethersim
