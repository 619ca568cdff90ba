#include "mocap/c3d.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "mocap/io.h"
#include "test_errors.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

std::string Scratch(const std::string& name) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/c3d";
  fs::create_directories(dir);
  return dir + "/" + name;
}

using testing::ErrorOf;

// Values that both formats hold exactly: multiples of 0.25 mm within int16 x 0.25.
C3dData Sample() {
  C3dData d;
  d.labels = {"S2:PELO", "S2:PELA", "LFIN", "RTOE"};
  d.rate_hz = 120;
  d.first_frame = 7;
  for (int f = 0; f < 5; ++f) {
    Eigen::Matrix3Xd m(3, 4);
    for (int p = 0; p < 4; ++p) {
      for (int k = 0; k < 3; ++k) m(k, p) = 0.25 * ((f * 37 + p * 11 + k * 5) % 400 - 200) * 13;
    }
    d.frames.push_back(m);
  }
  d.frames[2].col(1).setConstant(std::numeric_limits<double>::quiet_NaN());  // not seen
  return d;
}

void ExpectSamePoints(const C3dData& a, const C3dData& b) {
  ASSERT_EQ(a.frames.size(), b.frames.size());
  for (size_t f = 0; f < a.frames.size(); ++f) {
    for (int p = 0; p < a.frames[f].cols(); ++p) {
      for (int k = 0; k < 3; ++k) {
        const double x = a.frames[f](k, p), y = b.frames[f](k, p);
        if (std::isnan(x)) {
          EXPECT_TRUE(std::isnan(y)) << "frame " << f << " point " << p;
        } else {
          EXPECT_EQ(x, y) << "frame " << f << " point " << p << " axis " << k;
        }
      }
    }
  }
}

TEST(C3d, IntegerAndFloatPointsReadBackExactlyInEveryByteOrder) {
  const C3dData d = Sample();
  for (C3dProcessor proc : {C3dProcessor::kIntel, C3dProcessor::kDec, C3dProcessor::kMips}) {
    for (bool is_float : {false, true}) {
      C3dWriteOptions o;
      o.float_points = is_float;
      o.scale = 0.25;
      o.processor = proc;
      const std::string path = Scratch("round_trip.c3d");
      WriteC3d(path, d, o);
      const C3dData r = ReadC3d(path);
      SCOPED_TRACE(std::to_string(static_cast<int>(proc)) + (is_float ? " float" : " int"));
      EXPECT_EQ(r.processor, proc);
      EXPECT_EQ(r.labels, d.labels);
      EXPECT_EQ(r.rate_hz, 120);
      EXPECT_EQ(r.first_frame, 7);
      EXPECT_EQ(r.scale, is_float ? -0.25 : 0.25);
      EXPECT_EQ(r.LabelIndex("LFIN"), 2);
      EXPECT_EQ(r.parameters.at("POINT:USED").values.at(0), 4);
      ExpectSamePoints(d, r);
    }
  }
}

TEST(C3d, IntegerPointsAreQuantizedByTheScale) {
  C3dData d = Sample();
  d.frames[0](0, 0) = 10.1;  // 10.1 / 0.25 = 40.4 -> 40 -> 10.0
  C3dWriteOptions o;
  o.float_points = false;
  o.scale = 0.25;
  WriteC3d(Scratch("quantized.c3d"), d, o);
  EXPECT_EQ(ReadC3d(Scratch("quantized.c3d")).frames[0](0, 0), 10.0);
  d.frames[0](0, 0) = 1e5;  // past int16 at 0.25 mm
  EXPECT_NE(ErrorOf([&] { WriteC3d(Scratch("too_big.c3d"), d, o); }).find("does not fit int16"),
            std::string::npos);
}

TEST(C3d, ErrorsNameTheFileAndTheProblem) {
  const C3dData d = Sample();
  const std::string path = Scratch("good.c3d");
  WriteC3d(path, d, C3dWriteOptions());
  const std::string bytes = ReadFile(path);
  auto error_of = [](const std::string& b) { return ErrorOf([&] { ParseC3d(b, "x.c3d"); }); };
  EXPECT_EQ(error_of(bytes), "");
  EXPECT_NE(error_of(bytes.substr(0, 100)).find("x.c3d: truncated"), std::string::npos);
  EXPECT_NE(error_of(bytes.substr(0, bytes.size() - 512)).find("x.c3d: truncated"),
            std::string::npos);
  std::string bad = bytes;
  bad[1] = 0;
  EXPECT_NE(error_of(bad).find("not a C3D file"), std::string::npos);
  bad = bytes;
  bad[512 + 3] = 99;  // processor type
  EXPECT_NE(error_of(bad).find("processor type 99"), std::string::npos);
  // A parameter section of 200 blocks in a file of a few.
  bad = bytes;
  bad[512 + 2] = static_cast<char>(200);
  EXPECT_NE(error_of(bad).find("x.c3d: truncated: the parameter section (200 blocks"),
            std::string::npos)
      << error_of(bad);
  // A parameter whose data runs past the section: LABELS' first dimension made 255 x 255.
  bad = bytes;
  const size_t labels = bad.find("LABELS");
  ASSERT_NE(labels, std::string::npos);
  bad[labels + 6 + 2 + 2] = static_cast<char>(255);  // after name, offset, type, dims: dim 1
  bad[labels + 6 + 2 + 3] = static_cast<char>(255);
  EXPECT_NE(error_of(bad).find("bad parameter block: parameter LABELS's data"), std::string::npos)
      << error_of(bad);
  // More points in the header than POINT:USED.
  bad = bytes;
  bad[2] = 9;
  EXPECT_NE(error_of(bad).find("POINT:USED is 4, the header says 9 points"), std::string::npos);
  EXPECT_NE(ErrorOf([] { ReadC3d("/nonexistent/a.c3d"); }).find("/nonexistent/a.c3d"),
            std::string::npos);
}

TEST(C3d, NeverCrashesOnCorruptedBytes) {
  const std::string path = Scratch("fuzzed.c3d");
  WriteC3d(path, Sample(), C3dWriteOptions());
  const std::string bytes = ReadFile(path);
  // Every single byte of header and parameter section set to a few hostile values: each parse
  // either succeeds or throws one of our errors.
  for (size_t i = 0; i < 1024 && i < bytes.size(); ++i) {
    for (unsigned char v : {0x00, 0x7f, 0x80, 0xff}) {
      std::string b = bytes;
      b[i] = static_cast<char>(v);
      try {
        const C3dData r = ParseC3d(b, "x.c3d");
        EXPECT_EQ(static_cast<int>(r.labels.size()), r.PointCount());
      } catch (const std::runtime_error& e) {
        EXPECT_EQ(std::string(e.what()).rfind("x.c3d: ", 0), 0u) << e.what();
      }
    }
  }
}

}  // namespace
}  // namespace mocap
