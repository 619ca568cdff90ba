#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "mocap/render.h"
#include "synth_internal.h"

namespace mocap::synth_internal {

// `rest` carries link labels in vertex_link; `frames` are the links' frames in the rest pose
// (texture coordinates are link-local: cloth patterns move with the limb).
BodyLook MakeBodyLook(const Mesh& rest, const std::vector<std::string>& link_names,
                      const std::vector<Eigen::Isometry3d>& frames, const SynthOptions& o) {
  BodyLook look;
  look.texture = o.texture;
  const int links = static_cast<int>(link_names.size());
  look.z_lo.assign(links, std::numeric_limits<float>::infinity());
  look.z_hi.assign(links, -std::numeric_limits<float>::infinity());
  look.local.resize(rest.vertices.size());
  for (size_t v = 0; v < rest.vertices.size(); ++v) {
    const int link = rest.vertex_link[v];
    if (link < 0 || link >= links) {
      throw std::invalid_argument("synth: rest mesh vertex " + std::to_string(v) +
                                  " has an invalid link " + std::to_string(link));
    }
    look.local[v] = (frames[link].inverse() * rest.vertices[v].cast<double>()).cast<float>();
    look.z_lo[link] = std::min(look.z_lo[link], look.local[v].z());
    look.z_hi[link] = std::max(look.z_hi[link], look.local[v].z());
  }
  for (int link = 0; link < links; ++link) {
    const std::string& name = link_names[link];
    auto ends_with = [&name](const std::string& suffix) {
      return name.size() >= suffix.size() &&
             name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
    };
    Material m = Material::kTorso;
    if (name == "head")
      m = Material::kHead;
    else if (ends_with("upper_arm"))
      m = Material::kSleeve;
    else if (ends_with("lower_arm"))
      m = Material::kSkin;
    else if (ends_with("upper_leg"))
      m = Material::kUpperLeg;
    else if (ends_with("lower_leg"))
      m = Material::kLowerLeg;
    else if (ends_with("foot"))
      m = Material::kShoe;
    look.material.push_back(m);
  }
  // Clothing from small palettes chosen to stand out from each other and from most rooms.
  Random rng(Hash(static_cast<uint64_t>(o.seed), kSaltClothes));
  const cv::Vec3f shirts[] = {Rgb(200, 45, 40),  Rgb(45, 85, 200),  Rgb(40, 150, 75),
                              Rgb(235, 135, 35), Rgb(135, 60, 175), Rgb(30, 150, 165)};
  const cv::Vec3f trousers[] = {Rgb(45, 60, 105), Rgb(55, 55, 62), Rgb(150, 130, 90),
                                Rgb(95, 95, 100)};
  const cv::Vec3f skins[] = {Rgb(225, 180, 150), Rgb(195, 145, 115), Rgb(150, 105, 80),
                             Rgb(240, 200, 172)};
  const cv::Vec3f hairs[] = {Rgb(45, 32, 22), Rgb(95, 62, 32), Rgb(25, 25, 25), Rgb(175, 145, 85)};
  look.shirt = shirts[rng.Int(0, 5)];
  look.stripe = Mixed(look.shirt, Rgb(240, 240, 235), 0.55);
  look.trousers = trousers[rng.Int(0, 3)];
  look.belt = Rgb(70, 45, 30);
  look.skin = skins[rng.Int(0, 3)];
  look.hair = hairs[rng.Int(0, 3)];
  look.shoe = Rgb(28, 28, 30);
  return look;
}

namespace {

bool Odd(double v) { return (static_cast<long long>(std::floor(v)) & 1) != 0; }

// Cloth albedo at a point given in its link's frame (z along the link's axis for the limbs).
cv::Vec3f Albedo(const BodyLook& look, int link, const Eigen::Vector3f& p) {
  const float lo = look.z_lo[link], hi = look.z_hi[link];
  const float len = std::max(1.0f, hi - lo);
  const float z = p.z() - lo;  // from the link's lower end
  // A fine weave for every fabric, and a pattern per garment.
  const float weave =
      look.texture ? 1.0f + 0.05f * std::sin(0.9f * p.x()) * std::sin(0.9f * p.z() + p.y()) : 1.0f;
  auto shirt = [&]() {
    if (!look.texture) return look.shirt;
    return (Odd(p.z() / 28.0) && Odd(p.z() / 56.0) ? look.stripe : look.shirt) * weave;
  };
  auto trousers = [&]() {
    if (!look.texture) return look.trousers;
    // A woven check.
    const bool check = (Odd(p.x() / 22.0) != Odd(p.y() / 22.0)) != Odd(p.z() / 22.0);
    return look.trousers * ((check ? 1.0f : 0.84f) * weave);
  };
  switch (look.material[link]) {
    case Material::kTorso:
      if (z < 0.17f * len) return trousers();
      if (z < 0.22f * len) return look.belt;
      return shirt();
    case Material::kSleeve:
      // Short sleeves: the upper arm hangs towards -z, so its lower (elbow) part is bare.
      return z < 0.4f * len ? look.skin : shirt();
    case Material::kSkin:
      return look.skin;
    case Material::kHead: {
      // The head faces +y: hair on top and at the back, eyes on the front.
      if (z > 0.72f * len || (p.y() < -10.0f && z > 0.35f * len)) return look.hair;
      const bool eye = p.y() > 0 && std::abs(std::abs(p.x()) - 28.0f) < 11.0f &&
                       std::abs(z - 0.55f * len) < 9.0f;
      return eye ? look.hair * 0.5f : look.skin;
    }
    case Material::kUpperLeg:
      return trousers();
    case Material::kLowerLeg:
      // The lower leg hangs towards -z: its lowest 70 mm (at the ankle) are the shoe.
      return z < 70.0f ? look.shoe : trousers();
    case Material::kShoe:
      return look.shoe;
  }
  return look.shirt;
}

}  // namespace

// Smooth vertex normals (area-weighted face normals), world frame.
void VertexNormals(const Mesh& mesh, std::vector<Eigen::Vector3f>* normals) {
  normals->assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3f n = (mesh.vertices[t[1]] - mesh.vertices[t[0]])
                                  .cross(mesh.vertices[t[2]] - mesh.vertices[t[0]]);
    for (int k = 0; k < 3; ++k) (*normals)[t[k]] += n;
  }
  for (Eigen::Vector3f& n : *normals) {
    const float norm = n.norm();
    n = norm > 0 ? Eigen::Vector3f(n / norm) : Eigen::Vector3f::UnitZ();
  }
}

