// Private helpers shared by skinned_mesh.cc (generation, decimation, skinning) and
// skinned_mesh_load.cc (the file loaders). Not part of the public headers.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "mocap/types.h"

namespace mocap::skin_internal {

// Throws std::runtime_error("WHERE: WHAT").
[[noreturn]] void Fail(const std::string& where, const std::string& what);
// Flips every triangle when the closed surface's signed volume is negative (render.h culls
// back faces, so normals must point outward).
void OrientOutward(Mesh* mesh);
// The bone of the largest weight (the first of equal ones).
int DominantBone(const std::vector<std::pair<int, float>>& weights);
// The signed volume of a closed triangle mesh (positive when wound outward), mm^3.
double SignedVolume(const Mesh& mesh);

}  // namespace mocap::skin_internal
