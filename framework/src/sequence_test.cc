#include "mocap/sequence.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <random>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "mocap/io.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

constexpr int kWidth = 32;
constexpr int kHeight = 24;
constexpr int kFrames = 3;
constexpr int kStateSize = 7;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof(double)) == 0; }

cv::Mat RandomImage(std::mt19937* rng) {
  cv::Mat image(kHeight, kWidth, CV_8UC3);
  std::uniform_int_distribution<int> byte(0, 255);
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      image.at<cv::Vec3b>(y, x) = cv::Vec3b(byte(*rng), byte(*rng), byte(*rng));
    }
  }
  return image;
}

bool SameImage(const cv::Mat& a, const cv::Mat& b) {
  if (a.type() != b.type() || a.size() != b.size()) return false;
  cv::Mat diff;
  cv::absdiff(a, b, diff);
  return cv::countNonZero(diff.reshape(1)) == 0;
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

// Writes a small random sequence into a fresh folder per test and keeps what it wrote.
class SequenceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = (fs::path(::testing::TempDir()) /
            ("mocap_sequence_test_" + std::to_string(::getpid()) + "_" + info->name()))
               .string();
    fs::remove_all(dir_);

    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    header_.name = "unit_test_sequence";
    header_.fps = 1.0 / 0.0167;  // a double with a long expansion
    header_.frame_count = kFrames;
    header_.camera_names = {"C1", "C2"};
    header_.width = kWidth;
    header_.height = kHeight;
    header_.model = {{"type", "cylinder"}, {"options", {{"scale", 1.05}}}};
    header_.image_format = "png";
    header_.extra = {{"seed", 42}, {"note", "written by sequence_test"}};

    cameras_.push_back(MakeLookAtCamera("C1", {0, -4000, 1500}, {0, 0, 1000}, {0, 0, 1}, kWidth,
                                        kHeight, 40.0 / 3.0));
    cameras_.push_back(
        MakeLookAtCamera("C2", {3000, -3000, 1200}, {0, 0, 900}, {0, 0, 1}, kWidth, kHeight, 35.1));
    cameras_[1].kc << -0.21, 0.013, 1e-4, -2e-4, 1.0 / 7.0;
    cameras_[1].alpha_c = 1e-3;

    for (int f = 0; f < kFrames; ++f) {
      for (int c = 0; c < 2; ++c) images_[f][c] = RandomImage(&rng);
      Endpoints e;
      for (int i = 0; i < e.size(); ++i) e.data()[i] = 1000 * u(rng);
      endpoints_.push_back(e);
      State s(kStateSize);
      for (int i = 0; i < kStateSize; ++i) s(i) = u(rng) * std::pow(10.0, 3 * u(rng));
      states_.push_back(s);
    }
    // Values that a sloppy text format would not bring back.
    endpoints_[0](0, 0) = std::numeric_limits<double>::quiet_NaN();  // a missing endpoint
    endpoints_[1](2, 19) = -0.0;
    states_[2](0) = std::numeric_limits<double>::denorm_min();
    states_[2](1) = std::nextafter(kMaxStateMagnitude, 0.0);  // the largest a reader accepts
    states_[2](2) = 0.1;
    for (int c = 0; c < 2; ++c) backgrounds_[c] = RandomImage(&rng);
  }
  void TearDown() override { fs::remove_all(dir_); }

  void WriteAll() {
    SequenceWriter writer(dir_, header_, cameras_);
    for (int c = 0; c < 2; ++c) writer.WriteBackground(c, backgrounds_[c]);
    for (int f = 0; f < kFrames; ++f) {
      for (int c = 0; c < 2; ++c) writer.WriteImage(f, c, images_[f][c]);
    }
    writer.SetGroundTruth(endpoints_, states_);
    writer.Finish();
  }

  std::string Path(const std::string& relative) const {
    return (fs::path(dir_) / relative).string();
  }

  std::string dir_;
  SequenceHeader header_;
  std::vector<Camera> cameras_;
  cv::Mat images_[kFrames][2];
  cv::Mat backgrounds_[2];
  std::vector<Endpoints> endpoints_;
  std::vector<State> states_;
};

void ExpectSameCamera(const Camera& a, const Camera& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  for (int i = 0; i < 2; ++i) EXPECT_TRUE(SameBits(a.fc(i), b.fc(i)));
  for (int i = 0; i < 2; ++i) EXPECT_TRUE(SameBits(a.cc(i), b.cc(i)));
  EXPECT_TRUE(SameBits(a.alpha_c, b.alpha_c));
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(SameBits(a.kc(i), b.kc(i)));
  for (int i = 0; i < 9; ++i) EXPECT_TRUE(SameBits(a.R.data()[i], b.R.data()[i]));
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(SameBits(a.T(i), b.T(i)));
}

