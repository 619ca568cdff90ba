#include "mocap/camera.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <cstring>
#include <filesystem>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "mocap/io.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

// A fresh folder per test so that parallel test runs do not collide.
class CameraFileTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = (fs::path(::testing::TempDir()) /
            ("mocap_camera_test_" + std::to_string(::getpid()) + "_" + info->name()))
               .string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (fs::path(dir_) / name).string(); }

  std::string dir_;
};

// Doubles compared by bit pattern: a round trip must not lose a single ulp.
bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

Camera RandomCamera(std::mt19937* rng) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Camera c;
  c.name = "C1";
  c.width = 656;
  c.height = 490;
  c.fc = Eigen::Vector2d(500 + 100 * u(*rng), 500 + 100 * u(*rng));
  c.cc = Eigen::Vector2d(328 + 10 * u(*rng), 245 + 10 * u(*rng));
  c.alpha_c = 0.0;
  c.kc << -0.2 * std::abs(u(*rng)), 0.05 * u(*rng), 0.002 * u(*rng), 0.002 * u(*rng),
      0.01 * u(*rng);
  const Eigen::Vector3d axis = Eigen::Vector3d(u(*rng), u(*rng), u(*rng)).normalized();
  c.R = Eigen::AngleAxisd(0.3 * u(*rng), axis).toRotationMatrix();
  c.T = Eigen::Vector3d(100 * u(*rng), 100 * u(*rng), 3000 + 100 * u(*rng));
  return c;
}

TEST_F(CameraFileTest, CalWriteReadRoundTripIsExact) {
  std::mt19937 rng(1);
  Camera c = RandomCamera(&rng);
  c.alpha_c = 1.0 / 3.0;  // not representable in a short decimal
  c.kc(4) = -0.0;
  c.T(0) = 1e-310;                              // subnormal
  const std::string path = Path("sub/C1.cal");  // the parent folder is created on write
  WriteCalFile(path, c);
  const Camera r = ReadCalFile(path, 640, 480);
  EXPECT_EQ(r.width, 640);
  EXPECT_EQ(r.height, 480);
  for (int i = 0; i < 2; ++i) EXPECT_TRUE(SameBits(r.fc(i), c.fc(i))) << i;
  for (int i = 0; i < 2; ++i) EXPECT_TRUE(SameBits(r.cc(i), c.cc(i))) << i;
  EXPECT_TRUE(SameBits(r.alpha_c, c.alpha_c));
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(SameBits(r.kc(i), c.kc(i))) << i;
  for (int i = 0; i < 9; ++i) EXPECT_TRUE(SameBits(r.R.data()[i], c.R.data()[i])) << i;
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(SameBits(r.T(i), c.T(i))) << i;
  // No temporary left behind by the atomic write.
  int files = 0;
  for (const auto& entry : fs::directory_iterator(Path("sub"))) {
    ++files;
    EXPECT_EQ(entry.path().filename().string(), "C1.cal");
  }
  EXPECT_EQ(files, 1);
}

TEST(CameraTest, ProjectMatchesOpenCv) {
  std::mt19937 rng(2);
  const Camera c = RandomCamera(&rng);
  ASSERT_NE(c.kc(0), 0.0);

  // Points in front of the camera within a moderate field of view, so the distortion
  // polynomial stays in its sensible range.
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<cv::Point3d> object;
  std::vector<Eigen::Vector3d> world;
  for (int i = 0; i < 100; ++i) {
    const double z = 1500 + 3000 * std::abs(u(rng));
    const Eigen::Vector3d xc(0.5 * z * u(rng), 0.4 * z * u(rng), z);
    const Eigen::Vector3d w = c.R.transpose() * (xc - c.T);
    world.push_back(w);
    object.emplace_back(w.x(), w.y(), w.z());
  }

  cv::Mat rmat(3, 3, CV_64F);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) rmat.at<double>(r, col) = c.R(r, col);
  }
  cv::Mat rvec;
  cv::Rodrigues(rmat, rvec);
  const cv::Mat tvec = (cv::Mat_<double>(3, 1) << c.T(0), c.T(1), c.T(2));
  const cv::Mat k = (cv::Mat_<double>(3, 3) << c.fc(0), 0, c.cc(0), 0, c.fc(1), c.cc(1), 0, 0, 1);
  const cv::Mat dist = (cv::Mat_<double>(1, 5) << c.kc(0), c.kc(1), c.kc(2), c.kc(3), c.kc(4));
  std::vector<cv::Point2d> image;
  cv::projectPoints(object, rvec, tvec, k, dist, image);

  for (int i = 0; i < 100; ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(c.Project(world[i], &uv)) << i;
    EXPECT_NEAR(uv.x(), image[i].x, 1e-6) << i;
    EXPECT_NEAR(uv.y(), image[i].y, 1e-6) << i;
  }

  // Skew: OpenCV has none, so check it against the formula u = fc1 (xd + alpha_c yd) + cc1
  // with yd recovered from v.
  Camera skewed = c;
  skewed.alpha_c = 0.01;
  for (int i = 0; i < 100; ++i) {
    Eigen::Vector2d uv;
    ASSERT_TRUE(skewed.Project(world[i], &uv));
    const double yd = (image[i].y - c.cc(1)) / c.fc(1);
    EXPECT_NEAR(uv.x(), image[i].x + c.fc(0) * skewed.alpha_c * yd, 1e-6) << i;
    EXPECT_NEAR(uv.y(), image[i].y, 1e-6) << i;
  }
}

