#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "synth_internal.h"

namespace mocap::synth_internal {

namespace {

// The closest point of a box's footprint to the origin, mm.
double FootprintDistance(const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const double dx = std::max({lo.x(), -hi.x(), 0.0});
  const double dy = std::max({lo.y(), -hi.y(), 0.0});
  return std::hypot(dx, dy);
}

}  // namespace

Room MakeRoom(const SynthOptions& o, const std::vector<Camera>& cameras) {
  Room room;
  room.seed = Hash(static_cast<uint64_t>(o.seed), kSaltRoom);
  Random rng(room.seed);
  const double ring = o.camera_distance_mm;
  const double half = std::max(6500.0, ring + 2200.0);
  room.x0 = -(half + rng.Uniform(0, 900));
  room.x1 = half + rng.Uniform(0, 900);
  room.y0 = -(half + rng.Uniform(0, 900));
  room.y1 = half + rng.Uniform(0, 900);
  room.ceiling = std::max(2800.0, o.camera_height_mm + 900.0) + rng.Uniform(0, 500);

  room.tile = rng.Uniform(400, 700);
  room.grout_half = rng.Uniform(4, 9);
  room.tile_a = RandomColor(&rng, 0.05, 0.35, 0.45, 0.7);
  room.tile_b = rng.Chance(0.5) ? Mixed(room.tile_a, Rgb(255, 255, 255), 0.3)
                                : RandomColor(&rng, 0.05, 0.3, 0.4, 0.7);
  room.grout = room.tile_a * 0.55f;
  for (cv::Vec3f& w : room.wall) w = RandomColor(&rng, 0.05, 0.35, 0.55, 0.85);
  room.skirting = RandomColor(&rng, 0.3, 0.6, 0.25, 0.4);
  room.rail = RandomColor(&rng, 0.2, 0.5, 0.35, 0.6);
  room.ceiling_color = Rgb(205, 205, 200);
  room.lamp = Rgb(250, 250, 240);

  room.rug_center = Eigen::Vector2d(rng.Uniform(-700, 700), rng.Uniform(-700, 700));
  const double rug_yaw = rng.Uniform(0, kPi);
  room.rug_cos = std::cos(rug_yaw);
  room.rug_sin = std::sin(rug_yaw);
  room.rug_half_u = rng.Uniform(900, 1600);
  room.rug_half_v = rng.Uniform(700, 1300);
  room.rug_a = RandomColor(&rng, 0.4, 0.8, 0.35, 0.7);
  room.rug_b = RandomColor(&rng, 0.3, 0.7, 0.3, 0.8);

  auto wall_length = [&room](int wall) {
    return wall < 2 ? std::make_pair(room.y0, room.y1) : std::make_pair(room.x0, room.x1);
  };
  for (int wall = 0; wall < 4; ++wall) {
    const auto [lo, hi] = wall_length(wall);
    const int count = rng.Int(6, 10);
    for (int i = 0; i < count; ++i) {
      WallDecor d;
      d.wall = wall;
      d.color = RandomColor(&rng, 0.3, 0.9, 0.3, 0.9);
      d.color2 = RandomColor(&rng, 0.2, 0.9, 0.2, 0.95);
      d.period = rng.Uniform(40, 200);
      const double kind = rng.Uniform();
      double width, height, z0;
      if (kind < 0.35) {
        d.kind = WallDecor::kPoster;
        width = rng.Uniform(400, 1500), height = rng.Uniform(400, 1200);
        z0 = rng.Uniform(800, 1700);
      } else if (kind < 0.5) {
        d.kind = WallDecor::kWindow;
        width = rng.Uniform(1000, 2000), height = rng.Uniform(900, 1400);
        z0 = rng.Uniform(900, 1200);
      } else if (kind < 0.62) {
        d.kind = WallDecor::kDoor;
        width = rng.Uniform(850, 1000), height = 2050;
        z0 = 0;
        d.color = RandomColor(&rng, 0.3, 0.6, 0.3, 0.6);
      } else if (kind < 0.85) {
        d.kind = WallDecor::kBlob;
        width = rng.Uniform(300, 1200), height = rng.Uniform(300, 1000);
        z0 = rng.Uniform(0, 2000);
      } else {
        d.kind = WallDecor::kBoard;
        width = rng.Uniform(1200, 2500), height = rng.Uniform(800, 1200);
        z0 = rng.Uniform(800, 1100);
      }
      const double u = rng.Uniform(lo + width / 2, hi - width / 2);
      d.u0 = u - width / 2;
      d.u1 = u + width / 2;
      d.z0 = z0;
      d.z1 = std::min(room.ceiling - 50, z0 + height);
      room.decor.push_back(d);
    }
  }

  // Furniture between the camera ring and the walls (its footprint at least 500 mm outside the
  // ring, so it is never between a camera and the subject), often against a wall.
  const int furniture = rng.Int(10, 16);
  for (int i = 0, attempts = 0; i < furniture && attempts < 400; ++attempts) {
    Furniture f;
    const double sx = rng.Uniform(400, 1800), sy = rng.Uniform(300, 900);
    const double height = rng.Uniform(300, 2200);
    const bool along_x = rng.Chance(0.5);
    const double wx = along_x ? sx : sy, wy = along_x ? sy : sx;
    double cx = rng.Uniform(room.x0 + wx / 2, room.x1 - wx / 2);
    double cy = rng.Uniform(room.y0 + wy / 2, room.y1 - wy / 2);
    if (rng.Chance(0.5)) {
      // Against the nearest wall.
      const double gaps[4] = {cx - room.x0, room.x1 - cx, cy - room.y0, room.y1 - cy};
      const int wall = static_cast<int>(std::min_element(gaps, gaps + 4) - gaps);
      if (wall == 0) cx = room.x0 + wx / 2 + 5;
      if (wall == 1) cx = room.x1 - wx / 2 - 5;
      if (wall == 2) cy = room.y0 + wy / 2 + 5;
      if (wall == 3) cy = room.y1 - wy / 2 - 5;
    }
    f.lo = Eigen::Vector3d(cx - wx / 2, cy - wy / 2, 0);
    f.hi = Eigen::Vector3d(cx + wx / 2, cy + wy / 2, height);
    if (FootprintDistance(f.lo, f.hi) < ring + 500) continue;
    const double kind = rng.Uniform();
    f.kind = kind < 0.3 ? Furniture::kShelf : kind < 0.5 ? Furniture::kStriped : Furniture::kPlain;
    f.color = RandomColor(&rng, 0.1, 0.8, 0.25, 0.85);
    f.color2 = RandomColor(&rng, 0.2, 0.9, 0.2, 0.9);
    f.camera = -1;
    room.furniture.push_back(f);
    ++i;
  }
  // The other cameras on their tripods: thin, dark, strongly edged clutter.
  for (size_t c = 0; c < cameras.size(); ++c) {
    const Eigen::Vector3d eye = cameras[c].Center();
    Furniture pole, head;
    pole.lo = Eigen::Vector3d(eye.x() - 22, eye.y() - 22, 0);
    pole.hi = Eigen::Vector3d(eye.x() + 22, eye.y() + 22, std::max(0.0, eye.z() - 70));
    head.lo = eye - Eigen::Vector3d(90, 90, 70);
    head.hi = eye + Eigen::Vector3d(90, 90, 70);
    pole.kind = head.kind = Furniture::kPlain;
    pole.color = Rgb(45, 45, 50);
    head.color = Rgb(30, 30, 35);
    pole.color2 = head.color2 = Rgb(0, 0, 0);
    pole.camera = head.camera = static_cast<int>(c);
    room.furniture.push_back(pole);
    room.furniture.push_back(head);
  }
  // Tape marks and cables on the floor.
  const int stripes = rng.Int(3, 6);
  for (int i = 0; i < stripes; ++i) {
    FloorStripe s;
    s.a = Eigen::Vector2d(rng.Uniform(room.x0, room.x1), rng.Uniform(room.y0, room.y1));
    const double angle = rng.Uniform(0, kTwoPi), length = rng.Uniform(1500, 6000);
    s.b = s.a + length * Eigen::Vector2d(std::cos(angle), std::sin(angle));
    s.half_width = rng.Uniform(10, 35);
    const double which = rng.Uniform();
    s.color = which < 0.33   ? Rgb(235, 235, 225)
              : which < 0.66 ? Rgb(230, 200, 40)
                             : Rgb(30, 30, 30);
    room.stripes.push_back(s);
  }
  return room;
}

namespace {

double SegmentDistance(const Eigen::Vector2d& p, const Eigen::Vector2d& a,
                       const Eigen::Vector2d& b) {
  const Eigen::Vector2d ab = b - a;
  const double t = std::clamp((p - a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  return (p - a - t * ab).norm();
}

// Distance of `v` to the nearest multiple of `period`.
double GridDistance(double v, double period) {
  const double f = v / period - std::floor(v / period);
  return std::min(f, 1 - f) * period;
}

cv::Vec3f FloorColor(const Room& r, double x, double y) {
  const double fx = x / r.tile, fy = y / r.tile;
  const long long ix = static_cast<long long>(std::floor(fx));
  const long long iy = static_cast<long long>(std::floor(fy));
  const float variation =
      static_cast<float>(0.9 + 0.2 * HashUnit(Hash(r.seed, kSaltTiles, static_cast<uint64_t>(ix),
                                                   static_cast<uint64_t>(iy))));
  cv::Vec3f color = (((ix + iy) & 1) != 0 ? r.tile_a : r.tile_b) * variation;
  if (GridDistance(x, r.tile) < r.grout_half || GridDistance(y, r.tile) < r.grout_half) {
    color = r.grout;
  }
  // The rug under the capture volume: a border band around stripes.
  const Eigen::Vector2d d(x - r.rug_center.x(), y - r.rug_center.y());
  const double u = r.rug_cos * d.x() + r.rug_sin * d.y();
  const double v = -r.rug_sin * d.x() + r.rug_cos * d.y();
  if (std::abs(u) < r.rug_half_u && std::abs(v) < r.rug_half_v) {
    const double border = std::min(r.rug_half_u - std::abs(u), r.rug_half_v - std::abs(v));
    if (border < 90) {
      color = r.rug_b;
    } else {
      const bool band = (static_cast<long long>(std::floor(u / 160)) & 1) != 0;
      color = band ? r.rug_a : r.rug_a * 0.8f;
    }
  }
  for (const FloorStripe& s : r.stripes) {
    if (SegmentDistance({x, y}, s.a, s.b) < s.half_width) color = s.color;
  }
  return color;
}

cv::Vec3f WallColor(const Room& r, int wall, double u, double z) {
  cv::Vec3f color = r.wall[wall] * static_cast<float>(0.93 + 0.07 * z / r.ceiling);
  if (z < 110) color = r.skirting;
  if (z > 1000 && z < 1040) color = r.rail;
  for (const WallDecor& d : r.decor) {
    if (d.wall != wall || u < d.u0 || u > d.u1 || z < d.z0 || z > d.z1) continue;
    const double edge = std::min({u - d.u0, d.u1 - u, z - d.z0, d.z1 - z});
    switch (d.kind) {
      case WallDecor::kPoster:
        if (edge < 30) {
          color = d.color * 0.35f;
        } else {
          const bool stripe = (static_cast<long long>(std::floor((z - d.z0) / d.period)) & 1) != 0;
          color = stripe ? d.color2 : d.color;
        }
        break;
      case WallDecor::kWindow: {
        const double mid_u = 0.5 * (d.u0 + d.u1), mid_z = 0.5 * (d.z0 + d.z1);
        const bool frame = edge < 60 || std::abs(u - mid_u) < 30 || std::abs(z - mid_z) < 30;
        color = frame ? Rgb(235, 235, 230)
                      : Mixed(Rgb(175, 205, 235), Rgb(240, 245, 250), (z - d.z0) / (d.z1 - d.z0));
        break;
      }
      case WallDecor::kDoor: {
        const bool frame = edge < 50;
        const bool handle = std::abs(u - (d.u1 - 110)) < 25 && std::abs(z - 1000) < 25;
        color = frame ? d.color * 0.6f : handle ? Rgb(200, 200, 190) : d.color;
        break;
      }
      case WallDecor::kBlob: {
        // A soft ellipse (a plant, a stain): the interior blends smoothly into the wall.
        const double du = (u - 0.5 * (d.u0 + d.u1)) / (0.5 * (d.u1 - d.u0));
        const double dz = (z - 0.5 * (d.z0 + d.z1)) / (0.5 * (d.z1 - d.z0));
        const double alpha = std::clamp(3.0 * (1.0 - (du * du + dz * dz)), 0.0, 1.0);
        color = Mixed(color, d.color, alpha);
        break;
      }
      case WallDecor::kBoard: {
        // A whiteboard with a frame and a few scribbled lines.
        if (edge < 35) {
          color = Rgb(150, 150, 155);
        } else {
          color = Rgb(238, 238, 235);
          const double spacing = d.period + 80;
          const uint64_t line = static_cast<uint64_t>(std::floor((z - d.z0) / spacing + 0.5));
          const double length = (d.u1 - d.u0) * (0.3 + 0.6 * HashUnit(line));
          if (GridDistance(z - d.z0, spacing) < 6 && u < d.u0 + 60 + length) {
            color = d.color2 * 0.6f;
          }
        }
        break;
      }
    }
  }
  return color;
}

cv::Vec3f CeilingColor(const Room& r, double x, double y) {
  // Ceiling tiles with a grid, and lamps.
  if (GridDistance(x, 600) < 10 || GridDistance(y, 600) < 10) return r.ceiling_color * 0.8f;
  const bool lamp = GridDistance(x - 1200, 2400) < 600 && GridDistance(y, 2400) < 150;
  return lamp ? r.lamp : r.ceiling_color;
}

cv::Vec3f FurnitureColor(const Furniture& f, const Eigen::Vector3d& p, int axis) {
  // Face coordinates: s across the face, w up it (along y for the top face).
  const double s = axis == 0 ? p.y() : p.x();
  const double w = axis == 2 ? p.y() : p.z();
  const double s_lo = axis == 0 ? f.lo.y() : f.lo.x(), s_hi = axis == 0 ? f.hi.y() : f.hi.x();
  const double w_lo = axis == 2 ? f.lo.y() : f.lo.z(), w_hi = axis == 2 ? f.hi.y() : f.hi.z();
  const double edge = std::min({s - s_lo, s_hi - s, w - w_lo, w_hi - w});
  if (f.camera >= 0) return f.color;
  // A darker outline on every face gives the furniture the strong edges of real clutter.
  if (edge < 18) return f.color * 0.5f;
  switch (f.kind) {
    case Furniture::kShelf: {
      if (axis == 2) return f.color;
      if (GridDistance(w - w_lo, 350) < 15) return f.color * 0.45f;
      // Books: vertical strips of random colour and height per shelf.
      const long long shelf = static_cast<long long>(std::floor((w - w_lo) / 350));
      const long long book = static_cast<long long>(std::floor((s - s_lo) / 45));
      // Through a signed integer: a negative double cast straight to uint64_t is undefined
      // (UBSan float-cast-overflow); x86 gave this same two's-complement value, so sequences
      // are unchanged.
      const uint64_t h =
          Hash(static_cast<uint64_t>(shelf), static_cast<uint64_t>(book),
               static_cast<uint64_t>(static_cast<long long>(f.lo.x() * 7 + f.lo.y())));
      const double top = 120 + 200 * HashUnit(h);
      if (std::fmod(w - w_lo, 350) > top) return f.color * 0.3f;
      return Hsv(HashUnit(h + 1), 0.3 + 0.5 * HashUnit(h + 2), 0.3 + 0.6 * HashUnit(h + 3));
    }
    case Furniture::kStriped: {
      const bool stripe = (static_cast<long long>(std::floor(w / 120)) & 1) != 0;
      return stripe ? f.color2 : f.color;
    }
    default:
      return f.color;
  }
}

}  // namespace

// Ray-casts every pixel. The cameras are distortion-free (SynthCameras), so a pixel's ray is
// R^T ((u - cc) / fc, 1); with that (unnormalised) direction the ray parameter is the depth.
BackgroundLayer RenderBackground(const Room& room, const Lighting& lighting, const Camera& cam,
                                 int camera_index) {
  BackgroundLayer out;
  out.color.create(cam.height, cam.width, CV_32FC3);
  out.depth.create(cam.height, cam.width, CV_32F);
  out.floor = cv::Mat::zeros(cam.height, cam.width, CV_8U);
  const Eigen::Vector3d o = cam.Center();
  const Eigen::Matrix3d rt = cam.R.transpose();
  constexpr double kInf = std::numeric_limits<double>::infinity();
  for (int v = 0; v < cam.height; ++v) {
    cv::Vec3f* color_row = out.color.ptr<cv::Vec3f>(v);
    float* depth_row = out.depth.ptr<float>(v);
    uint8_t* floor_row = out.floor.ptr<uint8_t>(v);
    for (int u = 0; u < cam.width; ++u) {
      const Eigen::Vector3d d =
          rt * Eigen::Vector3d((u - cam.cc.x()) / cam.fc.x(), (v - cam.cc.y()) / cam.fc.y(), 1.0);
      // The room's planes from the inside: the nearest one ahead.
      double t = kInf;
      int surface = -1;  // 0..3 walls, 4 floor, 5 ceiling
      auto plane = [&](double t_plane, int which) {
        if (t_plane > 0 && t_plane < t) t = t_plane, surface = which;
      };
      if (d.x() < 0) plane((room.x0 - o.x()) / d.x(), 0);
      if (d.x() > 0) plane((room.x1 - o.x()) / d.x(), 1);
      if (d.y() < 0) plane((room.y0 - o.y()) / d.y(), 2);
      if (d.y() > 0) plane((room.y1 - o.y()) / d.y(), 3);
      if (d.z() < 0) plane(-o.z() / d.z(), 4);
      if (d.z() > 0) plane((room.ceiling - o.z()) / d.z(), 5);
      // Furniture: slab test; the entry face's axis gives the normal.
      const Furniture* hit = nullptr;
      int hit_axis = 0;
      for (const Furniture& f : room.furniture) {
        if (f.camera == camera_index) continue;
        double t_in = -kInf, t_out = kInf;
        int axis_in = 0;
        for (int k = 0; k < 3; ++k) {
          if (d[k] == 0) {
            if (o[k] < f.lo[k] || o[k] > f.hi[k]) t_out = -kInf;
            continue;
          }
          double ta = (f.lo[k] - o[k]) / d[k], tb = (f.hi[k] - o[k]) / d[k];
          if (ta > tb) std::swap(ta, tb);
          if (ta > t_in) t_in = ta, axis_in = k;
          t_out = std::min(t_out, tb);
        }
        if (t_in <= t_out && t_in > 0 && t_in < t) {
          t = t_in;
          hit = &f;
          hit_axis = axis_in;
        }
      }
      const Eigen::Vector3d p = o + t * d;
      cv::Vec3f c;
      Eigen::Vector3d normal;
      if (hit != nullptr) {
        c = FurnitureColor(*hit, p, hit_axis);
        normal = Eigen::Vector3d::Zero();
        normal[hit_axis] = d[hit_axis] > 0 ? -1 : 1;
      } else if (surface == 4) {
        c = FloorColor(room, p.x(), p.y());
        normal = Eigen::Vector3d::UnitZ();
        floor_row[u] = 1;
      } else if (surface == 5) {
        c = CeilingColor(room, p.x(), p.y());
        normal = -Eigen::Vector3d::UnitZ();
      } else if (surface >= 0) {
        c = WallColor(room, surface, surface < 2 ? p.y() : p.x(), p.z());
        normal = Eigen::Vector3d::Zero();
        normal[surface < 2 ? 0 : 1] = (surface % 2 == 0) ? 1 : -1;
      } else {
        c = Rgb(0, 0, 0);  // cannot happen inside a closed room
        normal = Eigen::Vector3d::UnitZ();
        t = kInf;
      }
      // The ceiling is lit by the room, not by the (downward) light.
      const float shade = surface == 5 && hit == nullptr ? 1.0f : lighting.Lambert(normal);
      color_row[u] = c * shade;
      depth_row[u] = static_cast<float>(t);
    }
  }
  return out;
}
}  // namespace mocap::synth_internal
