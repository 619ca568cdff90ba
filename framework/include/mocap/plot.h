// Charts drawn with OpenCV, for the pictures of `mocap report`: a line chart (error over frames)
// and a grouped bar chart (per-joint error per configuration). Plain vectors in, a BGR image out;
// writing it is the caller's (WriteImageFile, sequence.h).
#pragma once

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace mocap {

// The mapping from data to pixels of a chart's plot area: x in [x_min, x_max] to the columns
// area.x .. area.x + area.width, y in [y_min, y_max] to the rows area.y + area.height .. area.y
// (y grows upwards). The axis ranges are the tick-rounded ones the chart draws.
struct PlotArea {
  cv::Rect area;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  double x_step = 1, y_step = 1;  // between ticks; the ranges are whole multiples of them
  cv::Point2d ToPixel(double x, double y) const;
};

// Text and size common to both charts. Sizes in pixels.
struct ChartOptions {
  int width = 1000, height = 520;
  std::string title, x_label, y_label;
};

// One line of a line chart: y over x, the same length; a non-finite y leaves a gap (the line
// is broken there, nothing is drawn for it). An empty label keeps the line out of the legend.
struct LineSeries {
  std::string label;
  std::vector<double> x, y;
};

// A horizontal reference line (e.g. a threshold), dashed, labelled at its left end.
struct ReferenceLine {
  double y = 0;
  std::string label;
};

struct LineChartOptions : ChartOptions {
  std::vector<ReferenceLine> reference_lines;
  bool y_from_zero = true;  // the y axis starts at 0 (errors); otherwise at the data's minimum
};

// The plot area and axis ranges LineChart draws with: x over the series' range, y from 0 (or
// the minimum) to the largest finite y or reference line, each widened to round ticks.
PlotArea LineChartArea(const std::vector<LineSeries>& series, const LineChartOptions& options);
cv::Mat LineChart(const std::vector<LineSeries>& series, const LineChartOptions& options);

// A grouped bar chart: `values[s][c]` is the bar of series s (a configuration) in group c (a
// category, e.g. a joint), drawn side by side in the group and coloured per series, with a
// legend of `series_labels`. A non-finite value draws no bar (the slot stays empty). The y axis
// runs from 0 to the largest finite value, widened to a round tick.
PlotArea BarChartArea(const std::vector<std::string>& categories,
                      const std::vector<std::vector<double>>& values, const ChartOptions& options);
cv::Mat GroupedBarChart(const std::vector<std::string>& categories,
                        const std::vector<std::string>& series_labels,
                        const std::vector<std::vector<double>>& values,
                        const ChartOptions& options);
// The horizontal pixel span [left, right) of bar (series s, group c) in a chart of `area`.
std::pair<int, int> BarSpan(const PlotArea& area, int categories, int series, int s, int c);

// The colour (BGR) of series i: a fixed palette of ten, distinguishable, repeated.
cv::Scalar SeriesColour(int i);

}  // namespace mocap
