// Helpers shared by the skinned_mesh plugin's test files: the plugin's own factory (compiled
// into the test binary), the shared MakeHuman mesh, a walking pose.
#pragma once

#include <gtest/gtest.h>

#include <memory>
#include <string>

#include "mocap/body_model.h"
#include "mocap/config.h"
#include "mocap/plugin.h"
#include "test_data.h"

extern "C" mocap::BodyModel* mocap_create_BodyModel(const mocap::ConfigNode&);
extern "C" const mocap::PluginInfo* mocap_plugin_info();

namespace mocap::skinned_mesh_test {

inline std::unique_ptr<BodyModel> Create(const Json& options) {
  return std::unique_ptr<BodyModel>(mocap_create_BodyModel(ConfigNode(options, "/model")));
}

// The MakeHuman mesh of the shared test data; "" when absent (tests skip).
inline std::string MakeHumanMesh() { return testing::SharedFile("makehuman-male/mesh.obj"); }

#define REQUIRE_MAKEHUMAN(path)                                                              \
  const std::string path = MakeHumanMesh();                                                  \
  if (path.empty()) {                                                                        \
    GTEST_SKIP() << "../shared/data/makehuman-male not found (set MOCAP_SHARED_DATA to the " \
                    "shared data folder to run this test)";                                  \
  }

// A walking stride: left leg forward, right leg back with the knee bent, arms swinging
// opposite, a little yaw.
inline State WalkPose(const BodyModel& m) {
  State x = m.DefaultPose();
  auto q = [&](const char* link, int k) -> double& {
    return x[m.links()[m.LinkIndex(link)].dof_offset + k];
  };
  q("torso", 3) += 0.35;
  q("left_upper_leg", 1) = 0.45;
  q("right_upper_leg", 1) = -0.3;
  q("left_lower_leg", 0) = 0.15;
  q("right_lower_leg", 0) = 0.8;
  q("left_upper_arm", 1) = -0.35;
  q("right_upper_arm", 1) = 0.4;
  q("left_lower_arm", 0) = 0.4;
  q("right_lower_arm", 0) = 0.7;
  if (m.LinkIndex("left_foot") >= 0) {
    q("left_foot", 0) = -0.1;
    q("right_foot", 0) = 0.3;
  }
  return x;
}

}  // namespace mocap::skinned_mesh_test
