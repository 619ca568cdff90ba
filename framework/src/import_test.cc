// `mocap import` (import.h): calibration readers against OpenCV's own projection, the world
// conversion, bad input, and imports of videos (a truncated one included) and image folders.
#include "mocap/import.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iostream>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/persistence.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <random>

#include "mocap/io.h"
#include "mocap/sequence.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 160, kHeight = 120;

// A camera as another tool stores it: OpenCV's rvec, tvec, K and distortion, in the file's units.
struct FileCamera {
  std::string name;
  cv::Mat rvec, tvec, k, dist;
  cv::Mat rmat;
};

// Looking at the file's origin from `eye` with the file's `up`; distortion as OpenCV orders it.
FileCamera MakeFileCamera(const std::string& name, const Eigen::Vector3d& eye,
                          const Eigen::Vector3d& up, double focal, const cv::Mat& dist,
                          const Eigen::Vector3d& target = Eigen::Vector3d::Zero()) {
  const Camera c = MakeLookAtCamera(name, eye, target, up, kWidth, kHeight, focal);
  FileCamera f;
  f.name = name;
  f.rmat = cv::Mat(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) f.rmat.at<double>(i, j) = c.R(i, j);
  }
  cv::Rodrigues(f.rmat, f.rvec);
  f.tvec = (cv::Mat_<double>(3, 1) << c.T(0), c.T(1), c.T(2));
  f.k =
      (cv::Mat_<double>(3, 3) << focal, 0, c.cc(0) + 3.0, 0, focal * 1.01, c.cc(1) - 2.0, 0, 0, 1);
  f.dist = dist;
  return f;
}

cv::Mat Dist5() { return (cv::Mat_<double>(1, 5) << -0.2, 0.05, 0.001, -0.0005, 0.01); }

// A textured empty scene, and the same with a bright blob (a stand-in subject) at x.
cv::Mat Scene(int camera) {
  cv::Mat m(kHeight, kWidth, CV_8UC3);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      m.at<cv::Vec3b>(y, x) = cv::Vec3b(static_cast<uchar>(40 + x / 2), static_cast<uchar>(60 + y),
                                        static_cast<uchar>(80 + 30 * camera));
    }
  }
  return m;
}
cv::Mat WithBlob(const cv::Mat& scene, int x) {
  cv::Mat m = scene.clone();
  cv::rectangle(m, cv::Rect(x, 40, 16, 40), cv::Scalar(255, 255, 255), cv::FILLED);
  return m;
}

double MeanAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar s = cv::mean(d);
  return (s[0] + s[1] + s[2]) / 3.0;
}

class ImportTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = (fs::path(::testing::TempDir()) /
            ("mocap_import_test_" + std::to_string(::getpid()) + "_" + info->name()))
               .string();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Path(const std::string& name) const { return (fs::path(dir_) / name).string(); }

  // The cameras as an OpenCV YAML/XML file: one node per camera, rvec/tvec or R/T.
  std::string WriteOpenCv(const std::string& name, const std::vector<FileCamera>& cameras,
                          bool rotation_matrix) const {
    const std::string path = Path(name);
    cv::FileStorage fs(path, cv::FileStorage::WRITE);
    for (const FileCamera& c : cameras) {
      fs << c.name << "{";
      fs << "camera_matrix" << c.k << "distortion_coefficients" << c.dist;
      if (rotation_matrix) {
        fs << "R" << c.rmat << "T" << c.tvec;
      } else {
        fs << "rvec" << c.rvec << "tvec" << c.tvec;
      }
      fs << "image_width" << kWidth << "image_height" << kHeight << "}";
    }
    fs.release();
    return path;
  }

  // `frames` images into a folder named after the camera.
  std::string WriteImages(const std::string& folder, const std::vector<cv::Mat>& frames) const {
    const std::string path = Path(folder);
    fs::create_directories(path);
    for (size_t i = 0; i < frames.size(); ++i) {
      cv::imwrite(path + "/frame" + std::to_string(i) + ".png", frames[i]);
    }
    return path;
  }

  std::string WriteVideo(const std::string& name, const std::vector<cv::Mat>& frames) const {
    const std::string path = Path(name);
    cv::VideoWriter writer(path, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25.0,
                           cv::Size(kWidth, kHeight));
    EXPECT_TRUE(writer.isOpened()) << path;
    for (const cv::Mat& f : frames) writer.write(f);
    writer.release();
    return path;
  }

  std::string WriteSpec(const Json& spec) const {
    const std::string path = Path("spec.json");
    WriteFileAtomic(path, spec.dump(2));
    return path;
  }

  std::string dir_;
};

