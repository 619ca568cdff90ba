#include "mocap/plot.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mocap {
namespace {

// The largest channel difference between the pixel and the colour.
double ColourDistance(const cv::Mat& img, cv::Point at, const cv::Scalar& c) {
  const cv::Vec3b v = img.at<cv::Vec3b>(at);
  double d = 0;
  for (int k = 0; k < 3; ++k) d = std::max(d, std::abs(v[k] - c[k]));
  return d;
}

// Whether some pixel within `radius` of `at` has (almost) the colour.
bool ColourNear(const cv::Mat& img, cv::Point2d at, const cv::Scalar& c, int radius = 1) {
  for (int dy = -radius; dy <= radius; ++dy) {
    for (int dx = -radius; dx <= radius; ++dx) {
      const cv::Point q(cvRound(at.x) + dx, cvRound(at.y) + dy);
      if (q.inside(cv::Rect(0, 0, img.cols, img.rows)) && ColourDistance(img, q, c) < 40) {
        return true;
      }
    }
  }
  return false;
}

TEST(LineChart, HasTheRequestedSizeAndRoundAxes) {
  LineChartOptions o;
  o.width = 640;
  o.height = 360;
  o.reference_lines = {{150, "lost track"}};
  const std::vector<LineSeries> s = {{"run", {0, 1, 2, 3}, {12, 40, 97, 60}}};
  const cv::Mat img = LineChart(s, o);
  EXPECT_EQ(img.cols, 640);
  EXPECT_EQ(img.rows, 360);
  EXPECT_EQ(img.type(), CV_8UC3);
  // y from 0 to a round value covering the data and the reference line.
  const PlotArea p = LineChartArea(s, o);
  EXPECT_EQ(p.y_min, 0);
  EXPECT_GE(p.y_max, 150);
  EXPECT_LE(p.y_max, 200);
  EXPECT_LE(p.x_min, 0);
  EXPECT_GE(p.x_max, 3);
}

// A data point lands where the axis mapping puts it, and nowhere else along its column.
TEST(LineChart, DataPointIsDrawnAtTheMappedPixel) {
  LineChartOptions o;
  const std::vector<LineSeries> s = {{"", {0, 10, 20}, {20, 80, 20}}};
  const cv::Mat img = LineChart(s, o);
  const PlotArea p = LineChartArea(s, o);
  const cv::Point2d peak = p.ToPixel(10, 80);
  EXPECT_TRUE(p.area.contains(cv::Point(cvRound(peak.x), cvRound(peak.y))));
  EXPECT_TRUE(ColourNear(img, peak, SeriesColour(0)));
  // 20 px above and below the peak (the line's only point in this column) is no line.
  EXPECT_FALSE(ColourNear(img, peak + cv::Point2d(0, -20), SeriesColour(0)));
  EXPECT_FALSE(ColourNear(img, peak + cv::Point2d(0, 20), SeriesColour(0)));
  // The mapping itself: the corners of the ranges are the corners of the area.
  EXPECT_NEAR(p.ToPixel(p.x_min, p.y_min).x, p.area.x, 1e-9);
  EXPECT_NEAR(p.ToPixel(p.x_min, p.y_min).y, p.area.y + p.area.height, 1e-9);
  EXPECT_NEAR(p.ToPixel(p.x_max, p.y_max).x, p.area.x + p.area.width, 1e-9);
  EXPECT_NEAR(p.ToPixel(p.x_max, p.y_max).y, p.area.y, 1e-9);
}

// A NaN breaks the line: no segment joins its neighbours, and it does not spoil the axis range.
TEST(LineChart, NaNIsSkippedNotDrawn) {
  LineChartOptions o;
  const std::vector<LineSeries> s = {{"", {0, 1, 2}, {10, std::nan(""), 30}}};
  const PlotArea p = LineChartArea(s, o);
  EXPECT_TRUE(std::isfinite(p.y_max));
  EXPECT_GE(p.y_max, 30);
  const cv::Mat img = LineChart(s, o);
  // The two finite points are drawn (as isolated points) ...
  EXPECT_TRUE(ColourNear(img, p.ToPixel(0, 10) + cv::Point2d(1, 0), SeriesColour(0)));
  EXPECT_TRUE(ColourNear(img, p.ToPixel(2, 30), SeriesColour(0)));
  // ... and the straight line between them, which joining across the NaN would draw, is not.
  EXPECT_FALSE(ColourNear(img, p.ToPixel(1, 20), SeriesColour(0), 2));
  EXPECT_FALSE(ColourNear(img, p.ToPixel(0.5, 15), SeriesColour(0), 2));
}

// Each bar spans from the axis to its value, in its own colour and slot; a NaN bar is empty.
TEST(GroupedBarChart, BarTopsAndSlotsFollowTheMapping) {
  ChartOptions o;
  o.width = 800;
  o.height = 400;
  const std::vector<std::string> cats = {"left_knee", "head", "pelvis"};
  const std::vector<std::vector<double>> values = {{40, 10, std::nan("")}, {20, 70, 5}};
  const cv::Mat img = GroupedBarChart(cats, {"B", "HD"}, values, o);
  ASSERT_EQ(img.cols, 800);
  ASSERT_EQ(img.rows, 400);
  const PlotArea p = BarChartArea(cats, values, o);
  EXPECT_EQ(p.y_min, 0);
  EXPECT_GE(p.y_max, 70);
  for (int s = 0; s < 2; ++s) {
    for (int c = 0; c < 3; ++c) {
      SCOPED_TRACE(std::to_string(s) + "," + std::to_string(c));
      const auto [left, right] = BarSpan(p, 3, 2, s, c);
      const int mid = (left + right) / 2;
      const double v = values[s][c];
      const int base = p.area.y + p.area.height;
      if (std::isnan(v)) {
        EXPECT_FALSE(ColourNear(img, {double(mid), base - 3.0}, SeriesColour(s), 0));
        continue;
      }
      const int top = cvRound(p.ToPixel(0, v).y);
      EXPECT_LT(ColourDistance(img, {mid, top + 1}, SeriesColour(s)), 1);  // just inside
      EXPECT_LT(ColourDistance(img, {mid, base - 2}, SeriesColour(s)), 1);
      EXPECT_GE(ColourDistance(img, {mid, top - 3}, SeriesColour(s)), 40);  // above the top
    }
  }
}

}  // namespace
}  // namespace mocap
