#include "prix/viz/curves.h"

#include <cmath>
#include <fstream>
#include <opencv2/imgproc.hpp>
#include <sstream>

#include "prix/core/atomic_file.h"
#include "prix/core/error.h"
#include "prix/viz/png.h"

namespace prix::viz {

namespace {
const cv::Scalar kColors[] = {{200, 90, 30}, {40, 40, 220}, {40, 160, 40}, {160, 60, 160}, {20, 150, 230},
                              {130, 130, 0}, {90, 90, 90},  {0, 90, 160},  {200, 0, 120},  {60, 200, 200}};
std::string fmt(double v) {
  char b[32];
  if (std::abs(v) >= 1000 || (std::abs(v) < 0.01 && v != 0)) std::snprintf(b, sizeof b, "%.1e", v);
  else std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}
}  // namespace

void plot_series(const std::string& path, const std::vector<Series>& series, const PlotStyle& st) {
  cv::Mat img(st.height, st.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const int L = 80, R = 200, T = 40, B = 50;
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  auto ty = [&](double y) { return st.log_y ? std::log10(std::max(y, 1e-12)) : y; };
  for (auto& s : series)
    for (auto& [x, y] : s.points)
      if (std::isfinite(x) && std::isfinite(y) && (!st.log_y || y > 0)) {
        x0 = std::min(x0, x), x1 = std::max(x1, x);
        y0 = std::min(y0, ty(y)), y1 = std::max(y1, ty(y));
      }
  if (x0 > x1) x0 = 0, x1 = 1, y0 = 0, y1 = 1;
  if (x1 == x0) x1 = x0 + 1;
  if (y1 == y0) y1 = y0 + 1;
  const double pad = 0.05 * (y1 - y0);
  y0 -= pad, y1 += pad;
  const int pw = st.width - L - R, ph = st.height - T - B;
  auto px = [&](double x, double y) {
    return cv::Point((int)std::lround(L + (x - x0) / (x1 - x0) * pw), (int)std::lround(T + ph - (ty(y) - y0) / (y1 - y0) * ph));
  };
  cv::rectangle(img, {L, T}, {L + pw, T + ph}, cv::Scalar(0, 0, 0), 1);
  for (int i = 0; i <= 4; ++i) {
    const double yv = y0 + (y1 - y0) * i / 4.0, xv = x0 + (x1 - x0) * i / 4.0;
    const int yy = T + ph - ph * i / 4, xx = L + pw * i / 4;
    cv::line(img, {L, yy}, {L + pw, yy}, cv::Scalar(225, 225, 225), 1);
    cv::putText(img, fmt(st.log_y ? std::pow(10, yv) : yv), {4, yy + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1,
                cv::LINE_AA);
    cv::putText(img, fmt(xv), {xx - 12, T + ph + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  }
  cv::putText(img, st.title, {L, 25}, cv::FONT_HERSHEY_SIMPLEX, 0.6, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  cv::putText(img, st.x_label + (st.log_y ? "   (log y)" : ""), {L + pw / 2 - 30, st.height - 12}, cv::FONT_HERSHEY_SIMPLEX, 0.45,
              cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
  int li = 0;
  for (size_t si = 0; si < series.size(); ++si) {
    const auto& s = series[si];
    std::vector<cv::Point> pts;
    for (auto& [x, y] : s.points)
      if (std::isfinite(x) && std::isfinite(y) && (!st.log_y || y > 0)) pts.push_back(px(x, y));
    if (pts.empty()) continue;
    const cv::Scalar c = kColors[si % 10];
    cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
    if (pts.size() == 1) cv::circle(img, pts[0], 3, c, cv::FILLED);
    cv::line(img, {L + pw + 12, T + 12 + 18 * li}, {L + pw + 32, T + 12 + 18 * li}, c, 2);
    cv::putText(img, s.name, {L + pw + 38, T + 16 + 18 * li}, cv::FONT_HERSHEY_SIMPLEX, 0.42, cv::Scalar(0, 0, 0), 1, cv::LINE_AA);
    ++li;
  }
  write_png(path, img);
}

std::vector<Series> series_from_csv(const std::string& csv_path, const std::string& x_column,
                                    const std::vector<std::string>& y_columns, const std::vector<std::string>& exclude) {
  std::istringstream in(read_file(csv_path));
  std::string line;
  if (!std::getline(in, line)) throw FileError(csv_path, "empty CSV");
  std::vector<std::string> head;
  {
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) head.push_back(c);
  }
  int xi = -1;
  for (size_t i = 0; i < head.size(); ++i)
    if (head[i] == x_column) xi = (int)i;
  if (xi < 0) throw FileError(csv_path, "no column '" + x_column + "'");
  std::vector<int> cols;
  for (size_t i = 0; i < head.size(); ++i) {
    if ((int)i == xi) continue;
    bool want = y_columns.empty() ? std::find(exclude.begin(), exclude.end(), head[i]) == exclude.end()
                                  : std::find(y_columns.begin(), y_columns.end(), head[i]) != y_columns.end();
    if (want) cols.push_back((int)i);
  }
  std::vector<Series> out(cols.size());
  for (size_t k = 0; k < cols.size(); ++k) out[k].name = head[cols[k]];
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string c;
    while (std::getline(ss, c, ',')) f.push_back(c);
    if ((int)f.size() <= xi) continue;
    const double x = std::strtod(f[xi].c_str(), nullptr);
    for (size_t k = 0; k < cols.size(); ++k)
      if (cols[k] < (int)f.size() && !f[cols[k]].empty()) out[k].points.push_back({x, std::strtod(f[cols[k]].c_str(), nullptr)});
  }
  return out;
}

}  // namespace prix::viz