// Darkens the floor where the body's shadow falls: body vertices cast along the light onto
// z = 0, the triangles filled, the mask blurred into a soft shadow.
void ApplyShadow(const Scene& scene, int camera, const Mesh& posed,
                 const std::vector<Eigen::Vector3f>& shadow_points, cv::Mat* image) {
  const Camera& cam = scene.cameras[camera];
  std::vector<ProjectedVertex> pv(shadow_points.size());
  for (size_t i = 0; i < pv.size(); ++i) pv[i] = ProjectVertex(cam, shadow_points[i]);
  cv::Mat mask = cv::Mat::zeros(cam.height, cam.width, CV_32F);
  cv::Rect box;
  for (const Eigen::Vector3i& t : posed.triangles) {
    const ProjectedVertex &a = pv[t[0]], &b = pv[t[1]], &c = pv[t[2]];
    if (!a.valid || !b.valid || !c.valid) continue;
    box |= ScanTriangle(
        a.u, a.v, b.u, b.v, c.u, c.v, cam.width, cam.height,
        [&mask](int x, int y, double, double, double) { mask.at<float>(y, x) = 1.0f; });
  }
  if (box.area() == 0) return;
  // The penumbra: ~50 mm at ~4 m, in pixels of this camera.
  const double sigma = std::max(0.8, 50.0 * cam.fc.x() / 4000.0 / 2.0);
  const int margin = static_cast<int>(std::ceil(3 * sigma)) + 1;
  const cv::Rect roi =
      cv::Rect(box.x - margin, box.y - margin, box.width + 2 * margin, box.height + 2 * margin) &
      cv::Rect(0, 0, cam.width, cam.height);
  cv::Mat soft;
  cv::GaussianBlur(mask(roi), soft, cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
  const cv::Mat& floor = scene.backgrounds[camera].floor;
  const float darkening = scene.lighting.shadow;
  for (int y = 0; y < roi.height; ++y) {
    const float* s = soft.ptr<float>(y);
    const uint8_t* f = floor.ptr<uint8_t>(roi.y + y) + roi.x;
    cv::Vec3f* px = image->ptr<cv::Vec3f>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (f[x] != 0 && s[x] > 0) px[x] *= 1.0f - darkening * std::min(1.0f, s[x]);
    }
  }
}