TEST_F(SequenceTest, WriteThenReadIsIdentical) {
  WriteAll();
  const SequenceReader reader(dir_);
  EXPECT_EQ(reader.dir(), dir_);

  const SequenceHeader& h = reader.header();
  EXPECT_EQ(h.name, header_.name);
  EXPECT_TRUE(SameBits(h.fps, header_.fps));
  EXPECT_EQ(h.frame_count, kFrames);
  EXPECT_EQ(h.camera_names, header_.camera_names);
  EXPECT_EQ(h.width, kWidth);
  EXPECT_EQ(h.height, kHeight);
  EXPECT_EQ(h.model, header_.model);
  EXPECT_EQ(h.image_format, "png");
  EXPECT_EQ(h.extra, header_.extra);

  ASSERT_EQ(reader.cameras().size(), 2u);
  for (int c = 0; c < 2; ++c) ExpectSameCamera(reader.cameras()[c], cameras_[c]);

  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 2; ++c) {
      const cv::Mat image = reader.Image(f, c);
      EXPECT_EQ(image.type(), CV_8UC3);
      EXPECT_TRUE(SameImage(image, images_[f][c])) << "frame " << f << " camera " << c;
    }
  }
  for (int c = 0; c < 2; ++c) EXPECT_TRUE(SameImage(reader.Background(c), backgrounds_[c]));

  ASSERT_TRUE(reader.has_ground_truth());
  ASSERT_EQ(reader.endpoints().size(), static_cast<size_t>(kFrames));
  ASSERT_EQ(reader.states().size(), static_cast<size_t>(kFrames));
  for (int f = 0; f < kFrames; ++f) {
    for (int i = 0; i < endpoints_[f].size(); ++i) {
      EXPECT_TRUE(SameBits(reader.endpoints()[f].data()[i], endpoints_[f].data()[i]))
          << "frame " << f << " value " << i;
    }
    ASSERT_EQ(reader.states()[f].size(), kStateSize);
    for (int i = 0; i < kStateSize; ++i) {
      EXPECT_TRUE(SameBits(reader.states()[f](i), states_[f](i))) << "frame " << f << " " << i;
    }
  }

  // The header keys are exactly the documented ones.
  const nlohmann::json j = nlohmann::json::parse(ReadFile(Path("sequence.json")));
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  std::sort(keys.begin(), keys.end());
  EXPECT_EQ(keys, (std::vector<std::string>{"cameras", "extra", "fps", "frame_count", "height",
                                            "image_format", "model", "name", "width"}));

  // The documented layout, and no temporary files left behind anywhere.
  EXPECT_TRUE(fs::is_regular_file(Path("calibration/C1.cal")));
  EXPECT_TRUE(fs::is_regular_file(Path("calibration/C2.cal")));
  EXPECT_TRUE(fs::is_regular_file(Path("background/C2.png")));
  EXPECT_TRUE(fs::is_regular_file(Path("images/C2/00002.png")));
  EXPECT_TRUE(fs::is_regular_file(Path("ground_truth/endpoints.csv")));
  EXPECT_TRUE(fs::is_regular_file(Path("ground_truth/states.csv")));
  for (const auto& entry : fs::recursive_directory_iterator(dir_)) {
    EXPECT_EQ(entry.path().filename().string().find(".tmp"), std::string::npos) << entry.path();
  }
}

TEST_F(SequenceTest, ImagePathLayout) {
  EXPECT_EQ(SequenceWriter::ImagePath("SEQ", "C2", 7, "png"), "SEQ/images/C2/00007.png");
  EXPECT_EQ(SequenceWriter::ImagePath("SEQ/", "C1", 123456, "jpg"), "SEQ/images/C1/123456.jpg");
}

TEST_F(SequenceTest, GroundTruthIsOptional) {
  SequenceWriter writer(dir_, header_, cameras_);
  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 2; ++c) writer.WriteImage(f, c, images_[f][c]);
  }
  writer.Finish();
  const SequenceReader reader(dir_);
  EXPECT_FALSE(reader.has_ground_truth());
  EXPECT_TRUE(reader.endpoints().empty());
  EXPECT_TRUE(reader.states().empty());
  EXPECT_TRUE(SameImage(reader.Image(2, 1), images_[2][1]));
}

TEST_F(SequenceTest, ImagesCanBeWrittenFromSeveralThreads) {
  SequenceWriter writer(dir_, header_, cameras_);
  std::vector<std::thread> threads;
  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 2; ++c) {
      threads.emplace_back([&writer, this, f, c] { writer.WriteImage(f, c, images_[f][c]); });
    }
  }
  for (std::thread& t : threads) t.join();
  writer.Finish();
  const SequenceReader reader(dir_);
  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 2; ++c) EXPECT_TRUE(SameImage(reader.Image(f, c), images_[f][c]));
  }
}

