// Feeds the bytes after the first as a ground-truth CSV to SequenceReader, on a fixed valid
// sequence (one camera, 3 frames of 8x6 images, written once by SequenceWriter): an even first
// byte makes them ground_truth/states.csv, an odd one ground_truth/endpoints.csv (the other file
// is absent). Checks the error contract of fuzz_util.h, and that an accepted file gives one
// entry per frame (states all of one length).
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <string>

#include "fuzz_util.h"
#include "mocap/sequence.h"

namespace {

constexpr int kFrames = 3;

std::string MakeSequence() {
  const std::string dir = mocap_fuzz::ScratchPath("sequence");
  mocap::SequenceHeader header;
  header.name = "fuzz";
  header.frame_count = kFrames;
  header.camera_names = {"C1"};
  header.width = 8;
  header.height = 6;
  header.model = {{"type", "cone_body"}};
  header.extra = nlohmann::json::object();
  mocap::Camera camera;
  camera.width = header.width;
  camera.height = header.height;
  // A calibration the reader accepts: principal point at the centre, the world origin 3 m in
  // front (endpoints near the origin are in view; others are refused as out of view).
  camera.fc = {8, 8};
  camera.cc = {4, 3};
  camera.T = {0, 0, 3000};
  mocap::SequenceWriter writer(dir, header, {camera});
  const cv::Mat image(header.height, header.width, CV_8UC3, cv::Scalar(40, 80, 120));
  writer.WriteBackground(0, image);
  for (int f = 0; f < kFrames; ++f) writer.WriteImage(f, 0, image);
  writer.Finish();  // no ground truth: the fuzzer's file is the only one
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, size_t size) {
  static const std::string dir = MakeSequence();
  static const std::string states = dir + "/ground_truth/states.csv";
  static const std::string endpoints = dir + "/ground_truth/endpoints.csv";
  if (size == 0) return 0;
  const bool to_states = data[0] % 2 == 0;
  std::filesystem::create_directories(dir + "/ground_truth");
  std::filesystem::remove(to_states ? endpoints : states);
  mocap_fuzz::WriteBytes(to_states ? states : endpoints, data + 1, size - 1);
  return mocap_fuzz::Guarded([&] {
    const mocap::SequenceReader reader(dir);
    const size_t expected = to_states ? reader.states().size() : reader.endpoints().size();
    if (expected != static_cast<size_t>(kFrames)) {
      mocap_fuzz::Defect("accepted ground truth", "not one entry per frame");
    }
    for (const mocap::State& s : reader.states()) {
      if (s.size() != reader.states()[0].size()) {
        mocap_fuzz::Defect("accepted states.csv", "frames of different lengths");
      }
    }
  });
}