// The acceptance test of the conversion: a calibration in a z-down world in metres, with
// distortion; the check picture's origin and axis tips (drawn with our converted, re-read camera)
// must land where OpenCV projects the same world points with the file's own rvec/tvec/K/dist.
TEST_F(ImportTest, CheckPictureOriginLandsWhereOpenCvProjectsIt) {
  const Eigen::Vector3d down_up(0, 0, -1);  // the file's up is -z
  const std::vector<FileCamera> cams = {
      // Looking beside the origin, so that it projects off-centre, where the distortion acts.
      MakeFileCamera("C1", {3.0, -1.0, -1.6}, down_up, 150.0, Dist5(), {0.4, -0.5, 0.0}),
      MakeFileCamera("C2", {-2.0, -2.5, -2.2}, down_up, 130.0,
                     (cv::Mat_<double>(1, 4) << 0.1, -0.02, 0.0, 0.002), {-0.5, 0.3, 0.0})};
  WriteOpenCv("calib.yml", cams, false);
  WriteImages("c1", {Scene(0), Scene(0)});
  WriteImages("c2", {Scene(1), Scene(1)});
  const std::string spec = WriteSpec(
      {{"fps", 50},
       {"calibration", {{"format", "opencv"}, {"file", "calib.yml"}}},
       {"world", {{"units", "m"}, {"up", "-z"}}},
       {"cameras", {{{"name", "C1"}, {"images", "c1"}}, {{"name", "C2"}, {"images", "c2"}}}}});
  ImportOptions quiet;
  quiet.quiet = true;
  const ImportResult result = ImportSequence(ReadImportSpecFile(spec), Path("seq"), quiet);
  ASSERT_EQ(result.frame_count, 2);
  const SequenceReader seq(Path("seq"));

  // Our origin and 500 mm axis tips, in the file's world: X_file = M^T X / s, M = diag(1,-1,-1).
  const std::vector<cv::Point3d> file_points = {{0, 0, 0}, {0.5, 0, 0}, {0, -0.5, 0}, {0, 0, -0.5}};
  for (size_t c = 0; c < cams.size(); ++c) {
    std::vector<cv::Point2d> expected;
    cv::projectPoints(file_points, cams[c].rvec, cams[c].tvec, cams[c].k, cams[c].dist, expected);
    const CheckPictureGeometry g = ComputeCheckPicture(seq.cameras()[c]);
    ASSERT_TRUE(g.origin.has_value());
    double worst = (*g.origin - Eigen::Vector2d(expected[0].x, expected[0].y)).norm();
    for (int a = 0; a < 3; ++a) {
      if (g.axis_tips[a]) {
        worst = std::max(
            worst,
            (*g.axis_tips[a] - Eigen::Vector2d(expected[a + 1].x, expected[a + 1].y)).norm());
      }
    }
    std::cout << cams[c].name << ": origin at (" << g.origin->x() << ", " << g.origin->y()
              << ") px; largest distance to cv::projectPoints " << worst << " px\n";
    EXPECT_NEAR(g.origin->x(), expected[0].x, 0.01) << cams[c].name;
    EXPECT_NEAR(g.origin->y(), expected[0].y, 0.01) << cams[c].name;
    for (int a = 0; a < 3; ++a) {
      ASSERT_TRUE(g.axis_tips[a].has_value()) << a;
      EXPECT_NEAR(g.axis_tips[a]->x(), expected[a + 1].x, 0.01) << cams[c].name << " axis " << a;
      EXPECT_NEAR(g.axis_tips[a]->y(), expected[a + 1].y, 0.01) << cams[c].name << " axis " << a;
    }
    // The axes are drawn and start at the origin; the floor grid is drawn too.
    ASSERT_FALSE(g.axes[0].empty());
    EXPECT_LT((g.axes[0].front().front() - *g.origin).norm(), 1e-9);
    EXPECT_FALSE(g.grid.empty());
    const cv::Mat check = cv::imread(Path("seq/check/" + cams[c].name + ".png"));
    ASSERT_EQ(check.cols, kWidth);
    EXPECT_GT(MeanAbsDiff(check, Scene(static_cast<int>(c))), 0.5);  // something was drawn
  }
  EXPECT_EQ(seq.header().extra["import"]["world"]["up"], "-z");
  EXPECT_EQ(seq.header().extra["import"]["world"]["units"], "m");
}

