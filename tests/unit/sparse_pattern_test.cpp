#include "tethersim/model/sparse_pattern.hpp"

#include <gtest/gtest.h>

namespace tethersim {
namespace {

TEST(SparsePattern, BuildsSortedCscWithDiagonalAndMergesDuplicates) {
  SparsePattern p(3);
  p.add(2, 0);
  p.add(0, 1);
  p.add(2, 0);  // duplicate
  p.add(1, 2);
  p.finalize();
  // Diagonal (3) + (2,0) + (0,1) + (1,2)
  EXPECT_EQ(p.nnz(), 6);
  const std::vector<int64_t> cp = {0, 2, 4, 6};
  EXPECT_EQ(p.col_ptr(), cp);
  const std::vector<int64_t> ri = {0, 2, 0, 1, 1, 2};
  EXPECT_EQ(p.row_index(), ri);
  EXPECT_EQ(p.slot(2, 0), 1);
  EXPECT_EQ(p.slot(1, 2), 4);
  EXPECT_TRUE(p.contains(1, 1));
  EXPECT_FALSE(p.contains(2, 1));
  EXPECT_THROW(p.slot(2, 1), std::out_of_range);
}

TEST(SparsePattern, RejectsOutOfRangeAndLateEntries) {
  SparsePattern p(2);
  EXPECT_THROW(p.add(2, 0), std::out_of_range);
  EXPECT_THROW(p.add(0, -1), std::out_of_range);
  p.finalize();
  EXPECT_THROW(p.add(0, 0), std::logic_error);
}

}  // namespace
}  // namespace tethersim