TEST_F(SequenceTest, FinishRequiresEveryImage) {
  SequenceWriter writer(dir_, header_, cameras_);
  writer.WriteImage(0, 0, images_[0][0]);
  ExpectErrorContaining([&] { writer.Finish(); }, {"images/C1/00001.png", "frame 1"});
  EXPECT_FALSE(fs::exists(Path("sequence.json")));
}

TEST_F(SequenceTest, WriterRejectsBadInput) {
  SequenceWriter writer(dir_, header_, cameras_);
  EXPECT_THROW(writer.WriteImage(kFrames, 0, images_[0][0]), std::runtime_error);
  EXPECT_THROW(writer.WriteImage(0, 2, images_[0][0]), std::runtime_error);
  EXPECT_THROW(writer.WriteImage(0, 0, cv::Mat(kHeight + 1, kWidth, CV_8UC3)), std::runtime_error);
  EXPECT_THROW(writer.WriteImage(0, 0, cv::Mat(kHeight, kWidth, CV_8UC1)), std::runtime_error);
  EXPECT_THROW(writer.SetGroundTruth(std::vector<Endpoints>(kFrames - 1), {}), std::runtime_error);
  std::vector<State> ragged(kFrames, State::Zero(3));
  ragged[1] = State::Zero(4);
  EXPECT_THROW(writer.SetGroundTruth({}, ragged), std::runtime_error);

  std::vector<Camera> wrong_size = cameras_;
  wrong_size[0].width = kWidth + 1;
  EXPECT_THROW(SequenceWriter(dir_, header_, wrong_size), std::runtime_error);
}

TEST_F(SequenceTest, MissingHeaderIsAClearError) {
  WriteAll();
  fs::remove(Path("sequence.json"));
  ExpectErrorContaining([&] { SequenceReader reader(dir_); }, {Path("sequence.json"), "missing"});
}

TEST_F(SequenceTest, MissingHeaderKeyIsNamed) {
  WriteAll();
  nlohmann::json j = nlohmann::json::parse(ReadFile(Path("sequence.json")));
  j.erase("fps");
  WriteFileAtomic(Path("sequence.json"), j.dump());
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {Path("sequence.json") + ": missing key 'fps'"});

  j = nlohmann::json::parse(ReadFile(Path("sequence.json")));
  j["fps"] = "sixty";
  WriteFileAtomic(Path("sequence.json"), j.dump());
  ExpectErrorContaining([&] { SequenceReader reader(dir_); }, {Path("sequence.json"), "fps"});

  WriteFileAtomic(Path("sequence.json"), "{\"name\": ");
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {Path("sequence.json"), "invalid JSON"});
}

TEST_F(SequenceTest, MissingCalibrationNamesTheFile) {
  WriteAll();
  fs::remove(Path("calibration/C2.cal"));
  ExpectErrorContaining([&] { SequenceReader reader(dir_); }, {"calibration/C2.cal"});
}

TEST_F(SequenceTest, MissingImageNamesFileAndFrame) {
  WriteAll();
  fs::remove(Path("images/C1/00001.png"));
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {Path("images/C1/00001.png"), "frame 1", "camera C1"});
}

TEST_F(SequenceTest, TruncatedImageNamesFileAndFrame) {
  WriteAll();
  const std::string path = Path("images/C2/00002.png");
  WriteFileAtomic(path, ReadFile(path).substr(0, 30));
  const SequenceReader reader(dir_);  // images are only decoded on demand
  EXPECT_TRUE(SameImage(reader.Image(1, 1), images_[1][1]));
  ExpectErrorContaining([&] { reader.Image(2, 1); },
                        {path, "cannot read image", "frame 2", "camera C2"});
}