// The same two cameras as an EasyMocap pair (rvec R_ and matrix Rot_), an OpenCV XML file with
// R/T and a YAML `cameras:` list with rvec/tvec: all read to the same cameras.
TEST_F(ImportTest, EasyMocapPairAndOpenCvVariantsReadTheSameCameras) {
  const Eigen::Vector3d up(0, 0, 1);
  const std::vector<FileCamera> cams = {
      MakeFileCamera("1", {3.0, -1.0, 1.6}, up, 150.0, Dist5()),
      MakeFileCamera("2", {-2.0, -2.5, 2.2}, up, 130.0, Dist5() * 0.5)};
  {
    cv::FileStorage intri(Path("intri.yml"), cv::FileStorage::WRITE);
    cv::FileStorage extri(Path("extri.yml"), cv::FileStorage::WRITE);
    intri << "names"
          << "["
          << "1"
          << "2"
          << "]";
    extri << "names"
          << "["
          << "1"
          << "2"
          << "]";
    for (const FileCamera& c : cams) {
      intri << "K_" + c.name << c.k << "dist_" + c.name << c.dist;
      extri << "R_" + c.name << c.rvec << "Rot_" + c.name << c.rmat << "T_" + c.name << c.tvec;
    }
  }
  // EasyMocap's names are numbers, which cv::FileStorage refuses as node names: `cameras:` lists.
  auto write_list = [&](const std::string& name, bool rotation_matrix) {
    cv::FileStorage fs(Path(name), cv::FileStorage::WRITE);
    fs << "cameras"
       << "[";
    for (const FileCamera& c : cams) {
      fs << "{"
         << "name" << c.name << "K" << c.k << "dist" << c.dist;
      if (rotation_matrix) {
        fs << "R" << c.rmat << "T" << c.tvec;
      } else {
        fs << "rvec" << c.rvec << "tvec" << c.tvec;
      }
      fs << "image_size"
         << "[" << kWidth << kHeight << "]"
         << "}";
    }
    fs << "]";
  };
  write_list("calib.xml", true);
  write_list("list.yml", false);
  const auto easy = ReadEasyMocapCalibration(Path("intri.yml"), Path("extri.yml"));
  const auto xml = ReadOpenCvCalibration(Path("calib.xml"));
  const auto list = ReadOpenCvCalibration(Path("list.yml"));
  ASSERT_EQ(easy.size(), 2u);
  ASSERT_EQ(xml.size(), 2u);
  ASSERT_EQ(list.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    for (const auto* other : {&xml, &list}) {
      const Camera& a = easy[i];
      const Camera& b = (*other)[i];
      EXPECT_EQ(a.name, b.name);
      EXPECT_EQ(a.fc, b.fc);
      EXPECT_EQ(a.cc, b.cc);
      EXPECT_EQ(a.kc, b.kc);
      EXPECT_LT((a.R - b.R).norm(), 1e-12) << a.name;  // Rodrigues and back
      EXPECT_LT((a.T - b.T).norm(), 1e-15) << a.name;
    }
    EXPECT_EQ(easy[i].name, cams[i].name);
    EXPECT_EQ(easy[i].fc.x(), cams[i].k.at<double>(0, 0));
    EXPECT_EQ(easy[i].kc(4), cams[i].dist.at<double>(0, 4));
    EXPECT_EQ(xml[i].width, kWidth);  // image_width and image_height read
    EXPECT_EQ(easy[i].width, 0);      // EasyMocap's pair gives none here
  }
}

