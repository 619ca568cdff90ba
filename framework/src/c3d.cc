#include "mocap/c3d.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "mocap/io.h"

namespace mocap {
namespace {

constexpr std::int64_t kBlock = 512;
// No HumanEva trial comes near this; a larger count is a corrupt or hostile header.
constexpr double kMaxFrames = 1e7;

[[noreturn]] void Fail(const std::string& name, const std::string& what) {
  throw std::runtime_error(name + ": " + what);
}

std::string Trim(const std::string& s) {
  size_t b = 0, e = s.size();
  while (b < e && (std::isspace(static_cast<unsigned char>(s[b])) || s[b] == '\0')) ++b;
  while (e > b && (std::isspace(static_cast<unsigned char>(s[e - 1])) || s[e - 1] == '\0')) --e;
  return s.substr(b, e - b);
}

std::string Upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// Numbers in the file's byte order and float format.
class Decoder {
 public:
  Decoder(const std::string& bytes, C3dProcessor processor)
      : b_(reinterpret_cast<const unsigned char*>(bytes.data())), processor_(processor) {}

  std::uint16_t U16(std::int64_t at) const {
    if (processor_ == C3dProcessor::kMips)
      return static_cast<std::uint16_t>(b_[at] << 8 | b_[at + 1]);
    return static_cast<std::uint16_t>(b_[at] | b_[at + 1] << 8);
  }
  std::int16_t I16(std::int64_t at) const { return static_cast<std::int16_t>(U16(at)); }
  float F32(std::int64_t at) const {
    unsigned char c[4];
    switch (processor_) {
      case C3dProcessor::kIntel:
        std::memcpy(c, b_ + at, 4);
        break;
      case C3dProcessor::kMips:
        for (int i = 0; i < 4; ++i) c[i] = b_[at + 3 - i];
        break;
      case C3dProcessor::kDec: {
        // VAX F: the two 16-bit halves swapped against IEEE, exponent bias 128 and hidden bit
        // 0.1f, i.e. 4 times the IEEE value of the same bits: take 2 off the exponent (1 off
        // its top 7 bits, which the high byte holds beside the sign).
        c[0] = b_[at + 2];
        c[1] = b_[at + 3];
        c[2] = b_[at];
        c[3] = b_[at + 1];
        const int exp7 = c[3] & 0x7f;
        if (exp7 == 0) return 0.0f;  // VAX zero (and values too small for IEEE after / 4)
        c[3] = static_cast<unsigned char>((c[3] & 0x80) | (exp7 - 1));
        break;
      }
    }
    float f;
    std::memcpy(&f, c, 4);
    return f;
  }
  std::int8_t I8(std::int64_t at) const { return static_cast<std::int8_t>(b_[at]); }
  std::uint8_t U8(std::int64_t at) const { return b_[at]; }

 private:
  const unsigned char* b_;
  C3dProcessor processor_;
};

class Encoder {
 public:
  explicit Encoder(C3dProcessor processor) : processor_(processor) {}
  void U16(std::string* out, std::uint16_t v) const {
    if (processor_ == C3dProcessor::kMips) {
      out->push_back(static_cast<char>(v >> 8));
      out->push_back(static_cast<char>(v & 0xff));
    } else {
      out->push_back(static_cast<char>(v & 0xff));
      out->push_back(static_cast<char>(v >> 8));
    }
  }
  void I16(std::string* out, std::int16_t v) const { U16(out, static_cast<std::uint16_t>(v)); }
  void F32(std::string* out, float f) const {
    unsigned char c[4];
    std::memcpy(c, &f, 4);
    switch (processor_) {
      case C3dProcessor::kIntel:
        out->append(reinterpret_cast<const char*>(c), 4);
        break;
      case C3dProcessor::kMips:
        for (int i = 3; i >= 0; --i) out->push_back(static_cast<char>(c[i]));
        break;
      case C3dProcessor::kDec: {
        // The inverse of Decoder::F32: 4 times the value (exponent + 2), halves swapped. IEEE
        // zero stays zero; the largest IEEE exponents have no VAX equivalent.
        if ((c[3] & 0x7f) != 0 || c[2] != 0 || c[1] != 0 || c[0] != 0) {
          const int exp7 = c[3] & 0x7f;
          if (exp7 >= 0x7f) throw std::runtime_error("value too large for a DEC float");
          c[3] = static_cast<unsigned char>((c[3] & 0x80) | (exp7 + 1));
        }
        const unsigned char d[4] = {c[2], c[3], c[0], c[1]};
        out->append(reinterpret_cast<const char*>(d), 4);
        break;
      }
    }
  }

