#include <opencv2/imgproc.hpp>

#include "synth_internal.h"

namespace mocap::synth_internal {

// Optics and sensor: a slight blur (no real lens is pixel-sharp), vignetting, Gaussian noise,
// 8-bit rounding.
cv::Mat FinishImage(const cv::Mat& linear, const cv::Mat& vignette, double sigma,
                    uint64_t noise_seed) {
  cv::Mat image;
  cv::GaussianBlur(linear, image, cv::Size(3, 3), 0.7, 0.7, cv::BORDER_REPLICATE);
  cv::multiply(image, vignette, image);
  if (sigma > 0) {
    cv::Mat noise(image.size(), CV_32FC3);
    cv::RNG rng(noise_seed);
    rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(sigma));
    image += noise;
  }
  cv::Mat out;
  image.convertTo(out, CV_8UC3);  // rounds and saturates
  return out;
}

cv::Mat MakeVignette(int width, int height) {
  cv::Mat v(height, width, CV_32FC3);
  const double cx = (width - 1) / 2.0, cy = (height - 1) / 2.0;
  const double r2_max = cx * cx + cy * cy;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / r2_max;
      const float f = static_cast<float>(1.0 - 0.18 * r2);
      v.at<cv::Vec3f>(y, x) = cv::Vec3f(f, f, f);
    }
  }
  return v;
}
}  // namespace mocap::synth_internal