// Every up option and unit: a point projects to the same pixel before and after conversion.
TEST_F(ImportTest, WorldConversionKeepsEveryProjection) {
  const std::vector<std::pair<std::string, Eigen::Vector3d>> ups = {
      {"+z", {0, 0, 1}},  {"-z", {0, 0, -1}}, {"+y", {0, 1, 0}},
      {"-y", {0, -1, 0}}, {"+x", {1, 0, 0}},  {"-x", {-1, 0, 0}}};
  for (const auto& [up, axis] : ups) {
    const Eigen::Matrix3d m = UpAxisRotation(up);
    EXPECT_NEAR(m.determinant(), 1.0, 1e-15) << up;
    EXPECT_LT((m * axis - Eigen::Vector3d::UnitZ()).norm(), 1e-15) << up;
    EXPECT_LT((m * m.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-15) << up;
    for (const std::string units : {"mm", "cm", "m"}) {
      const double s = UnitScaleMm(units);
      // A camera about 3.6 m away (in file units) looking at the origin, the file's up its up.
      Camera file = MakeLookAtCamera("C1", Eigen::Vector3d(3000, -1000, 1600) / s,
                                     Eigen::Vector3d::Zero(), axis, 640, 480, 500);
      file.kc << -0.1, 0.02, 0.001, 0.0005, 0.0;
      WorldConversion conversion;
      conversion.units = units;
      conversion.up = up;
      conversion.origin_mm = Eigen::Vector3d(120, -340, 15);
      const Camera ours = ConvertWorld(conversion, file);
      EXPECT_NO_THROW(CheckCalibration(ours, up + " " + units));
      std::mt19937 rng(7);
      std::uniform_real_distribution<double> u(-500.0, 500.0);
      for (int i = 0; i < 20; ++i) {
        const Eigen::Vector3d x_file = Eigen::Vector3d(u(rng), u(rng), u(rng)) / s;
        Eigen::Vector2d a, b;
        ASSERT_TRUE(file.Project(x_file, &a));
        ASSERT_TRUE(ours.Project(ConvertPoint(conversion, x_file), &b)) << up << " " << units;
        EXPECT_LT((a - b).norm(), 1e-6) << up << " " << units << " point " << i;
      }
      // The file's up is our +z; the converted camera centre is the file's, converted.
      const Eigen::Vector3d up_ours =
          ConvertPoint(conversion, axis) - ConvertPoint(conversion, Eigen::Vector3d::Zero());
      EXPECT_LT((up_ours.normalized() - Eigen::Vector3d::UnitZ()).norm(), 1e-12) << up;
      EXPECT_LT((ours.Center() - ConvertPoint(conversion, file.Center())).norm(), 1e-6) << up;
    }
  }
  EXPECT_THROW(UpAxisRotation("up"), std::invalid_argument);
  EXPECT_THROW(UnitScaleMm("ft"), std::invalid_argument);
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST_F(ImportTest, BadInputNamesTheFileCameraAndKey) {
  const FileCamera c1 = MakeFileCamera("C1", {3, -1, 1.6}, {0, 0, 1}, 150, Dist5());
  const FileCamera c2 = MakeFileCamera("C2", {-2, -2, 2}, {0, 0, 1}, 150, Dist5());
  auto write = [&](const std::string& name, const std::function<void(cv::FileStorage&)>& body) {
    cv::FileStorage fs(Path(name), cv::FileStorage::WRITE);
    body(fs);
    return Path(name);
  };
  // C2 without tvec.
  const std::string no_t = write("calib.yml", [&](cv::FileStorage& fs) {
    fs << "C1"
       << "{"
       << "K" << c1.k << "rvec" << c1.rvec << "tvec" << c1.tvec << "}";
    fs << "C2"
       << "{"
       << "K" << c2.k << "rvec" << c2.rvec << "}";
  });
  std::string e = ErrorOf([&] { ReadOpenCvCalibration(no_t); });
  EXPECT_NE(e.find("calib.yml: camera C2: no tvec"), std::string::npos) << e;
  // R that is not a rotation.
  const std::string bad_r = write("bad_r.yml", [&](cv::FileStorage& fs) {
    fs << "C1"
       << "{"
       << "K" << c1.k << "R" << c1.rmat * 1.1 << "T" << c1.tvec << "}";
  });
  e = ErrorOf([&] { ReadOpenCvCalibration(bad_r); });
  EXPECT_NE(e.find("bad_r.yml: camera C1: key R: not a rotation"), std::string::npos) << e;
  // A rational-model coefficient our camera lacks.
  const std::string k4 = write("k4.xml", [&](cv::FileStorage& fs) {
    fs << "C1"
       << "{"
       << "K" << c1.k << "D" << (cv::Mat_<double>(1, 8) << 0.1, 0, 0, 0, 0, 0.3, 0, 0) << "rvec"
       << c1.rvec << "tvec" << c1.tvec << "}";
  });
  e = ErrorOf([&] { ReadOpenCvCalibration(k4); });
  EXPECT_NE(e.find("k4.xml: camera C1: key D: coefficient k4 = 0.3 is not zero"), std::string::npos)
      << e;
  // Not a calibration file at all: cv::FileStorage's exception becomes ours, on one line.
  WriteFileAtomic(Path("junk.yml"), "%YAML:1.0\n---\nC1: {K: [1, 2\n");
  e = ErrorOf([&] { ReadOpenCvCalibration(Path("junk.yml")); });
  EXPECT_EQ(e.find(Path("junk.yml")), 0u) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos) << e;
  // EasyMocap: the extrinsics of a listed camera missing.
  write("intri.yml", [&](cv::FileStorage& fs) {
    fs << "names"
       << "["
       << "C1"
       << "]"
       << "K_C1" << c1.k << "dist_C1" << c1.dist;
  });
  write("extri.yml", [&](cv::FileStorage& fs) {
    fs << "names"
       << "["
       << "C1"
       << "]";
  });
  e = ErrorOf([&] { ReadEasyMocapCalibration(Path("intri.yml"), Path("extri.yml")); });
  EXPECT_NE(e.find("extri.yml: camera C1: no Rot_C1 or R_C1"), std::string::npos) << e;

  // The spec: an unknown up axis at its JSON path.
  const Json base = {{"calibration", {{"format", "opencv"}, {"file", "calib.yml"}}},
                     {"cameras", {{{"name", "C1"}, {"images", "c1"}}}}};
  Json spec = base;
  spec["world"] = {{"up", "up"}};
  try {
    ReadImportSpec(spec, dir_, "x");
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& error) {
    EXPECT_EQ(error.pointer(), "/world/up") << error.what();
  }
  spec = base;
  spec["cameras"][0]["video"] = "c1.avi";  // both video and images
  e = ErrorOf([&] { ReadImportSpec(spec, dir_, "x"); });
  EXPECT_EQ(e.find("/cameras/0: needs exactly one of"), 0u) << e;
  spec = base;
  spec["cameras"][0]["name"] = "../C1";
  e = ErrorOf([&] { ReadImportSpec(spec, dir_, "x"); });
  EXPECT_EQ(e.find("/cameras/0/name: '../C1' cannot name files"), 0u) << e;
  spec = base;
  spec["frames"] = {{"stepp", 2}};
  e = ErrorOf([&] { ReadImportSpec(spec, dir_, "x"); });
  EXPECT_EQ(e.find("/frames/stepp: unknown key"), 0u) << e;

  // A camera name that the calibration does not have, at its JSON path.
  const std::string good = WriteOpenCv("good.yml", {c1, c2}, false);
  WriteImages("c1", {Scene(0)});
  spec = base;
  spec["fps"] = 25;
  spec["calibration"]["file"] = "good.yml";
  spec["cameras"].push_back({{"name", "C9"}, {"images", "c1"}});
  ImportOptions quiet;
  quiet.quiet = true;
  e = ErrorOf([&] { ImportSequence(ReadImportSpec(spec, dir_, "x"), Path("seq"), quiet); });
  EXPECT_EQ(
      e.find("/cameras/1/name: camera 'C9' is not in the calibration " + good + " (it has C1, C2)"),
      0u)
      << e;
  EXPECT_FALSE(fs::exists(Path("seq")));  // nothing half-written
  // A missing video and background, at their JSON paths.
  spec["cameras"][1] = {{"name", "C2"}, {"video", "nope.avi"}};
  e = ErrorOf([&] { ImportSequence(ReadImportSpec(spec, dir_, "x"), Path("seq"), quiet); });
  EXPECT_EQ(e.find("/cameras/1/video: " + Path("nope.avi") + ": missing video"), 0u) << e;
  spec["cameras"][1] = {{"name", "C2"}, {"images", "nope"}};
  e = ErrorOf([&] { ImportSequence(ReadImportSpec(spec, dir_, "x"), Path("seq"), quiet); });
  EXPECT_EQ(e.find("/cameras/1/images: " + Path("nope") + ": missing image folder"), 0u) << e;
  spec["cameras"][1] = {{"name", "C2"}, {"images", "c1"}, {"background", "none.png"}};
  e = ErrorOf([&] { ImportSequence(ReadImportSpec(spec, dir_, "x"), Path("seq"), quiet); });
  EXPECT_EQ(e.find("/cameras/1/background: " + Path("none.png") + ": missing image"), 0u) << e;
  EXPECT_FALSE(fs::exists(Path("seq")));
  // Frames of another size than the calibration's.
  cv::Mat big;
  cv::resize(Scene(0), big, cv::Size(2 * kWidth, 2 * kHeight));
  WriteImages("big", {big});
  spec = base;
  spec["fps"] = 25;
  spec["calibration"]["file"] = "good.yml";
  spec["cameras"][0]["images"] = "big";
  e = ErrorOf([&] { ImportSequence(ReadImportSpec(spec, dir_, "x"), Path("seq"), quiet); });
  EXPECT_NE(e.find("good.yml: camera C1: the calibration is for 160x120 images"), std::string::npos)
      << e;
}

// Videos per camera, an empty-scene video for one and the recording's own median for the other.
TEST_F(ImportTest, VideosImportWithBackgrounds) {
  std::vector<cv::Mat> v1, v2, empty;
  for (int f = 0; f < 8; ++f) {
    v1.push_back(WithBlob(Scene(0), 10 + 18 * f));  // the blob never stays: the median drops it
    v2.push_back(WithBlob(Scene(1), 130 - 15 * f));
  }
  for (int f = 0; f < 5; ++f) empty.push_back(Scene(0));
  WriteVideo("c1.avi", v1);
  WriteVideo("c2.avi", v2);
  WriteVideo("empty_c1.avi", empty);
  const FileCamera c1 = MakeFileCamera("C1", {3, -1, 1.6}, {0, 0, 1}, 150, Dist5());
  const FileCamera c2 = MakeFileCamera("C2", {-2, -2, 2}, {0, 0, 1}, 150, Dist5());
  WriteOpenCv("calib.yml", {c1, c2}, false);
  const std::string spec =
      WriteSpec({{"calibration", {{"format", "opencv"}, {"file", "calib.yml"}}},
                 {"world", {{"units", "m"}}},
                 {"cameras",
                  {{{"name", "C1"}, {"video", "c1.avi"}, {"background", "empty_c1.avi"}},
                   {{"name", "C2"}, {"video", "c2.avi"}}}},
                 {"background", {{"samples", 25}}}});
  ImportOptions quiet;
  quiet.quiet = true;
  const ImportResult result = ImportSequence(ReadImportSpecFile(spec), Path("seq"), quiet);
  const SequenceReader seq(Path("seq"));
  EXPECT_EQ(result.frame_count, 8);
  EXPECT_EQ(seq.header().frame_count, 8);
  EXPECT_DOUBLE_EQ(seq.header().fps, 25.0);  // from the videos
  EXPECT_EQ(seq.header().name, "spec");
  for (int f = 0; f < 8; ++f) {
    EXPECT_LT(MeanAbsDiff(seq.Image(f, 0), v1[f]), 4.0) << f;  // JPEG, roughly equal
    EXPECT_LT(MeanAbsDiff(seq.Image(f, 1), v2[f]), 4.0) << f;
  }
  // Backgrounds: the empty scene for C1; for C2 the median over the recording without the blob.
  EXPECT_LT(MeanAbsDiff(seq.Background(0), Scene(0)), 4.0);
  const cv::Rect blob0(130, 40, 16, 40);  // where C2's blob is in frame 0
  EXPECT_GT(MeanAbsDiff(seq.Image(0, 1)(blob0), Scene(1)(blob0)), 60.0);
  EXPECT_LT(MeanAbsDiff(seq.Background(1)(blob0), Scene(1)(blob0)), 6.0);
  const Json& prov = seq.header().extra["import"];
  EXPECT_EQ(prov["background"]["C1"]["source"], Path("empty_c1.avi"));
  EXPECT_EQ(prov["background"]["C1"]["median_of"], 5);
  EXPECT_EQ(prov["background"]["C2"]["source"], "recording");
  EXPECT_EQ(prov["cameras"]["C1"]["frames_decoded"], 8);
  EXPECT_EQ(prov["cameras"]["C1"]["frames_claimed"], 8);
  EXPECT_EQ(prov["fps"]["recording"], 25.0);
  EXPECT_TRUE(fs::exists(Path("seq/check/C2.png")));

  // The folder is ours now: refused without --force, replaced with it; a foreign one never.
  std::string e = ErrorOf([&] { ImportSequence(ReadImportSpecFile(spec), Path("seq"), quiet); });
  EXPECT_NE(e.find("--force"), std::string::npos) << e;
  ImportOptions force = quiet;
  force.force = true;
  EXPECT_NO_THROW(ImportSequence(ReadImportSpecFile(spec), Path("seq"), force));
  fs::create_directories(Path("mine"));
  WriteFileAtomic(Path("mine/notes.txt"), "keep");
  e = ErrorOf([&] { ImportSequence(ReadImportSpecFile(spec), Path("mine"), force); });
  EXPECT_NE(e.find("never replaced"), std::string::npos) << e;
  EXPECT_EQ(ReadFile(Path("mine/notes.txt")), "keep");
}

// A video whose header claims more frames than decode (its tail cut off): imported without
// error, with the frames that decode.
TEST_F(ImportTest, VideoDecodingFewerFramesThanItsHeaderClaims) {
  std::vector<cv::Mat> frames;
  cv::RNG rng(3);
  for (int f = 0; f < 30; ++f) {
    cv::Mat m(kHeight, kWidth, CV_8UC3);
    rng.fill(m, cv::RNG::UNIFORM, 0, 255);  // noise: big JPEG frames, so a cut takes several
    frames.push_back(m);
  }
  const std::string full = WriteVideo("full.avi", frames);
  const std::string cut = Path("cut.avi");
  {
    const std::string bytes = ReadFile(full);
    std::ofstream out(cut, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 6 / 10));
  }
  int claimed = 0, decodable = 0;
  {
    cv::VideoCapture capture(cut);
    ASSERT_TRUE(capture.isOpened());
    claimed = static_cast<int>(capture.get(cv::CAP_PROP_FRAME_COUNT));
    for (cv::Mat m; capture.read(m) && !m.empty();) ++decodable;
  }
  if (!(claimed > decodable && decodable > 0)) {
    GTEST_SKIP() << "this OpenCV build reports " << claimed << " frames for the cut video and "
                 << decodable << " decode: cannot show a header that claims too many";
  }
  WriteImages("c2", std::vector<cv::Mat>(40, Scene(1)));
  const FileCamera c1 = MakeFileCamera("C1", {3, -1, 1.6}, {0, 0, 1}, 150, Dist5());
  const FileCamera c2 = MakeFileCamera("C2", {-2, -2, 2}, {0, 0, 1}, 150, Dist5());
  WriteOpenCv("calib.yml", {c1, c2}, false);
  const std::string spec = WriteSpec(
      {{"fps", 30},
       {"calibration", {{"format", "opencv"}, {"file", "calib.yml"}}},
       {"world", {{"units", "m"}}},
       {"cameras", {{{"name", "C1"}, {"video", "cut.avi"}}, {{"name", "C2"}, {"images", "c2"}}}}});
  ImportOptions quiet;
  quiet.quiet = true;
  ImportResult result;
  ASSERT_NO_THROW(result = ImportSequence(ReadImportSpecFile(spec), Path("seq"), quiet));
  const SequenceReader seq(Path("seq"));
  EXPECT_EQ(seq.header().frame_count, decodable);  // the fewest of any camera: C1's decodable
  EXPECT_EQ(result.frame_count, decodable);
  const Json& prov = seq.header().extra["import"]["cameras"];
  EXPECT_EQ(prov["C1"]["frames_claimed"], claimed);
  EXPECT_EQ(prov["C1"]["frames_decoded"], decodable);
  EXPECT_EQ(prov["C2"]["frames_decoded"], 40);
  EXPECT_FALSE(fs::exists(SequenceWriter::ImagePath(Path("seq"), "C2", decodable, "png")));
  std::cout << "cut video: header claims " << claimed << " frames, " << decodable
            << " decode; imported " << seq.header().frame_count << "\n";
}

