#include "sltune/scan/board.h"

#include "sltune/core/range_check.h"

namespace sltune::scan {

core::Status BoardSpec::Check() const {
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("board.inner_columns", inner_columns, kBoardInnerCornersRange));
  SLTUNE_RETURN_IF_ERROR(core::CheckInRange("board.inner_rows", inner_rows, kBoardInnerCornersRange));
  if ((inner_columns + inner_rows) % 2 == 0) {
    return core::InvalidArgument("board.inner_columns and board.inner_rows must be one odd and one even (a board "
                                 "symmetric under a half turn has no unique corner order), got " +
                                 std::to_string(inner_columns) + " x " + std::to_string(inner_rows));
  }
  return core::CheckInRange("board.square_m", square_m, kBoardSquareRange);
}

std::vector<cv::Point3f> BoardSpec::ObjectPoints() const {
  std::vector<cv::Point3f> points;
  points.reserve(static_cast<std::size_t>(corner_count()));
  for (int row = 0; row < inner_rows; ++row)
    for (int column = 0; column < inner_columns; ++column)
      points.emplace_back(static_cast<float>(column * square_m), static_cast<float>(row * square_m), 0.0f);
  return points;
}

}  // namespace sltune::scan
