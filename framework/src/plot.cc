// Line and grouped bar charts with OpenCV's drawing functions (plot.h).
#include "mocap/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace mocap {
namespace {

const cv::Scalar kWhite(255, 255, 255), kBlack(0, 0, 0), kGrid(225, 225, 225), kAxis(60, 60, 60);
constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickScale = 0.42, kLabelScale = 0.5, kTitleScale = 0.6;
// Margins around the plot area, px: the y tick labels and axis label on the left, the x ticks
// and label below, the title above.
constexpr int kLeft = 80, kRight = 24, kTop = 44;

// A "nice" tick step (1, 2 or 5 times a power of ten) giving about `ticks` intervals.
double NiceStep(double range, int ticks) {
  if (!(range > 0)) return 1;
  const double raw = range / ticks;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / power;
  return power * (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10);
}

// [lo, hi] widened outwards to multiples of a nice step; a single value gets a unit range.
void NiceRange(double* lo, double* hi, double* step) {
  if (!(*hi > *lo)) *hi = *lo + 1;
  *step = NiceStep(*hi - *lo, 6);
  *lo = std::floor(*lo / *step + 1e-9) * *step;
  *hi = std::ceil(*hi / *step - 1e-9) * *step;
}

std::string TickText(double v, double step) {
  char buf[32];
  const int decimals = step >= 1 ? 0 : static_cast<int>(std::ceil(-std::log10(step) - 1e-9));
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, std::abs(v) < step * 1e-6 ? 0.0 : v);
  return buf;
}

cv::Size TextSize(const std::string& s, double scale, int* baseline = nullptr) {
  int b = 0;
  const cv::Size size = cv::getTextSize(s, kFont, scale, 1, &b);
  if (baseline) *baseline = b;
  return size;
}

// Text whose centre (horizontal) or right end sits at x, its baseline at y.
void Text(cv::Mat& img, const std::string& s, cv::Point at, double scale, int align,
          const cv::Scalar& colour = kBlack) {
  const cv::Size size = TextSize(s, scale);
  if (align == 0) at.x -= size.width / 2;
  if (align > 0) at.x -= size.width;
  cv::putText(img, s, at, kFont, scale, colour, 1, cv::LINE_AA);
}

// The y axis label, read bottom to top, centred on the plot area's height.
void VerticalText(cv::Mat& img, const std::string& s, int x_centre, int y_centre) {
  if (s.empty()) return;
  int baseline = 0;
  const cv::Size size = TextSize(s, kLabelScale, &baseline);
  cv::Mat strip(size.height + baseline + 4, size.width + 4, CV_8UC3, kWhite);
  cv::putText(strip, s, {2, size.height + 2}, kFont, kLabelScale, kBlack, 1, cv::LINE_AA);
  cv::Mat turned;
  cv::rotate(strip, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  cv::Rect r(x_centre - turned.cols / 2, y_centre - turned.rows / 2, turned.cols, turned.rows);
  r &= cv::Rect(0, 0, img.cols, img.rows);
  turned(cv::Rect(0, 0, r.width, r.height)).copyTo(img(r));
}

// Title, axis labels, the y ticks with grid lines, and the axes' frame.
void Frame(cv::Mat& img, const PlotArea& p, const ChartOptions& o) {
  const double y_step = p.y_step;
  const cv::Rect& a = p.area;
  Text(img, o.title, {img.cols / 2, 28}, kTitleScale, 0);
  Text(img, o.x_label, {a.x + a.width / 2, img.rows - 12}, kLabelScale, 0);
  VerticalText(img, o.y_label, 18, a.y + a.height / 2);
  for (int k = 0;; ++k) {
    const double y = p.y_min + k * y_step;
    if (y > p.y_max + y_step * 1e-6) break;
    const int row = cvRound(p.ToPixel(p.x_min, y).y);
    cv::line(img, {a.x, row}, {a.x + a.width, row}, kGrid, 1);
    cv::line(img, {a.x - 5, row}, {a.x, row}, kAxis, 1);
    Text(img, TickText(y, y_step), {a.x - 8, row + 5}, kTickScale, 1);
  }
}

void Legend(cv::Mat& img, const PlotArea& p, const std::vector<std::string>& labels,
            const std::vector<cv::Scalar>& colours, bool boxes) {
  std::vector<int> shown;
  int width = 0;
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i].empty()) continue;
    shown.push_back(static_cast<int>(i));
    width = std::max(width, TextSize(labels[i], kTickScale).width);
  }
  if (shown.empty()) return;
  const int row_h = 18, w = width + 44, h = row_h * static_cast<int>(shown.size()) + 8;
  const cv::Rect box(p.area.x + p.area.width - w - 8, p.area.y + 8, w, h);
  cv::rectangle(img, box, kWhite, cv::FILLED);
  cv::rectangle(img, box, kAxis, 1);
  for (size_t k = 0; k < shown.size(); ++k) {
    const int y = box.y + 4 + row_h * static_cast<int>(k) + row_h / 2;
    const cv::Scalar& c = colours[shown[k]];
    if (boxes) {
      cv::rectangle(img, {box.x + 8, y - 5}, {box.x + 28, y + 5}, c, cv::FILLED);
    } else {
      cv::line(img, {box.x + 8, y}, {box.x + 28, y}, c, 2, cv::LINE_AA);
    }
    Text(img, labels[shown[k]], {box.x + 36, y + 5}, kTickScale, -1);
  }
}