TEST(CameraTest, ProjectRejectsPointsAtOrBehindCamera) {
  std::mt19937 rng(3);
  Camera c = RandomCamera(&rng);
  // Identity rotation so that the camera depth is exactly world z + 100, with no rounding
  // that could move a point across the camera plane.
  c.R.setIdentity();
  c.T = Eigen::Vector3d(5, -3, 100);
  const Eigen::Vector2d sentinel(-7, -7);
  for (double z : {-1100.0, -100.5, -100.0}) {
    Eigen::Vector2d uv = sentinel;
    EXPECT_FALSE(c.Project(Eigen::Vector3d(10, 20, z), &uv)) << z;
    EXPECT_EQ(uv, sentinel) << "uv must be left untouched";
  }
  Eigen::Vector2d uv;
  EXPECT_TRUE(c.Project(Eigen::Vector3d(10, 20, -99.5), &uv));
  EXPECT_FALSE(c.Project(c.Center(), &uv));
}

TEST(CameraTest, CenterIsMinusRTransposeT) {
  std::mt19937 rng(4);
  const Camera c = RandomCamera(&rng);
  EXPECT_LT((c.Center() - (-c.R.transpose() * c.T)).norm(), 1e-9);
  EXPECT_LT((c.R * c.Center() + c.T).norm(), 1e-9);
}

TEST(CameraTest, LookAtCameraOrientation) {
  // Standing on the -y side looking along +y with z up: +x is to the camera's right.
  const Eigen::Vector3d eye(0, -4000, 1000), target(0, 0, 1000), up(0, 0, 1);
  const Camera c = MakeLookAtCamera("C1", eye, target, up, 640, 480, 600);
  EXPECT_EQ(c.name, "C1");
  EXPECT_EQ(c.width, 640);
  EXPECT_EQ(c.height, 480);
  EXPECT_EQ(c.fc, Eigen::Vector2d(600, 600));
  EXPECT_EQ(c.cc, Eigen::Vector2d(319.5, 239.5));
  EXPECT_EQ(c.alpha_c, 0.0);
  EXPECT_TRUE(c.kc.isZero());
  EXPECT_LT((c.R * c.R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
  EXPECT_NEAR(c.R.determinant(), 1.0, 1e-12);
  EXPECT_LT((c.Center() - eye).norm(), 1e-9);

  Eigen::Vector2d at_target, above, right, ahead;
  ASSERT_TRUE(c.Project(target, &at_target));
  EXPECT_NEAR(at_target.x(), c.cc.x(), 1e-9);
  EXPECT_NEAR(at_target.y(), c.cc.y(), 1e-9);

  ASSERT_TRUE(c.Project(target + 500 * up, &above));
  EXPECT_LT(above.y(), at_target.y() - 10) << "up in the world must be up in the image";
  EXPECT_NEAR(above.x(), at_target.x(), 1e-9);

  ASSERT_TRUE(c.Project(target + Eigen::Vector3d(500, 0, 0), &right));
  EXPECT_GT(right.x(), at_target.x() + 10) << "the camera's right must be right in the image";
  EXPECT_NEAR(right.y(), at_target.y(), 1e-9);

  Eigen::Vector2d behind;
  EXPECT_FALSE(c.Project(eye - (target - eye), &behind));
  ASSERT_TRUE(c.Project(target + (target - eye), &ahead));
}

TEST(CameraTest, LookAtCameraGeneralPose) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const Eigen::Vector3d up(0, 0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::Vector3d eye(3000 * u(rng), 3000 * u(rng), 500 + 2000 * std::abs(u(rng)));
    const Eigen::Vector3d target(200 * u(rng), 200 * u(rng), 900);
    const Camera c = MakeLookAtCamera("C", eye, target, up, 656, 490, 500);
    EXPECT_NEAR(c.R.determinant(), 1.0, 1e-12);
    Eigen::Vector2d t, a;
    ASSERT_TRUE(c.Project(target, &t));
    EXPECT_LT((t - c.cc).norm(), 1e-6);
    ASSERT_TRUE(c.Project(target + 100 * up, &a));
    EXPECT_LT(a.y(), t.y()) << trial;
    // The image x axis is horizontal: it has no world-up component.
    EXPECT_NEAR(c.R.row(0).dot(up), 0.0, 1e-12);
  }
}

TEST(CameraTest, LookAtCameraRejectsDegenerateInput) {
  const Eigen::Vector3d up(0, 0, 1);
  EXPECT_THROW(MakeLookAtCamera("C", {0, 0, 0}, {0, 0, 0}, up, 10, 10, 10), std::runtime_error);
  EXPECT_THROW(MakeLookAtCamera("C", {0, 0, 3000}, {0, 0, 0}, up, 10, 10, 10), std::runtime_error);
}

// Expects `f` to throw std::runtime_error whose message contains every string of `parts`.
template <typename F>
void ExpectErrorContaining(F f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no exception";
  } catch (const std::runtime_error& e) {
    for (const std::string& p : parts) {
      EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
          << "'" << e.what() << "' does not contain '" << p << "'";
    }
  }
}

