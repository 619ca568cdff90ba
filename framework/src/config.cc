#include "mocap/config.h"

#include <cmath>
#include <sstream>

namespace mocap {
namespace {

std::string EscapePointerToken(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string TypeName(const Json& j) { return j.type_name(); }

std::string Show(const Json& j) {
  std::string s = j.dump();
  if (s.size() > 60) s = s.substr(0, 57) + "...";
  return s;
}

const Json& EmptyObject() {
  static const Json* empty = new Json(Json::object());
  return *empty;
}

const Json& NullJson() {
  static const Json* null = new Json(nullptr);
  return *null;
}

}  // namespace

ConfigError::ConfigError(const std::string& pointer, const std::string& message)
    : std::runtime_error((pointer.empty() ? std::string("/") : pointer) + ": " + message),
      pointer_(pointer) {}
ConfigError::~ConfigError() = default;

std::string ConfigNode::ChildPointer(const std::string& key) const {
  return pointer_ + "/" + EscapePointerToken(key);
}

ConfigReader::ConfigReader(const ConfigNode& node)
    : node_(node.json().is_null() ? ConfigNode(EmptyObject(), node.pointer()) : node) {
  if (!node_.json().is_object()) {
    node_.Fail("must be an object, got " + TypeName(node_.json()));
  }
}

bool ConfigReader::Has(const std::string& key) const { return node_.json().contains(key); }

const Json* ConfigReader::Find(const std::string& key) {
  consumed_.insert(key);
  auto it = node_.json().find(key);
  if (it == node_.json().end()) return nullptr;
  return &*it;
}

int ConfigReader::Int(const std::string& key, int fallback, int min_value, int max_value) {
  const Json* j = Find(key);
  if (j == nullptr) return fallback;
  const std::string p = node_.ChildPointer(key);
  if (!j->is_number_integer() &&
      !(j->is_number_float() && j->get<double>() == std::floor(j->get<double>()))) {
    throw ConfigError(p, "must be an integer, got " + Show(*j));
  }
  const double v = j->get<double>();
  if (v < min_value)
    throw ConfigError(p, "must be >= " + std::to_string(min_value) + ", got " + Show(*j));
  if (v > max_value)
    throw ConfigError(p, "must be <= " + std::to_string(max_value) + ", got " + Show(*j));
  return static_cast<int>(v);
}

double ConfigReader::Double(const std::string& key, double fallback, double min_value,
                            double max_value) {
  const Json* j = Find(key);
  if (j == nullptr) return fallback;
  const std::string p = node_.ChildPointer(key);
  if (!j->is_number()) throw ConfigError(p, "must be a number, got " + Show(*j));
  const double v = j->get<double>();
  std::ostringstream lo, hi;
  lo << min_value;
  hi << max_value;
  if (v < min_value) throw ConfigError(p, "must be >= " + lo.str() + ", got " + Show(*j));
  if (v > max_value) throw ConfigError(p, "must be <= " + hi.str() + ", got " + Show(*j));
  return v;
}

bool ConfigReader::Bool(const std::string& key, bool fallback) {
  const Json* j = Find(key);
  if (j == nullptr) return fallback;
  if (!j->is_boolean())
    throw ConfigError(node_.ChildPointer(key), "must be true or false, got " + Show(*j));
  return j->get<bool>();
}

std::string ConfigReader::String(const std::string& key, const std::string& fallback) {
  const Json* j = Find(key);
  if (j == nullptr) return fallback;
  if (!j->is_string())
    throw ConfigError(node_.ChildPointer(key), "must be a string, got " + Show(*j));
  return j->get<std::string>();
}

std::string ConfigReader::Choice(const std::string& key, const std::string& fallback,
                                 const std::vector<std::string>& choices) {
  const std::string v = String(key, fallback);
  for (const auto& c : choices) {
    if (c == v) return v;
  }
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
  throw ConfigError(node_.ChildPointer(key), "must be one of " + list + ", got \"" + v + "\"");
}

std::vector<double> ConfigReader::Doubles(const std::string& key,
                                          const std::vector<double>& fallback) {
  const Json* j = Find(key);
  if (j == nullptr) return fallback;
  const std::string p = node_.ChildPointer(key);
  if (!j->is_array()) throw ConfigError(p, "must be an array of numbers, got " + Show(*j));
  std::vector<double> out;
  for (size_t i = 0; i < j->size(); ++i) {
    if (!(*j)[i].is_number()) {
      throw ConfigError(p + "/" + std::to_string(i), "must be a number, got " + Show((*j)[i]));
    }
    out.push_back((*j)[i].get<double>());
  }
  return out;
}

ConfigNode ConfigReader::Require(const std::string& key) {
  const Json* j = Find(key);
  if (j == nullptr) throw ConfigError(node_.ChildPointer(key), "missing key");
  return ConfigNode(*j, node_.ChildPointer(key));
}

ConfigNode ConfigReader::Child(const std::string& key) {
  const Json* j = Find(key);
  if (j == nullptr) return ConfigNode(NullJson(), node_.ChildPointer(key));
  return ConfigNode(*j, node_.ChildPointer(key));
}

void ConfigReader::Finish() const {
  for (auto it = node_.json().begin(); it != node_.json().end(); ++it) {
    if (consumed_.count(it.key()) == 0) {
      throw ConfigError(node_.ChildPointer(it.key()), "unknown key");
    }
  }
}

void ApplyOverride(Json* document, const std::string& assignment) {
  const size_t eq = assignment.find('=');
  if (eq == std::string::npos || assignment.empty() || assignment[0] != '/') {
    throw ConfigError(assignment, "--set expects /json/pointer=value");
  }
  const std::string pointer = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  Json value;
  try {
    value = Json::parse(text);
  } catch (const Json::parse_error&) {
    value = text;
  }
  Json::json_pointer ptr(pointer);
  if (!document->contains(ptr.parent_pointer())) {
    throw ConfigError(pointer,
                      "--set: parent " + ptr.parent_pointer().to_string() + " does not exist");
  }
  (*document)[ptr] = value;
}

}  // namespace mocap
