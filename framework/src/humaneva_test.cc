#include "mocap/humaneva.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>

#include "mocap/io.h"
#include "mocap/metric.h"
#include "test_errors.h"

namespace mocap::humaneva {
namespace {

namespace fs = std::filesystem;

const double kNan = std::numeric_limits<double>::quiet_NaN();

std::string FreshDir(const std::string& name) {
  const std::string dir = std::string(MOCAP_BINARY_DIR) + "/test_output/humaneva_" + name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

using testing::ErrorOf;

// ---- .ofs and sync ------------------------------------------------------------------------------

TEST(HumanEvaSync, OfsFilesParseAndRefuseWhatIsNotThreeNumbers) {
  const std::string dir = FreshDir("ofs");
  WriteFileAtomic(dir + "/a.ofs", "  12\n 25.5\n2.0025 \n");
  const StreamOffset o = ReadOfsFile(dir + "/a.ofs");
  EXPECT_EQ(o.im_st, 12);
  EXPECT_EQ(o.mc_st, 25.5);
  EXPECT_EQ(o.mc_sc, 2.0025);
  WriteOfsFile(dir + "/b.ofs", o);
  const StreamOffset b = ReadOfsFile(dir + "/b.ofs");
  EXPECT_EQ(b.mc_sc, o.mc_sc);
  WriteFileAtomic(dir + "/c.ofs", "12 25\n");
  EXPECT_NE(ErrorOf([&] {
              ReadOfsFile(dir + "/c.ofs");
            }).find("c.ofs: expected 3 numbers (IM_ST MC_ST MC_SC), got 2"),
            std::string::npos);
  WriteFileAtomic(dir + "/d.ofs", "12 25 two\n");
  EXPECT_NE(ErrorOf([&] { ReadOfsFile(dir + "/d.ofs"); }).find("d.ofs: number 3"),
            std::string::npos);
  WriteFileAtomic(dir + "/e.ofs", "12 25 0\n");
  EXPECT_NE(ErrorOf([&] { ReadOfsFile(dir + "/e.ofs"); }).find("MC_SC must be > 0"),
            std::string::npos);
}

TEST(HumanEvaSync, CommonTimeBaseWithAFractionalScale) {
  // By hand (sync_stream.m): C1 is the reference, T = 10, off1 = 3. C2: off = 5 + (10 - 12) / 2.5
  // = 4.2. C3 has no .ofs. C4: off = 1 + (10 - 4) / 1.6 = 4.75. S = (2 + 2.5 + 1.6) / 3 = 61/30.
  // min off = 3: T = 10 - (61/30) * 2 = 5.9333..., offsets 1, 2.2, 2.75 -> 1, 2, 3.
  const Sync s = SyncStreams(
      {StreamOffset{3, 10, 2}, StreamOffset{5, 12, 2.5}, std::nullopt, StreamOffset{1, 4, 1.6}});
  EXPECT_NEAR(s.mocap_scale, 61.0 / 30, 1e-12);
  EXPECT_NEAR(s.mocap_start, 10 - 2 * 61.0 / 30, 1e-12);
  EXPECT_EQ(s.offsets, (std::vector<int>{1, 2, 1000000, 3}));
  EXPECT_EQ(s.enabled, (std::vector<bool>{true, true, false, true}));
  // Dataset frame 3 is mocap row T + 2 S = 10 exactly, frame 4 a fractional row.
  EXPECT_NEAR(s.MocapRow(3), 10.0, 1e-12);
  EXPECT_NEAR(s.MocapRow(4), 10 + 61.0 / 30, 1e-12);
}

TEST(HumanEvaSync, AStartBeforeTheFirstMocapRowMovesTheImages) {
  // T = 3, off = 20 and 3; min 3: T = 3 - 2 * 2 = -1 < 1, so off -= (-1 - 1) / 2: 18 + 1, 1 + 1.
  const Sync s = SyncStreams({StreamOffset{20, 3, 2}, StreamOffset{3, 3, 2}});
  EXPECT_EQ(s.mocap_start, 1);
  EXPECT_EQ(s.offsets, (std::vector<int>{19, 2}));
  // Rounding is half away from zero: 1.5 -> 2 (C2: 1 + (10 - 9) / 2 = 1.5, min off 1).
  const Sync h = SyncStreams({StreamOffset{1, 10, 2}, StreamOffset{1, 9, 2}});
  EXPECT_EQ(h.offsets, (std::vector<int>{1, 2}));
  const Sync none = SyncStreams({std::nullopt, std::nullopt});
  EXPECT_EQ(none.mocap_start, 1);
  EXPECT_EQ(none.mocap_scale, 1);
}

// ---- markers
// --------------------------------------------------------------------------------------

// A hand-made marker set (2 identical rows): segments with chosen axes, every validity marker.
struct HandMarkers {
  Mocap m;
  void Add(const std::string& label, const Eigen::Vector3d& p) {
    m.labels.push_back(label);
    for (Eigen::Matrix3Xd& r : m.rows) {
      r.conservativeResize(3, r.cols() + 1);
      r.col(r.cols() - 1) = p;
    }
  }
  // Origin, then the Z, X and Y axis points.
  void Segment(const std::string& name, const Eigen::Vector3d& at, const Eigen::Vector3d& ex,
               const Eigen::Vector3d& ey, const Eigen::Vector3d& ez) {
    Add(name + "O", at);
    Add(name + "Z", at + 50 * ez);
    Add(name + "X", at + 50 * ex);
    Add(name + "Y", at + 50 * ey);
  }
  int Col(const std::string& l) const { return m.Find(l); }
};

HandMarkers MakeHandMarkers() {
  HandMarkers h;
  h.m.rows.assign(2, Eigen::Matrix3Xd(3, 0));
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  h.Segment("PEL", {0, 0, 1000}, x, y, z);
  h.Add("TRXO", {0, 0, 1500});
  h.Segment("HED", {0, 0, 1600}, x, y, z);
  h.Add("LFEP", {100, 0, 900});
  h.Segment("LFE", {100, 0, 500}, x, y, z);
  // The left tibia's axes turned so that its z is +x: its distal end follows the axes, not LTIO.
  h.Segment("LTI", {100, 0, 100}, -z, y, x);
  h.Add("RFEP", {-100, 0, 900});
  h.Segment("RFE", {-100, 0, 500}, x, y, z);
  h.Segment("RTI", {-100, 0, 100}, x, y, z);
  h.Add("LCLO", {200, 0, 1450});
  h.Segment("LHU", {500, 0, 1450}, z, y, -x);
  h.Segment("LRA", {750, 0, 1450}, z, y, -x);
  h.Add("RCLO", {-200, 0, 1450});
  h.Segment("RHU", {-500, 0, 1450}, -z, y, x);
  h.Segment("RRA", {-750, 0, 1450}, -z, y, x);
  int i = 0;
  for (const std::string& v : ValidityMarkers()) {
    h.Add(v.substr(0, v.find('|')), {10.0 + i, 5.0, 20.0});
    ++i;
  }
  return h;
}

TEST(HumanEvaMarkers, HandMadeMarkersGiveTheHandComputedEndpoints) {
  const HandMarkers h = MakeHandMarkers();
  Subject subject;
  subject.right_shoulder_offset = 600;  // atan2(300, L15 = 300): 45 degrees
  const FlaggedPose p = ComputePose(h.m, 1.0, subject);
  auto expect = [&](int e, const Eigen::Vector3d& v) {
    EXPECT_LT((p.position.col(e) - v).norm(), 1e-9)
        << EndpointName(e) << ": " << p.position.col(e).transpose() << " vs " << v.transpose();
  };
  for (bool on : p.enabled) EXPECT_TRUE(on);
  // Torso: PELO + R (-50, 0, 0), then L1 = |TRXO - PELO| = 500 up its z (r_t = 0: no tilt).
  expect(kTorsoDistal, {-50, 0, 1000});
  expect(kTorsoProximal, {-50, 0, 1500});
  // Head: TRXO, and 316.103 mm along the head's z from TRXO (not from HEDO).
  expect(kHeadProximal, {0, 0, 1500});
  expect(kHeadDistal, {0, 0, 1500 + 316.103});
  // Left leg: LFEP, LFEP - L3 z (L3 = 400), LFEO, LFEO - L4 z_tibia = LFEO - 400 x.
  expect(kLeftUpperLegProximal, {100, 0, 900});
  expect(kLeftUpperLegDistal, {100, 0, 500});
  expect(kLeftLowerLegProximal, {100, 0, 500});
  expect(kLeftLowerLegDistal, {-300, 0, 500});
  expect(kRightLowerLegDistal, {-100, 0, 100});
  // Left arm, no shoulder offset: LCLO, LCLO - 300 z_humerus = (500, 0, 1450), d = 0, wrist.
  expect(kLeftUpperArmProximal, {200, 0, 1450});
  expect(kLeftUpperArmDistal, {500, 0, 1450});
  expect(kLeftLowerArmProximal, {500, 0, 1450});
  expect(kLeftLowerArmDistal, {750, 0, 1450});
  // Right arm at 45 degrees: Ry(-45) (0, 0, -300) = (-212.13, 0, -212.13) in the humerus frame
  // (x = -z_world, z = +x_world) -> (-212.13, 0, +212.13) from RCLO; the forearm
  // Ry(45) (0, 0, -250) = (176.78, 0, -176.78) -> (-176.78, 0, -176.78).
  const double a = 300 * std::sqrt(0.5), b = 250 * std::sqrt(0.5);
  expect(kRightUpperArmProximal, {-200, 0, 1450});
  expect(kRightUpperArmDistal, {-200 - a, 0, 1450 + a});
  expect(kRightLowerArmProximal, {-200 - a, 0, 1450 + a});
  expect(kRightLowerArmDistal, {-200 - a - b, 0, 1450 + a - b});
}

TEST(HumanEvaMarkers, ValidityNeedsEveryMarkerAtBothNeighbouringRows) {
  HandMarkers h = MakeHandMarkers();
  // Row 2 moves 10 mm along x: at t = 1.5 everything is half way.
  h.m.rows[1].colwise() += Eigen::Vector3d(10, 0, 0);
  const FlaggedPose half = ComputePose(h.m, 1.5, Subject());
  const FlaggedPose one = ComputePose(h.m, 1.0, Subject());
  EXPECT_TRUE(half.enabled[0]);
  EXPECT_LT((half.position - (one.position.colwise() + Eigen::Vector3d(5, 0, 0))).norm(), 1e-9);
  // LTOE at (5, -5, 0) in row 2: its sum is 0, which the official test reads as missing.
  h.m.rows[1].col(h.Col("LTOE")) << 5, -5, 0;
  EXPECT_FALSE(ComputePose(h.m, 1.5, Subject()).enabled[kHeadDistal]);
  EXPECT_TRUE(ComputePose(h.m, 1.0, Subject()).enabled[kHeadDistal]);  // row 2 not consulted
  EXPECT_FALSE(ComputePose(h.m, 2.5, Subject()).enabled[0]);           // ceil(t) > rows
  // Invalid frames keep their positions; ToEndpoints hides them.
  const FlaggedPose bad = ComputePose(h.m, 1.5, Subject());
  EXPECT_TRUE(bad.position.allFinite());
  EXPECT_TRUE(std::isnan(bad.ToEndpoints()(0, kTorsoDistal)));
  // A virtual marker that is missing gives identity axes, not an error.
  h.m.rows[0].col(h.Col("LTIX")).setZero();
  const FlaggedPose identity = ComputePose(h.m, 1.0, Subject());
  EXPECT_LT((identity.position.col(kLeftLowerLegDistal) - Eigen::Vector3d(100, 0, 100)).norm(),
            1e-9);
  // Axes that are not orthogonal are an error naming the marker.
  h.m.rows[0].col(h.Col("PELX")) = h.m.rows[0].col(h.Col("PELO")) + Eigen::Vector3d(50, 50, 0);
  EXPECT_NE(ErrorOf([&] { ComputePose(h.m, 1.0, Subject()); }).find("axes of PELO"),
            std::string::npos);
}

TEST(HumanEvaMarkers, SlerpGoesTheLongWayAsTheOfficialCode) {
  // Axes at 2 and -1 degrees about x; half way the official slerp gives 180.5 degrees.
  Mocap m;
  m.labels = {"AO", "AZ", "AX", "AY", "O"};
  for (double deg : {2.0, -1.0}) {
    const Eigen::Matrix3d r =
        Eigen::AngleAxisd(deg * M_PI / 180, Eigen::Vector3d::UnitX()).matrix();
    Eigen::Matrix3Xd row(3, 5);
    row.col(0) << 1, 2, 3;
    row.col(1) = row.col(0) + r.col(2);
    row.col(2) = row.col(0) + r.col(0);
    row.col(3) = row.col(0) + r.col(1);
    row.col(4) << 0, 0, 10 * deg;
    m.rows.push_back(row);
  }
  const Eigen::Isometry3d g = SegmentTransform(m, 0, 4, 1.5);
  const Eigen::Matrix3d expected =
      Eigen::AngleAxisd(180.5 * M_PI / 180, Eigen::Vector3d::UnitX()).matrix();
  EXPECT_LT((g.linear() - expected).norm(), 1e-9) << g.linear();
  EXPECT_NEAR(g.translation().z(), 5.0, 1e-12);  // lerp of the origin marker
  // At the rows themselves it is the rows' axes.
  const Eigen::Matrix3d at_one = SegmentTransform(m, 0, 4, 1.0).linear();
  EXPECT_LT((at_one - Eigen::AngleAxisd(2 * M_PI / 180, Eigen::Vector3d::UnitX()).matrix()).norm(),
            1e-9);
}

TEST(HumanEvaMarkers, TorsoRadiusAndMpFile) {
  const std::string dir = FreshDir("mp");
  WriteFileAtomic(dir + "/S1.mp", "$Bodymass = 70\n$LShoulderOffset = 40\n$RShoulderOffset=46\n");
  const Subject s = ReadMpFile(dir + "/S1.mp");
  EXPECT_EQ(s.left_shoulder_offset, 40);
  EXPECT_EQ(s.right_shoulder_offset, 46);
  Mocap st;
  st.labels = {"S1:LSHO", "S1:RSHO"};
  Eigen::Matrix3Xd a(3, 2), b(3, 2);
  a << 0, 300, 0, 0, 0, 0;  // 300 apart: 150 - 7
  b << 0, 0, 0, 0, 0, 0;    // both missing (0): -7, not excluded
  st.rows = {a, b};
  EXPECT_NEAR(TorsoRadius(st), (143.0 - 7.0) / 2, 1e-12);
}

// ---- error --------------------------------------------------------------------------------------

Endpoints Pose(int seed) {
  srand(seed);
  return Endpoints::Random() * 500;
}

TEST(HumanEvaError, HandComputedAbsoluteAndRelative) {
  const Endpoints truth = Pose(3);
  const FlaggedPose t = FlaggedPose::FromEndpoints(truth);
  auto est = [](const Endpoints& e) { return FlaggedPose::FromEndpoints(e); };
  // A shift of 30 mm: 30 absolute; relative, every distance is 0, the pairs drop (MATLAB any)
  // and the singles of 0 count: 0, as in the project's metric.
  const Endpoints shifted = truth.colwise() + Eigen::Vector3d(30, 0, 0);
  EXPECT_NEAR(OfficialError(est(shifted), t), 30, 1e-9);
  EXPECT_NEAR(OfficialRelativeError(est(shifted), t), 0, 1e-9);
  EXPECT_NEAR(RelativeError(shifted, truth), 0, 1e-9);
  // Only the left wrist off by 150: the five pairs are exactly 0 and do not count (MATLAB any),
  // so 150 / 10 joints; the project's metric counts them: 150 / 15.
  Endpoints wrist = truth;
  wrist(2, kLeftLowerArmDistal) += 150;
  EXPECT_NEAR(OfficialError(est(wrist), t), 15.0, 1e-9);
  EXPECT_NEAR(AbsoluteError(wrist, truth), 10.0, 1e-9);
  // Relative: 14 joints of which the five pairs (thorax with headDistal, elbows, knees) drop.
  EXPECT_NEAR(OfficialRelativeError(est(wrist), t), 150.0 / 9, 1e-9);
  EXPECT_NEAR(RelativeError(wrist, truth), 150.0 / 14, 1e-9);
  // Everything off by 30 except headProximal absent in the truth: the thorax pair is its one
  // available d, 30; still 30.
  FlaggedPose no_head = t;
  no_head.enabled[kHeadProximal] = false;
  EXPECT_NEAR(OfficialError(est(shifted), no_head), 30, 1e-9);
  // The left hip absent too: a single that is skipped; and an all-absent truth is NaN.
  no_head.enabled[kLeftUpperLegProximal] = false;
  EXPECT_NEAR(OfficialError(est(wrist), no_head), 150.0 / 9, 1e-9);
  FlaggedPose none = t;
  none.enabled.fill(false);
  EXPECT_TRUE(std::isnan(OfficialError(est(wrist), none)));
  // The pelvis flag is not checked by error_rel.m: its position still anchors the truth.
  FlaggedPose no_pelvis = t;
  no_pelvis.enabled[kTorsoDistal] = false;
  EXPECT_NEAR(OfficialRelativeError(est(wrist), no_pelvis), 150.0 / 9, 1e-9);
}

TEST(HumanEvaError, TwoDimensionalInPixels) {
  Camera c;
  c.fc << 1000, 1000;
  c.cc << 0, 0;
  c.T << 0, 0, 5000;
  Endpoints truth = Pose(5) * 0.2;  // within +-100 mm of the origin, 5 m from the camera
  truth.row(2).setZero();           // on the plane z = 0 (depth 5000)
  const Endpoints est = truth.colwise() + Eigen::Vector3d(10, 0, 0);  // 10 mm = 2 px
  EXPECT_NEAR(
      OfficialError2D(FlaggedPose::FromEndpoints(est), FlaggedPose::FromEndpoints(truth), c), 2.0,
      1e-9);
}

// ---- splits, CSV, XML ---------------------------------------------------------------------------

TEST(HumanEvaSplits, OfficialAndPaperRanges) {
  const Split v = FindSplit("S1", "Walking", 1, "Validate");
  EXPECT_EQ(v.first, 6);
  EXPECT_EQ(v.last, 590);
  EXPECT_EQ(FindSplit("S3", "Box", 1, "Train").first, 513);
  EXPECT_EQ(FindSplit("S2", "Jog", 3, "Train").last, 1573);
  EXPECT_EQ(FindSplit("S4", "Combo", 2, "Test").last, 1102);
  EXPECT_EQ(FindSplit("S4", "Combo", 4, "Test").first, 2);
  int paper = 0;
  for (const Split& s : Splits()) {
    if (s.partition != "Paper") continue;
    ++paper;
    EXPECT_EQ(s.first, s.subject == "S2" ? 1 : 2);
  }
  EXPECT_EQ(paper, 6);
  EXPECT_NE(ErrorOf([] { FindSplit("S1", "Combo", 1, "Validate"); }).find("no Validate range"),
            std::string::npos);
}

TEST(HumanEvaGroundTruth, CsvOfEndpointsOrJoints) {
  const std::string dir = FreshDir("csv");
  std::string joints = "frame";
  for (int j = 0; j < 45; ++j) joints += ",v" + std::to_string(j);
  joints += "\n2";
  for (int j = 0; j < 45; ++j) joints += "," + std::to_string(j);
  joints += "\n";
  WriteFileAtomic(dir + "/joints.csv", joints);
  const std::vector<Endpoints> e = ReadGroundTruthCsv(dir + "/joints.csv", 3);
  ASSERT_EQ(e.size(), 3u);
  EXPECT_TRUE(std::isnan(e[0](0, 0)));                            // frame 1 not listed
  EXPECT_EQ(e[1].col(kTorsoProximal), Eigen::Vector3d(0, 1, 2));  // thorax
  EXPECT_EQ(e[1].col(kHeadProximal), Eigen::Vector3d(0, 1, 2));
  EXPECT_EQ(e[1].col(kTorsoDistal), Eigen::Vector3d(3, 4, 5));    // pelvis
  EXPECT_EQ(e[1].col(kHeadDistal), Eigen::Vector3d(42, 43, 44));  // head
  WriteFileAtomic(dir + "/bad.csv", "frame,a\n1,2,3\n");
  EXPECT_NE(ErrorOf([&] { ReadGroundTruthCsv(dir + "/bad.csv", 3); }).find("bad.csv: line 2"),
            std::string::npos);
}

TEST(HumanEvaXml, ExportHasTheOfficialShape) {
  XmlSequence s;
  s.split = FindSplit("S2", "Combo", 1, "Test");
  FlaggedPose p = FlaggedPose::FromEndpoints(Pose(1));
  p.enabled[kHeadDistal] = false;
  s.frame_numbers = {7};
  s.poses = {p};
  s.errors = {kNan};
  const std::string x = ResultXml(s);
  EXPECT_NE(x.find("<SEQUENCE DatasetName=\"HumanEvaII\" DatasetBasePath=\"../\" "
                   "SubjectName=\"S2\" ActionType=\"Combo\" Trial=\"1\" FrameStart=\"1\" "
                   "FrameEnd=\"1202\" Partition=\"Test\">"),
            std::string::npos)
      << x;
  EXPECT_NE(x.find("<Camera>N/A</Camera>"), std::string::npos);
  EXPECT_NE(x.find("<Number>7</Number>"), std::string::npos);
  EXPECT_NE(x.find("<Error>N/A</Error>"), std::string::npos);
  // Joint order: torso, left arm, right arm, left leg, right leg, head.
  const size_t torso = x.find("<Name>torsoDistal</Name>"), arm = x.find("upperLArmProximal"),
               leg = x.find("lowerRLegDistal"), head = x.find("<Name>headProximal</Name>");
  EXPECT_LT(torso, arm);
  EXPECT_LT(arm, leg);
  EXPECT_LT(leg, head);
  EXPECT_NE(x.find("<Name>headDistal</Name><Enabled>0</Enabled>"), std::string::npos);
  char z[64];
  std::snprintf(z, sizeof(z), "<Z>%f</Z>", p.position(2, kTorsoProximal));
  EXPECT_NE(x.find(z), std::string::npos);
  EXPECT_EQ(std::count(x.begin(), x.end(), '\n') > 20, true);
}

// ---- the layout ---------------------------------------------------------------------------------

TEST(HumanEvaLayout, MissingDataIsNamedByItsPath) {
  const std::string dir = FreshDir("layout");
  Options o;
  EXPECT_NE(ErrorOf([&] { OpenSequence(o); }).find("HumanEva root is not set"), std::string::npos);
  o.trial = {dir + "/nowhere", "S2", "Combo", 1};
  EXPECT_NE(ErrorOf([&] { OpenSequence(o); }).find(dir + "/nowhere: HumanEva root does not exist"),
            std::string::npos);
  o.trial.root = dir;
  EXPECT_NE(ErrorOf([&] { OpenSequence(o); }).find(dir + "/S2: missing: no subject S2"),
            std::string::npos);
  fs::create_directories(dir + "/S2/Sync_Data");
  for (const char* c : {"C1", "C2", "C3"}) {
    WriteOfsFile(dir + "/S2/Sync_Data/Combo_1_(" + std::string(c) + ").ofs", {1, 1, 2});
  }
  EXPECT_NE(ErrorOf([&] { DetectVersion(o.trial); }).find("holds 3 files Combo_1_(*).ofs"),
            std::string::npos);
  WriteOfsFile(dir + "/S2/Sync_Data/Combo_1_(C4).ofs", {1, 1, 2});
  EXPECT_EQ(DetectVersion(o.trial), Version::kTwo);
  EXPECT_NE(ErrorOf([&] { OpenSequence(o); }).find("Image_Data/Combo_1_(C1): missing"),
            std::string::npos);
}

}  // namespace
}  // namespace mocap::humaneva