TEST_F(CameraFileTest, ReadCalFileErrorsNameTheFile) {
  const std::string missing = Path("missing.cal");
  ExpectErrorContaining([&] { ReadCalFile(missing, 10, 10); }, {missing});

  std::mt19937 rng(6);
  const std::string good = Path("good.cal");
  WriteCalFile(good, RandomCamera(&rng));
  const std::string text = ReadFile(good);

  // Truncated: drop the last number (and the newline after it).
  const std::string truncated = Path("truncated.cal");
  const size_t last_space = text.find_last_of(' ');
  WriteFileAtomic(truncated, text.substr(0, last_space) + "\n");
  ExpectErrorContaining([&] { ReadCalFile(truncated, 10, 10); }, {truncated, "got 21"});

  const std::string empty = Path("empty.cal");
  WriteFileAtomic(empty, "");
  ExpectErrorContaining([&] { ReadCalFile(empty, 10, 10); }, {empty, "got 0"});

  const std::string extra = Path("extra.cal");
  WriteFileAtomic(extra, text + "1.0\n");
  ExpectErrorContaining([&] { ReadCalFile(extra, 10, 10); }, {extra, "got 23"});

  const std::string garbage = Path("garbage.cal");
  WriteFileAtomic(garbage, "500 500 328 245 0 0 0 0 0 0 1 0 0 0 1 0 0 0 1 0 0 3000x\n");
  ExpectErrorContaining([&] { ReadCalFile(garbage, 10, 10); }, {garbage, "3000x"});

  const std::string nan = Path("nan.cal");
  WriteFileAtomic(nan, "500 500 328 245 nan 0 0 0 0 0 1 0 0 0 1 0 0 0 1 0 0 3000\n");
  ExpectErrorContaining([&] { ReadCalFile(nan, 10, 10); }, {nan, "nan"});
}

TEST_F(CameraFileTest, ReadCalFileAcceptsAnyWhitespace) {
  const std::string path = Path("ws.cal");
  WriteFileAtomic(path, "  500\t501\r\n328 245\n\n0\n-0.1 0.01 0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 2 3");
  const Camera c = ReadCalFile(path, 656, 490);
  EXPECT_EQ(c.fc, Eigen::Vector2d(500, 501));
  EXPECT_EQ(c.kc(0), -0.1);
  EXPECT_EQ(c.R, Eigen::Matrix3d::Identity());
  EXPECT_EQ(c.T, Eigen::Vector3d(1, 2, 3));
}

}  // namespace
}  // namespace mocap