// Image folders (numbered without zero padding: frame10 after frame9) with first and step > 1.
TEST_F(ImportTest, ImageFoldersWithStep) {
  std::vector<cv::Mat> f1, f2;
  for (int f = 0; f < 12; ++f) {
    f1.push_back(cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(10 * f, 0, 0)));
    f2.push_back(cv::Mat(kHeight, kWidth, CV_8UC3, cv::Scalar(0, 10 * f, 0)));
  }
  WriteImages("c1", f1);
  WriteImages("c2", f2);
  cv::imwrite(Path("empty2.png"), Scene(1));
  const FileCamera c1 = MakeFileCamera("C1", {3, -1, 1.6}, {0, 0, 1}, 150, Dist5());
  const FileCamera c2 = MakeFileCamera("C2", {-2, -2, 2}, {0, 0, 1}, 150, Dist5());
  WriteOpenCv("calib.yml", {c1, c2}, false);
  const std::string spec =
      WriteSpec({{"name", "trial1"},
                 {"fps", 60},
                 {"calibration", {{"format", "opencv"}, {"file", "calib.yml"}}},
                 {"world", {{"units", "m"}}},
                 {"cameras",
                  {{{"name", "C1"}, {"images", "c1"}},
                   {{"name", "C2"}, {"images", "c2"}, {"background", "empty2.png"}}}},
                 {"frames", {{"first", 1}, {"step", 3}}}});
  ImportOptions quiet;
  quiet.quiet = true;
  ImportSequence(ReadImportSpecFile(spec), Path("seq"), quiet);
  const SequenceReader seq(Path("seq"));
  ASSERT_EQ(seq.header().frame_count, 4);  // source frames 1, 4, 7, 10
  EXPECT_DOUBLE_EQ(seq.header().fps, 20.0);
  EXPECT_EQ(seq.header().name, "trial1");
  for (int f = 0; f < 4; ++f) {
    const int source = 1 + 3 * f;
    EXPECT_EQ(MeanAbsDiff(seq.Image(f, 0), f1[source]), 0.0) << f;  // PNG: exact
    EXPECT_EQ(MeanAbsDiff(seq.Image(f, 1), f2[source]), 0.0) << f;
  }
  EXPECT_EQ(MeanAbsDiff(seq.Background(1), Scene(1)), 0.0);
  // C1's background: the median of the 4 imported frames (the upper one: source frame 7).
  EXPECT_EQ(MeanAbsDiff(seq.Background(0), f1[7]), 0.0);
  EXPECT_EQ(seq.header().extra["import"]["frames"]["step"], 3);
  EXPECT_EQ(seq.header().extra["import"]["cameras"]["C1"]["frames_claimed"], 12);

  // --count takes a prefix of that.
  ImportSpec two = ReadImportSpecFile(spec);
  two.count = 2;
  ImportSequence(two, Path("seq2"), quiet);
  EXPECT_EQ(SequenceReader(Path("seq2")).header().frame_count, 2);
}

