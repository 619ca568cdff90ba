// Out-of-line virtual destructors: one home for each interface's vtable and type_info, in the
// framework library, so objects made by plugins can be destroyed from anywhere.
#include "mocap/likelihood.h"
#include "mocap/search.h"

namespace mocap {

Likelihood::~Likelihood() = default;
bool Likelihood::UpdatePrior(const State&) { return false; }
SearchStage::~SearchStage() = default;
void SearchStage::Configure(const BodyModel&, const LikelihoodCapabilities&) {}

}  // namespace mocap