 private:
  C3dProcessor processor_;
};

// The parameter section's entries, bounds-checked against [begin, end).
void ParseParameters(const std::string& name, const Decoder& d, std::int64_t begin,
                     std::int64_t end, C3dData* out) {
  struct Raw {
    int group;
    std::string name;
    C3dParameter p;
  };
  std::map<int, std::string> groups;
  std::vector<Raw> raw;
  std::int64_t p = begin + 4;
  auto need = [&](std::int64_t at, std::int64_t n, const std::string& what) {
    if (at < begin || n < 0 || at + n > end) {
      Fail(name, "bad parameter block: " + what + " at byte " + std::to_string(at) +
                     " runs past the parameter section (bytes " + std::to_string(begin) + ".." +
                     std::to_string(end) + ")");
    }
  };
  for (int entry = 0; p + 2 <= end; ++entry) {
    const int name_len = std::abs(static_cast<int>(d.I8(p)));
    const int group_id = d.I8(p + 1);
    if (name_len == 0) break;  // the end of the list
    need(p + 2, name_len + 2, "entry " + std::to_string(entry) + "'s name and offset");
    std::string entry_name;
    for (int i = 0; i < name_len; ++i) entry_name.push_back(static_cast<char>(d.U8(p + 2 + i)));
    entry_name = Upper(Trim(entry_name));
    const std::int64_t q = p + 2 + name_len;
    const int offset = d.I16(q);
    std::int64_t c = q + 2;
    if (group_id < 0) {
      need(c, 1, "group " + entry_name + "'s description length");
      const int desc = d.U8(c);
      need(c + 1, desc, "group " + entry_name + "'s description");
      groups[-group_id] = entry_name;
    } else if (group_id > 0) {
      Raw r;
      r.group = group_id;
      r.name = entry_name;
      need(c, 2, "parameter " + entry_name + "'s type");
      r.p.type = d.I8(c);
      const int dims = d.U8(c + 1);
      if (r.p.type != -1 && r.p.type != 1 && r.p.type != 2 && r.p.type != 4) {
        Fail(name, "bad parameter block: parameter " + entry_name + " has type " +
                       std::to_string(r.p.type) + " (expected -1, 1, 2 or 4)");
      }
      need(c + 2, dims, "parameter " + entry_name + "'s dimensions");
      std::int64_t count = 1;
      for (int i = 0; i < dims; ++i) {
        r.p.dims.push_back(d.U8(c + 2 + i));
        count *= r.p.dims.back();
      }
      const int size = std::abs(r.p.type);
      const std::int64_t data = c + 2 + dims;
      need(data, count * size, "parameter " + entry_name + "'s data");
      if (r.p.type == -1) {
        std::string all;
        for (std::int64_t i = 0; i < count; ++i) all.push_back(static_cast<char>(d.U8(data + i)));
        const std::int64_t width = dims == 0 ? 1 : r.p.dims[0];
        for (std::int64_t s = 0; width > 0 && s + width <= count; s += width) {
          r.p.strings.push_back(Trim(all.substr(s, width)));
        }
      } else {
        r.p.values.reserve(count);
        for (std::int64_t i = 0; i < count; ++i) {
          const std::int64_t at = data + i * size;
          r.p.values.push_back(size == 1 ? d.I8(at) : size == 2 ? d.I16(at) : d.F32(at));
        }
      }
      const std::int64_t desc_at = data + count * size;
      if (desc_at < end) {  // some writers leave out the last description
        const int desc = d.U8(desc_at);
        need(desc_at + 1, desc, "parameter " + entry_name + "'s description");
        for (int i = 0; i < desc; ++i)
          r.p.description.push_back(static_cast<char>(d.U8(desc_at + 1 + i)));
      }
      raw.push_back(std::move(r));
    }
    if (offset == 0) break;  // the last entry
    const std::int64_t next = q + offset;
    if (next <= p) {
      Fail(name, "bad parameter block: entry " + entry_name + "'s offset " +
                     std::to_string(offset) + " does not advance");
    }
    p = next;
  }
  for (Raw& r : raw) {
    auto g = groups.find(r.group);
    const std::string group = g == groups.end() ? "GROUP" + std::to_string(r.group) : g->second;
    out->parameters[group + ":" + r.name] = std::move(r.p);
  }
}

const C3dParameter* Find(const C3dData& data, const std::string& key) {
  auto it = data.parameters.find(key);
  return it == data.parameters.end() ? nullptr : &it->second;
}

// A scalar number parameter (its first value), or `fallback` when absent or empty.
double Scalar(const C3dData& data, const std::string& key, double fallback, bool unsigned16) {
  const C3dParameter* p = Find(data, key);
  if (p == nullptr || p->values.empty()) return fallback;
  double v = p->values[0];
  // Counts stored as int16 go up to 65535 (the format reads them unsigned).
  if (unsigned16 && p->type == 2 && v < 0) v += 65536;
  return v;
}

}  // namespace

int C3dData::LabelIndex(const std::string& label) const {
  for (size_t i = 0; i < labels.size(); ++i) {
    if (labels[i] == label) return static_cast<int>(i);
  }
  return -1;
}

C3dData ParseC3d(const std::string& bytes, const std::string& name) {
  const auto size = static_cast<std::int64_t>(bytes.size());
  if (size < kBlock)
    Fail(name, "truncated: " + std::to_string(size) + " bytes, the header alone is 512");
  const auto* b = reinterpret_cast<const unsigned char*>(bytes.data());
  if (b[1] != 0x50)
    Fail(name, "not a C3D file (byte 2 is " + std::to_string(b[1]) + ", expected 80)");
  const int parameter_block = b[0];
  if (parameter_block < 2) {
    Fail(name, "bad header: parameter section at block " + std::to_string(parameter_block));
  }
  const std::int64_t section = (parameter_block - 1) * kBlock;
  if (section + 4 > size) {
    Fail(name, "truncated: the parameter section (block " + std::to_string(parameter_block) +
                   ") is past the end of the file");
  }
  C3dData out;
  const int processor = b[section + 3];
  if (processor != 84 && processor != 85 && processor != 86) {
    Fail(name, "bad parameter block: processor type " + std::to_string(processor) +
                   " (expected 84 Intel, 85 DEC or 86 MIPS)");
  }
  out.processor = static_cast<C3dProcessor>(processor);
  const Decoder d(bytes, out.processor);
  const int parameter_blocks = b[section + 2];
  const std::int64_t section_end = section + std::max(1, parameter_blocks) * kBlock;
  if (section_end > size) {
    Fail(name, "truncated: the parameter section (" + std::to_string(parameter_blocks) +
                   " blocks from block " + std::to_string(parameter_block) +
                   ") runs past the end of the file (" + std::to_string(size) + " bytes)");
  }
  ParseParameters(name, d, section, section_end, &out);

  // Header words (1-based, 16 bits): 2 points, 3 analog values per frame, 4-5 first/last frame,
  // 7-8 scale, 9 data start, 11-12 rate.
  const int header_points = d.U16(2);
  const int analog_per_frame = d.U16(4);
  out.first_frame = d.U16(6);
  const int last_frame = d.U16(8);
  const double header_scale = d.F32(12);
  const int header_data_start = d.U16(16);
  const double header_rate = d.F32(20);

  const double used = Scalar(out, "POINT:USED", header_points, true);
  if (used != header_points) {
    Fail(name, "bad parameter block: POINT:USED is " +
                   std::to_string(static_cast<long long>(used)) + ", the header says " +
                   std::to_string(header_points) + " points");
  }
  if (header_points == 0) Fail(name, "no 3D points (POINT:USED is 0)");
  out.scale = Scalar(out, "POINT:SCALE", header_scale, false);
  out.rate_hz = Scalar(out, "POINT:RATE", header_rate, false);
  if (!std::isfinite(out.scale) || out.scale == 0) {
    Fail(name, "bad parameter block: POINT:SCALE is " + std::to_string(out.scale));
  }
  if (!std::isfinite(out.rate_hz) || out.rate_hz < 0) {
    Fail(name, "bad parameter block: POINT:RATE is " + std::to_string(out.rate_hz));
  }
  const double data_start = Scalar(out, "POINT:DATA_START", header_data_start, true);
  if (data_start < 2) {
    Fail(name, "bad parameter block: DATA_START is block " +
                   std::to_string(static_cast<long long>(data_start)));
  }
  const double header_frames = last_frame >= out.first_frame ? last_frame - out.first_frame + 1 : 0;
  const double frames = Scalar(out, "POINT:FRAMES", header_frames, true);
  if (!std::isfinite(frames) || frames < 0 || frames > kMaxFrames || frames != std::floor(frames)) {
    Fail(name, "bad parameter block: POINT:FRAMES is " + std::to_string(frames));
  }

  // Labels: LABELS, then LABELS2, LABELS3, ... for files with more than 255 points.
  for (int k = 1;; ++k) {
    const C3dParameter* p = Find(out, k == 1 ? "POINT:LABELS" : "POINT:LABELS" + std::to_string(k));
    if (p == nullptr) break;
    out.labels.insert(out.labels.end(), p->strings.begin(), p->strings.end());
  }
  if (static_cast<int>(out.labels.size()) < header_points) {
    Fail(name, "bad parameter block: POINT:LABELS has " + std::to_string(out.labels.size()) +
                   " labels for " + std::to_string(header_points) + " points");
  }
  out.labels.resize(header_points);

  const bool is_float = out.scale < 0;
  const std::int64_t value_bytes = is_float ? 4 : 2;
  const std::int64_t frame_bytes =
      (4 * static_cast<std::int64_t>(header_points) + analog_per_frame) * value_bytes;
  const std::int64_t start = (static_cast<std::int64_t>(data_start) - 1) * kBlock;
  const auto n = static_cast<std::int64_t>(frames);
  if (start + n * frame_bytes > size) {
    Fail(name, "truncated: " + std::to_string(n) + " frames of " + std::to_string(header_points) +
                   " points need " + std::to_string(start + n * frame_bytes) +
                   " bytes from block " + std::to_string(static_cast<long long>(data_start)) +
                   ", the file has " + std::to_string(size));
  }
  const double nan = std::numeric_limits<double>::quiet_NaN();
  out.frames.assign(n, Eigen::Matrix3Xd(3, header_points));
  for (std::int64_t f = 0; f < n; ++f) {
    Eigen::Matrix3Xd& m = out.frames[f];
    std::int64_t at = start + f * frame_bytes;
    for (int p = 0; p < header_points; ++p, at += 4 * value_bytes) {
      double v[4];
      for (int k = 0; k < 4; ++k) {
        v[k] = is_float ? static_cast<double>(d.F32(at + 4 * k))
                        : static_cast<double>(d.I16(at + 2 * k));
      }
      // The residual word: negative marks a point the cameras did not reconstruct.
      if (v[3] < 0 || !std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
        m.col(p).setConstant(nan);
      } else if (is_float) {
        m.col(p) << v[0], v[1], v[2];
      } else {
        m.col(p) << v[0] * out.scale, v[1] * out.scale, v[2] * out.scale;
      }
    }
  }
  return out;
}

C3dData ReadC3d(const std::string& path) { return ParseC3d(ReadFile(path), path); }

void WriteC3d(const std::string& path, const C3dData& data, const C3dWriteOptions& options) {
  const int points = data.PointCount();
  const int frames = static_cast<int>(data.frames.size());
  if (points < 1 || points > 255) {
    Fail(path, "can write 1 to 255 points, got " + std::to_string(points));
  }
  if (data.first_frame < 1 || data.first_frame + frames - 1 > 65535) {
    Fail(path, "frames " + std::to_string(data.first_frame) + ".." +
                   std::to_string(data.first_frame + frames - 1) + " do not fit the header");
  }
  if (!options.float_points && !(options.scale > 0 && std::isfinite(options.scale))) {
    Fail(path, "integer points need a positive scale, got " + std::to_string(options.scale));
  }
  size_t label_width = 1;
  for (const std::string& l : data.labels) {
    if (l.size() > 255) Fail(path, "label '" + l.substr(0, 20) + "...' is longer than 255");
    label_width = std::max(label_width, l.size());
  }
  const Encoder e(options.processor);
  const float scale =
      static_cast<float>(options.float_points ? -std::abs(options.scale) : options.scale);

  // Parameter section: one group POINT (id 1).
  std::string params;
  params.push_back(0x01);
  params.push_back(0x50);
  params.push_back(0);  // block count, patched below
  params.push_back(static_cast<char>(options.processor));
  auto entry = [&](int group_id, const std::string& entry_name, const std::string& body) {
    params.push_back(static_cast<char>(entry_name.size()));
    params.push_back(static_cast<char>(group_id));
    params += entry_name;
    e.I16(&params, static_cast<std::int16_t>(2 + body.size()));  // to the next entry
    params += body;
  };
  auto scalar = [&](int type, double v) {
    std::string body;
    body.push_back(static_cast<char>(type));
    body.push_back(0);  // no dimensions
    if (type == 2) e.U16(&body, static_cast<std::uint16_t>(v));
    if (type == 4) e.F32(&body, static_cast<float>(v));
    body.push_back(0);  // no description
    return body;
  };
  entry(-1, "POINT", std::string(1, '\0'));
  // DATA_START is known once the section's size is: every entry has a fixed size, so compute
  // the section with a placeholder first.
  std::string labels_body;
  labels_body.push_back(-1);
  labels_body.push_back(2);
  labels_body.push_back(static_cast<char>(label_width));
  labels_body.push_back(static_cast<char>(points));
  for (const std::string& l : data.labels)
    labels_body += l + std::string(label_width - l.size(), ' ');
  labels_body.push_back(0);
  auto build = [&](int data_start) {
    std::string s = params;
    std::swap(s, params);
    entry(1, "USED", scalar(2, points));
    entry(1, "SCALE", scalar(4, scale));
    entry(1, "RATE", scalar(4, data.rate_hz));
    entry(1, "DATA_START", scalar(2, data_start));
    entry(1, "FRAMES", scalar(2, frames));
    entry(1, "LABELS", labels_body);
    params.append(2, '\0');  // a zero name length ends the list
    std::swap(s, params);
    return s;
  };
  std::string section = build(2);
  const int blocks = static_cast<int>((section.size() + kBlock - 1) / kBlock);
  section = build(2 + blocks);
  section[2] = static_cast<char>(blocks);
  section.resize(blocks * kBlock, '\0');
  const int data_start = 2 + blocks;

  std::string header;
  header.push_back(2);  // the parameter section's block
  header.push_back(0x50);
  e.U16(&header, static_cast<std::uint16_t>(points));
  e.U16(&header, 0);  // analog values per frame
  e.U16(&header, static_cast<std::uint16_t>(data.first_frame));
  e.U16(&header, static_cast<std::uint16_t>(data.first_frame + std::max(frames, 1) - 1));
  e.U16(&header, 10);  // maximum interpolation gap
  e.F32(&header, scale);
  e.U16(&header, static_cast<std::uint16_t>(data_start));
  e.U16(&header, 0);  // analog samples per frame
  e.F32(&header, static_cast<float>(data.rate_hz));
  header.resize(kBlock, '\0');

  std::string body;
  for (int f = 0; f < frames; ++f) {
    if (data.frames[f].cols() != points) {
      Fail(path, "frame " + std::to_string(f) + " has " + std::to_string(data.frames[f].cols()) +
                     " points, there are " + std::to_string(points) + " labels");
    }
    for (int p = 0; p < points; ++p) {
      const Eigen::Vector3d v = data.frames[f].col(p);
      const bool valid = v.allFinite();
      if (options.float_points) {
        for (int k = 0; k < 3; ++k) e.F32(&body, valid ? static_cast<float>(v[k]) : 0.0f);
        e.F32(&body, valid ? 0.0f : -1.0f);
      } else {
        for (int k = 0; k < 3; ++k) {
          const double q = valid ? std::round(v[k] / options.scale) : 0.0;
          if (q < -32768 || q > 32767) {
            Fail(path, "frame " + std::to_string(f) + ", " + data.labels[p] + ": " +
                           std::to_string(v[k]) + " does not fit int16 at scale " +
                           std::to_string(options.scale));
          }
          e.I16(&body, static_cast<std::int16_t>(q));
        }
        e.I16(&body, static_cast<std::int16_t>(valid ? 0 : -1));
      }
    }
  }
  body.resize((body.size() + kBlock - 1) / kBlock * kBlock, '\0');
  WriteFileAtomic(path, header + section + body);
}

}  // namespace mocap
