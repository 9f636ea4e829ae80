// Line plots (loss curves, learning rate, validation scores) as PNG, drawn with OpenCV.
#pragma once
#include <string>
#include <utility>
#include <vector>

namespace prix::viz {

struct Series {
  std::string name;
  std::vector<std::pair<double, double>> points;  // (x, y)
};

struct PlotStyle {
  int width = 900, height = 520;
  std::string title, x_label = "step", y_label;
  bool log_y = false;
};

// Writes a PNG (atomically). Series with no finite points are skipped.
void plot_series(const std::string& path, const std::vector<Series>& series, const PlotStyle& style);

// Reads a CSV with a header row; returns one Series per column named in `y_columns` (all numeric
// columns except x_column when empty), x from x_column.
std::vector<Series> series_from_csv(const std::string& csv_path, const std::string& x_column,
                                    const std::vector<std::string>& y_columns = {},
                                    const std::vector<std::string>& exclude = {});

}  // namespace prix::viz