// The fuzz target's seeds (tests/fuzz/corpus/fuzz_calibration_yaml) are the layouts and
// spellings import.h documents: the valid ones read, the broken ones fail naming their file.
TEST(ImportCalibrationSeeds, ReadAsDocumented) {
  const std::string seeds =
      std::string(MOCAP_SOURCE_DIR) + "/tests/fuzz/corpus/fuzz_calibration_yaml/";
  const auto named = ReadOpenCvCalibration(seeds + "named_rvec.yml");
  ASSERT_EQ(named.size(), 2u);
  EXPECT_EQ(named[0].name, "C1");
  EXPECT_EQ(named[0].width, 160);
  EXPECT_EQ(named[1].name, "C2");
  EXPECT_EQ(named[1].height, 120);    // image_size
  EXPECT_EQ(named[1].R(1, 2), -1.0);  // a nested list read row by row
  EXPECT_EQ(named[1].kc(3), 0.002);
  const auto list = ReadOpenCvCalibration(seeds + "cameras_list.yml");
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[1].name, "2");  // a number as a name
  EXPECT_DOUBLE_EQ(list[0].alpha_c, 0.5 / 1000.0);
  EXPECT_EQ(list[1].T.z(), 3000.0);
  const auto xml = ReadOpenCvCalibration(seeds + "calib.xml");
  ASSERT_EQ(xml.size(), 1u);
  EXPECT_EQ(xml[0].R(2, 2), -1.0);
  const auto single = ReadOpenCvCalibration(seeds + "single_top_level.yml");
  ASSERT_EQ(single.size(), 1u);
  EXPECT_EQ(single[0].name, "single_top_level");
  const auto easy =
      ReadEasyMocapCalibration(seeds + "easymocap_pair.yml", seeds + "easymocap_pair.yml");
  ASSERT_EQ(easy.size(), 2u);
  EXPECT_NEAR(easy[1].R(0, 2), 1.0, 1e-7);  // R_2: a quarter turn about y
  for (const char* bad : {"missing_tvec.yml", "rational_k4.yml", "huge_matrix.yml", "truncated.yml",
                          "truncated.xml"}) {
    const std::string e = ErrorOf([&] { ReadOpenCvCalibration(seeds + bad); });
    EXPECT_EQ(e.find(seeds + bad + ": "), 0u) << e;
  }
}

TEST(ImportMedian, EvenlySpacedAndMedian) {
  EXPECT_EQ(EvenlySpaced(5, 25), (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(EvenlySpaced(100, 3), (std::vector<int>{0, 50, 99}));
  EXPECT_EQ(EvenlySpaced(100, 1), (std::vector<int>{0}));
  const cv::Mat a(2, 2, CV_8UC3, cv::Scalar(1, 2, 3)), b(2, 2, CV_8UC3, cv::Scalar(9, 0, 5)),
      c(2, 2, CV_8UC3, cv::Scalar(4, 4, 4));
  const cv::Mat m = MedianImage({a, b, c});
  EXPECT_EQ(m.at<cv::Vec3b>(1, 1), cv::Vec3b(4, 2, 4));
  EXPECT_THROW(MedianImage({}), std::invalid_argument);
}

}  // namespace
}  // namespace mocap