cv::Rect AreaFor(const ChartOptions& o, int bottom) {
  return cv::Rect(kLeft, kTop, std::max(1, o.width - kLeft - kRight),
                  std::max(1, o.height - kTop - bottom));
}

}  // namespace

cv::Point2d PlotArea::ToPixel(double x, double y) const {
  const double u = (x - x_min) / (x_max - x_min), v = (y - y_min) / (y_max - y_min);
  return {area.x + u * area.width, area.y + area.height - v * area.height};
}

cv::Scalar SeriesColour(int i) {
  // Tableau 10, BGR.
  static const cv::Scalar kPalette[] = {
      {180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
      {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};
  return kPalette[((i % 10) + 10) % 10];
}

PlotArea LineChartArea(const std::vector<LineSeries>& series, const LineChartOptions& options) {
  double x_lo = INFINITY, x_hi = -INFINITY, y_lo = INFINITY, y_hi = -INFINITY;
  for (const LineSeries& s : series) {
    for (size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x_lo = std::min(x_lo, s.x[i]);
      x_hi = std::max(x_hi, s.x[i]);
      y_lo = std::min(y_lo, s.y[i]);
      y_hi = std::max(y_hi, s.y[i]);
    }
  }
  for (const ReferenceLine& r : options.reference_lines) {
    y_lo = std::min(y_lo, r.y);
    y_hi = std::max(y_hi, r.y);
  }
  if (!std::isfinite(x_lo)) x_lo = 0, x_hi = 1;
  if (!std::isfinite(y_lo)) y_lo = 0, y_hi = 1;
  if (options.y_from_zero) y_lo = std::min(0.0, y_lo);
  y_hi += 0.04 * (y_hi - y_lo);  // headroom: the highest point is not drawn on the frame
  PlotArea p;
  p.area = AreaFor(options, 56);
  p.x_min = x_lo, p.x_max = x_hi;
  NiceRange(&p.x_min, &p.x_max, &p.x_step);
  p.y_min = y_lo, p.y_max = y_hi;
  NiceRange(&p.y_min, &p.y_max, &p.y_step);
  return p;
}

cv::Mat LineChart(const std::vector<LineSeries>& series, const LineChartOptions& options) {
  cv::Mat img(options.height, options.width, CV_8UC3, kWhite);
  const PlotArea p = LineChartArea(series, options);
  const cv::Rect& a = p.area;
  Frame(img, p, options);
  const double x_step = p.x_step;
  for (int k = 0;; ++k) {
    const double x = p.x_min + k * x_step;
    if (x > p.x_max + x_step * 1e-6) break;
    const int col = cvRound(p.ToPixel(x, p.y_min).x);
    cv::line(img, {col, a.y + a.height}, {col, a.y + a.height + 5}, kAxis, 1);
    Text(img, TickText(x, x_step), {col, a.y + a.height + 20}, kTickScale, 0);
  }
  // The data over the frame, clipped to the plot area and a few pixels around it (a point on
  // the last frame sits on the right edge).
  cv::rectangle(img, a, kAxis, 1);
  const cv::Rect clip =
      cv::Rect(a.x - 3, a.y - 3, a.width + 6, a.height + 6) & cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat plot = img(clip);
  const cv::Point2d origin(clip.x, clip.y);
  std::vector<cv::Scalar> colours;
  std::vector<std::string> labels;
  for (size_t s = 0; s < series.size(); ++s) {
    const LineSeries& line = series[s];
    const cv::Scalar colour = SeriesColour(static_cast<int>(s));
    colours.push_back(colour);
    labels.push_back(line.label);
    const size_t n = std::min(line.x.size(), line.y.size());
    auto ok = [&](size_t i) {
      return i < n && std::isfinite(line.x[i]) && std::isfinite(line.y[i]);
    };
    auto at = [&](size_t i) {
      const cv::Point2d q = p.ToPixel(line.x[i], line.y[i]) - origin;
      return cv::Point(cvRound(q.x), cvRound(q.y));
    };
    for (size_t i = 0; i < n; ++i) {
      if (!ok(i)) continue;
      if (ok(i + 1)) {
        cv::line(plot, at(i), at(i + 1), colour, 2, cv::LINE_AA);
      } else if (i == 0 || !ok(i - 1)) {
        cv::circle(plot, at(i), 2, colour, cv::FILLED, cv::LINE_AA);  // an isolated point
      }
    }
  }
  for (const ReferenceLine& r : options.reference_lines) {
    const int row = cvRound(p.ToPixel(p.x_min, r.y).y);
    for (int x = a.x; x < a.x + a.width; x += 14) {
      cv::line(img, {x, row}, {std::min(x + 8, a.x + a.width), row}, kBlack, 1);
    }
    // At the left end: the legend is at the top right, and tracks start from the true pose.
    Text(img, r.label, {a.x + 6, row - 6}, kTickScale, -1);
  }
  Legend(img, p, labels, colours, false);
  return img;
}

PlotArea BarChartArea(const std::vector<std::string>& categories,
                      const std::vector<std::vector<double>>& values, const ChartOptions& options) {
  // Category labels are split at '_' into lines ("left_shoulder" -> "left" over "shoulder").
  int lines = 1;
  for (const std::string& c : categories) {
    lines = std::max(lines, 1 + static_cast<int>(std::count(c.begin(), c.end(), '_')));
  }
  double hi = 0;
  for (const auto& row : values) {
    for (double v : row) {
      if (std::isfinite(v)) hi = std::max(hi, v);
    }
  }
  PlotArea p;
  p.area = AreaFor(options, 34 + 16 * lines);
  p.x_min = 0;
  p.x_max = std::max<double>(1, categories.size());
  p.y_min = 0;
  p.y_max = hi * 1.04;  // headroom above the highest bar
  p.x_step = 1;
  NiceRange(&p.y_min, &p.y_max, &p.y_step);
  return p;
}

std::pair<int, int> BarSpan(const PlotArea& p, int categories, int series, int s, int c) {
  const double group = static_cast<double>(p.area.width) / std::max(1, categories);
  const double bar = 0.8 * group / std::max(1, series);
  const double left = p.area.x + c * group + 0.1 * group + s * bar;
  return {cvRound(left), std::max(cvRound(left) + 1, cvRound(left + bar) - 1)};
}

cv::Mat GroupedBarChart(const std::vector<std::string>& categories,
                        const std::vector<std::string>& series_labels,
                        const std::vector<std::vector<double>>& values,
                        const ChartOptions& options) {
  cv::Mat img(options.height, options.width, CV_8UC3, kWhite);
  const PlotArea p = BarChartArea(categories, values, options);
  const cv::Rect& a = p.area;
  Frame(img, p, options);
  const int nc = static_cast<int>(categories.size()), ns = static_cast<int>(values.size());
  const int base = a.y + a.height;
  std::vector<cv::Scalar> colours;
  for (int s = 0; s < ns; ++s) {
    colours.push_back(SeriesColour(s));
    for (int c = 0; c < nc && c < static_cast<int>(values[s].size()); ++c) {
      const double v = values[s][c];
      if (!std::isfinite(v)) continue;
      const auto [left, right] = BarSpan(p, nc, ns, s, c);
      const int top = cvRound(p.ToPixel(0, v).y);
      cv::rectangle(img, cv::Point(left, top), cv::Point(right - 1, base - 1), colours.back(),
                    cv::FILLED);
    }
  }
  for (int c = 0; c < nc; ++c) {
    const int centre = cvRound(a.x + (c + 0.5) * a.width / std::max(1, nc));
    std::stringstream parts(categories[c]);
    int row = base + 18;
    for (std::string part; std::getline(parts, part, '_'); row += 16) {
      Text(img, part, {centre, row}, kTickScale, 0);
    }
    if (c > 0) {
      const int col = cvRound(a.x + static_cast<double>(c) * a.width / nc);
      cv::line(img, {col, base}, {col, base + 5}, kAxis, 1);
    }
  }
  cv::rectangle(img, a, kAxis, 1);
  std::vector<std::string> labels(series_labels.begin(), series_labels.end());
  labels.resize(ns);
  Legend(img, p, labels, colours, true);
  return img;
}

}  // namespace mocap