// Z-buffered, shaded, textured body over the background (only where it is nearer than the
// background surface).
void DrawBody(const Scene& scene, int camera, const Mesh& posed,
              const std::vector<Eigen::Vector3f>& normals, cv::Mat* image) {
  const Camera& cam = scene.cameras[camera];
  const cv::Mat& limit = scene.backgrounds[camera].depth;
  std::vector<ProjectedVertex> pv(posed.vertices.size());
  for (size_t i = 0; i < pv.size(); ++i) pv[i] = ProjectVertex(cam, posed.vertices[i]);
  cv::Mat depth(cam.height, cam.width, CV_32F, cv::Scalar(std::numeric_limits<float>::infinity()));
  cv::Mat face(cam.height, cam.width, CV_32S, cv::Scalar(-1));
  cv::Mat bary(cam.height, cam.width, CV_32FC2);
  cv::Rect box;
  for (int f = 0; f < static_cast<int>(posed.triangles.size()); ++f) {
    const Eigen::Vector3i& t = posed.triangles[f];
    const ProjectedVertex &a = pv[t[0]], &b = pv[t[1]], &c = pv[t[2]];
    if (!a.valid || !b.valid || !c.valid) continue;
    const double a_inv_z = 1.0 / a.z, b_inv_z = 1.0 / b.z, c_inv_z = 1.0 / c.z;
    box |= ScanTriangle(a.u, a.v, b.u, b.v, c.u, c.v, cam.width, cam.height,
                        [&](int x, int y, double w0, double w1, double w2) {
                          // Perspective-correct: interpolate 1/z and attribute/z linearly.
                          const double inv_z = w0 * a_inv_z + w1 * b_inv_z + w2 * c_inv_z;
                          const float z = static_cast<float>(1.0 / inv_z);
                          if (z >= depth.at<float>(y, x) || z >= limit.at<float>(y, x)) return;
                          depth.at<float>(y, x) = z;
                          face.at<int>(y, x) = f;
                          bary.at<cv::Vec2f>(y, x) =
                              cv::Vec2f(static_cast<float>(w1 * b_inv_z / inv_z),
                                        static_cast<float>(w2 * c_inv_z / inv_z));
                        });
  }
  const Eigen::Vector3f light = scene.lighting.direction.cast<float>();
  const float ambient = scene.lighting.ambient, diffuse = scene.lighting.diffuse;
  const BodyLook& look = scene.look;
  for (int y = box.y; y < box.y + box.height; ++y) {
    const int* face_row = face.ptr<int>(y);
    const cv::Vec2f* bary_row = bary.ptr<cv::Vec2f>(y);
    cv::Vec3f* out = image->ptr<cv::Vec3f>(y);
    for (int x = box.x; x < box.x + box.width; ++x) {
      const int f = face_row[x];
      if (f < 0) continue;
      const Eigen::Vector3i& t = posed.triangles[f];
      const float b1 = bary_row[x][0], b2 = bary_row[x][1], b0 = 1.0f - b1 - b2;
      // The triangle's link: that of its nearest vertex (meshes may straddle links).
      const int nearest = b0 >= b1 && b0 >= b2 ? t[0] : b1 >= b2 ? t[1] : t[2];
      const int link = posed.vertex_link[nearest];
      const Eigen::Vector3f local =
          b0 * look.local[t[0]] + b1 * look.local[t[1]] + b2 * look.local[t[2]];
      Eigen::Vector3f n = b0 * normals[t[0]] + b1 * normals[t[1]] + b2 * normals[t[2]];
      const float norm = n.norm();
      if (norm > 0) n /= norm;
      const float shade = ambient + diffuse * std::max(0.0f, n.dot(light));
      out[x] = Albedo(look, link, local) * shade;
    }
  }
}
}  // namespace mocap::synth_internal