TEST_F(SequenceTest, ImageOfWrongSizeIsRejected) {
  WriteAll();
  const std::string path = Path("images/C1/00000.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(kHeight, kWidth + 2, CV_8UC3, cv::Scalar(1, 2, 3))));
  const SequenceReader reader(dir_);
  ExpectErrorContaining([&] { reader.Image(0, 0); }, {path, "34x24", "frame 0"});
}

// masks/<camera>.png is optional: absent, Mask is empty; present, it is 0/255 (>= 128 is
// ignored); of the wrong size, an error naming the file and the camera.
TEST_F(SequenceTest, MasksAreOptionalBinaryAndOfTheImageSize) {
  WriteAll();
  {
    const SequenceReader reader(dir_);
    EXPECT_TRUE(reader.Mask(0).empty());
    ASSERT_EQ(reader.Masks().size(), 2u);
    EXPECT_TRUE(reader.Masks()[1].empty());
  }
  fs::create_directories(Path("masks"));
  cv::Mat grey(kHeight, kWidth, CV_8U, cv::Scalar(0));
  grey(cv::Rect(0, 0, 5, 4)).setTo(255);
  grey(cv::Rect(10, 10, 3, 3)).setTo(200);  // anti-aliased edges of a painted mask
  grey(cv::Rect(20, 10, 3, 3)).setTo(100);
  ASSERT_TRUE(cv::imwrite(Path("masks/C2.png"), grey));
  {
    const SequenceReader reader(dir_);
    EXPECT_TRUE(reader.Mask(0).empty());
    const cv::Mat m = reader.Mask(1);
    ASSERT_EQ(m.type(), CV_8UC1);
    ASSERT_EQ(m.size(), cv::Size(kWidth, kHeight));
    EXPECT_EQ(cv::countNonZero(m), 5 * 4 + 3 * 3);
    EXPECT_EQ(cv::countNonZero(m == 255), 5 * 4 + 3 * 3);
  }
  const std::string path = Path("masks/C1.png");
  ASSERT_TRUE(cv::imwrite(path, cv::Mat(kHeight + 1, kWidth, CV_8U, cv::Scalar(255))));
  const SequenceReader reader(dir_);
  ExpectErrorContaining([&] { reader.Mask(0); }, {path, "mask", "camera C1"});
  ExpectErrorContaining([&] { reader.Masks(); }, {path});
}

TEST_F(SequenceTest, ImageIndexOutOfRangeThrows) {
  WriteAll();
  const SequenceReader reader(dir_);
  EXPECT_THROW(reader.Image(-1, 0), std::runtime_error);
  EXPECT_THROW(reader.Image(kFrames, 0), std::runtime_error);
  EXPECT_THROW(reader.Image(0, 2), std::runtime_error);
  EXPECT_THROW(reader.Background(-1), std::runtime_error);
}

TEST_F(SequenceTest, MalformedCsvRowNamesFileAndLine) {
  WriteAll();
  const std::string path = Path("ground_truth/endpoints.csv");
  const std::string original = ReadFile(path);

  // Drop the last 21 numbers of frame 1 (line 3).
  std::vector<std::string> lines;
  for (size_t start = 0; start < original.size();) {
    const size_t end = original.find('\n', start);
    lines.push_back(original.substr(start, end - start));
    start = end + 1;
  }
  ASSERT_EQ(lines.size(), static_cast<size_t>(kFrames + 1));
  std::string cut = lines[2];
  for (int i = 0; i < 21; ++i) cut = cut.substr(0, cut.find_last_of(','));
  std::string text;
  for (size_t i = 0; i < lines.size(); ++i) text += (i == 2 ? cut : lines[i]) + "\n";
  WriteFileAtomic(path, text);
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {path + ": line 3 (frame 1): expected 61 numbers, got 40"});

  // A non-number.
  text.clear();
  for (size_t i = 0; i < lines.size(); ++i) {
    text += (i == 3 ? lines[i] + "x" : lines[i]) + "\n";
  }
  WriteFileAtomic(path, text);
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {path, "line 4 (frame 2)", "not a number"});

  // A missing row.
  text.clear();
  for (size_t i = 0; i + 1 < lines.size(); ++i) text += lines[i] + "\n";
  WriteFileAtomic(path, text);
  ExpectErrorContaining([&] { SequenceReader reader(dir_); }, {path, "expected 3 frame rows"});

  // A ragged state row.
  WriteFileAtomic(path, original);
  const std::string states_path = Path("ground_truth/states.csv");
  std::string states = ReadFile(states_path);
  states.insert(states.size() - 1, ",1.5");  // one value too many on the last row
  WriteFileAtomic(states_path, states);
  ExpectErrorContaining([&] { SequenceReader reader(dir_); },
                        {states_path + ": line 4 (frame 2): expected 8 numbers, got 9"});
}

TEST_F(SequenceTest, RewritingAFolderReplacesTheOldSequence) {
  WriteAll();
  header_.name = "second";
  SequenceWriter writer(dir_, header_, cameras_);
  // Until Finish the folder must not look like a complete sequence.
  EXPECT_THROW(SequenceReader reader(dir_), std::runtime_error);
  for (int f = 0; f < kFrames; ++f) {
    for (int c = 0; c < 2; ++c) writer.WriteImage(f, c, images_[kFrames - 1 - f][c]);
  }
  writer.Finish();  // without ground truth: the old CSVs must go
  const SequenceReader reader(dir_);
  EXPECT_EQ(reader.header().name, "second");
  EXPECT_FALSE(reader.has_ground_truth());
  EXPECT_TRUE(reader.states().empty());
  EXPECT_TRUE(SameImage(reader.Image(0, 0), images_[kFrames - 1][0]));
}

}  // namespace
}  // namespace mocap
