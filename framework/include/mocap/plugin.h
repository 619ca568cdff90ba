// The plugin ABI. Every plugin library exports exactly two symbols:
//   mocap_plugin_info    -> const PluginInfo* ()                 (read first, always safe)
//   mocap_create_<kind>  -> <Kind>* (const ConfigNode& options)  (only after the checks pass)
// The registry refuses a library whose ABI version or PluginInfo size differs from the host's,
// checks the kind before it looks up the factory, and refuses two plugins of one name.
#pragma once

#include <cstdint>

#include "mocap/config.h"

// Bump whenever a header that crosses the plugin boundary changes in a way that alters layout or
// vtables. These are the headers that the classes a plugin exports, and the objects the host and
// a plugin pass each other, are made of:
//   plugin.h (PluginInfo), config.h (ConfigNode), types.h (State, Fragment, Mesh), camera.h,
//   body_model.h (BodyModel, LinkInfo), skeleton.h (SkeletonBodyModel, BodyDimensions: the base
//   class of the model plugins), likelihood.h (Likelihood, FrameInput, CostBatch,
//   ObservationView), search.h (SearchStage, SearchContext), and decomposed_likelihood.h (the
//   base class of the likelihood plugins: its virtual functions are called into the plugin).
// The other headers (observation.h, render.h, edge_prior.h, decomposition.h, particles.h,
// skinned_mesh.h, ...) are the layers' library API, which plugins call but never hand back to the
// host: an incompatible change there means rebuilding the plugins that use it, not a bump.
// 3: DecomposedLikelihood::BeginPose (a new virtual function); DirectionalDistanceTransform's
//    layout and its inline Lookup (a plugin built against 2 would read the old layout).
// 4: ObservationView::distance_transform (so observation.h now crosses the boundary too);
//    SearchContext's cameras, prediction, recent motion, spread scale and residual-evaluation
//    counter; LikelihoodCapabilities::distance_transforms and the new virtual
//    Likelihood::provides_distance_transforms.
// 5: SequenceInput::masks (per-camera ignore masks) and DecomposedLikelihood's copy of them;
//    ForegroundOptions' shadow fields (a plugin built against 4 passes the old layout).
// 6: the new virtual functions Likelihood::UpdatePrior and DecomposedLikelihood::CameraPrior;
//    SearchContext's prior update (its layout).
// 7: BodyDimensions' chest fields and SkeletonBodyModel's layout (the chest, the FK order), which
//    model plugins derive from; links() may list a parent after its child (the chest).
// 8: SearchContext's hypotheses and proposals, and its frame images, previous images and
//    previous estimate (its layout).
// 9: SearchContext's link support (its layout).
#define MOCAP_PLUGIN_ABI_VERSION 9

#define MOCAP_EXPORT __attribute__((visibility("default")))

namespace mocap {

struct PluginInfo {
  std::uint32_t abi_version;  // MOCAP_PLUGIN_ABI_VERSION the plugin was built with
  std::uint32_t struct_size;  // sizeof(PluginInfo) at build time
  const char* kind;           // "model", "likelihood" or "search"
  const char* name;           // the manifest's "type"
  const char* summary;        // one line for `mocap plugins`
  const char* options_help;   // "key (default): meaning" lines, '\n'-separated
  const char* fingerprint;    // compiler + build date, for provenance records
};

}  // namespace mocap

#define MOCAP_STRINGIFY2(x) #x
#define MOCAP_STRINGIFY(x) MOCAP_STRINGIFY2(x)

// Defines the two exported symbols of a plugin. `Class` must have a constructor taking
// (const mocap::ConfigNode& options) that validates the block and throws ConfigError.
#define MOCAP_DEFINE_PLUGIN(KIND, Interface, Class, NAME, SUMMARY, OPTIONS_HELP)                   \
  extern "C" MOCAP_EXPORT const mocap::PluginInfo* mocap_plugin_info() {                           \
    static const mocap::PluginInfo info{MOCAP_PLUGIN_ABI_VERSION,                                  \
                                        sizeof(mocap::PluginInfo),                                 \
                                        KIND,                                                      \
                                        NAME,                                                      \
                                        SUMMARY,                                                   \
                                        OPTIONS_HELP,                                              \
                                        "gcc " __VERSION__ " " __DATE__ " " __TIME__};             \
    return &info;                                                                                  \
  }                                                                                                \
  extern "C" MOCAP_EXPORT mocap::Interface* mocap_create_##Interface(const mocap::ConfigNode& o) { \
    return new Class(o);                                                                           \
  }
