#include "mocap/config.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <vector>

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

// The parser's position as a JSON pointer, kept from nlohmann's parser callback events; also
// refuses duplicate keys and nesting beyond kMaxJsonDepth while the text is parsed (the parser
// itself is iterative, the recursive copies come later).
class JsonPositionTracker {
 public:
  explicit JsonPositionTracker(const std::string& source) : source_(source) {}

  bool OnEvent(Json::parse_event_t event, const Json& parsed) {
    using Event = Json::parse_event_t;
    switch (event) {
      case Event::object_start:
      case Event::array_start:
        if (levels_.size() >= static_cast<size_t>(kMaxJsonDepth)) {
          throw std::runtime_error(source_ + ": " + Where() + "nested deeper than " +
                                   std::to_string(kMaxJsonDepth) + " levels");
        }
        levels_.push_back(Level{event == Event::object_start, {}, {}, false, 0});
        break;
      case Event::key: {
        Level& level = levels_.back();
        level.key = parsed.get<std::string>();
        level.has_key = true;
        if (!level.keys.insert(level.key).second) {
          throw std::runtime_error(source_ + ": " + Where() + "duplicate key \"" + level.key +
                                   "\"");
        }
        break;
      }
      case Event::value:
        NextElement();
        break;
      case Event::object_end:
      case Event::array_end:
        levels_.pop_back();
        NextElement();
        break;
    }
    return true;
  }

  // "/json/pointer: " of the value being parsed ("" at the top level), shortened when deep.
  std::string Where() const {
    const std::string p = Pointer();
    if (p.empty()) return "";
    return (p.size() > 120 ? p.substr(0, 117) + "..." : p) + ": ";
  }

 private:
  struct Level {
    bool object;
    std::set<std::string> keys;
    std::string key;
    bool has_key;
    size_t index;
  };

  std::string Pointer() const {
    std::string p;
    for (const Level& level : levels_) {
      if (level.object) {
        if (level.has_key) p += "/" + EscapePointerToken(level.key);
      } else {
        p += "/" + std::to_string(level.index);
      }
    }
    return p;
  }

  void NextElement() {
    if (!levels_.empty() && !levels_.back().object) ++levels_.back().index;
  }

  const std::string& source_;
  std::vector<Level> levels_;
};

// "/a/b/c" -> {"a", "b", "c"}, undoing the ~0 and ~1 escapes. Throws std::invalid_argument for
// a pointer that is not one (nlohmann's own text would name neither the option nor the rule).
std::vector<std::string> PointerTokens(const std::string& pointer) {
  if (pointer.empty() || pointer[0] != '/') {
    throw std::invalid_argument("a JSON pointer starts with '/'");
  }
  std::vector<std::string> tokens(1);
  for (size_t i = 1; i < pointer.size(); ++i) {
    const char c = pointer[i];
    if (c == '/') {
      tokens.emplace_back();
    } else if (c == '~') {
      const char next = i + 1 < pointer.size() ? pointer[i + 1] : '\0';
      if (next != '0' && next != '1') {
        throw std::invalid_argument(
            "invalid JSON pointer: '~' must be followed by 0 or 1 (~0 is '~', ~1 is '/')");
      }
      tokens.back() += next == '0' ? '~' : '/';
      ++i;
    } else {
      tokens.back() += c;
    }
  }
  return tokens;
}

// An array index token: decimal digits without a leading zero; -1 when it is none.
long long ArrayIndex(const std::string& token) {
  if (token.empty() || token.size() > 9 || (token.size() > 1 && token[0] == '0')) return -1;
  for (char c : token) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return -1;
  }
  return std::stoll(token);
}

// `s` with control bytes and bytes >= 0x7f as \xNN, for error messages about raw user text (a
// NUL would end the message).
std::string Printable(const std::string& s) {
  std::string out;
  for (const char ch : s.substr(0, 200)) {
    const auto c = static_cast<unsigned char>(ch);
    if (c >= 0x20 && c < 0x7f) {
      out += ch;
    } else {
      char buf[8];
      std::snprintf(buf, sizeof(buf), "\\x%02x", c);
      out += buf;
    }
  }
  return s.size() > 200 ? out + "..." : out;
}

std::string Holding(const Json& j) {
  return j.is_null() ? "null" : std::string("a ") + j.type_name();
}

}  // namespace

JsonSyntaxError::~JsonSyntaxError() = default;

std::string JsonErrorText(const std::exception& e) {
  const std::string what = e.what();
  const std::string prefix = "[json.exception.";
  if (what.rfind(prefix, 0) == 0) {
    const size_t end = what.find("] ");
    if (end != std::string::npos) return what.substr(end + 2);
  }
  return what;
}

Json ParseJson(const std::string& text, const std::string& source) {
  JsonPositionTracker tracker(source);
  try {
    return Json::parse(text, [&tracker](int /*depth*/, Json::parse_event_t event, Json& parsed) {
      return tracker.OnEvent(event, parsed);
    });
  } catch (const Json::parse_error& e) {
    throw JsonSyntaxError(source + ": invalid JSON: " + JsonErrorText(e));
  } catch (const Json::exception& e) {
    // A number that overflows a double (out_of_range.406) has no line; the pointer says where.
    throw std::runtime_error(source + ": " + tracker.Where() + JsonErrorText(e));
  }
}

void SetAtPointer(Json* document, const std::string& pointer, Json value,
                  const std::string& context) {
  std::vector<std::string> tokens;
  try {
    tokens = PointerTokens(pointer);
  } catch (const std::invalid_argument& e) {
    throw ConfigError(pointer, (context.empty() ? "" : context + ": ") + e.what());
  }
  auto fail = [&](const std::string& reason) {
    throw ConfigError(pointer, (context.empty() ? "" : context + ": ") + reason);
  };
  Json* at = document;
  std::string walked;  // the pointer of `at`
  for (size_t i = 0; i < tokens.size(); ++i) {
    const std::string& token = tokens[i];
    const bool last = i + 1 == tokens.size();
    const std::string shown = walked.empty() ? "the document" : walked;
    if (at->is_object()) {
      if (last) {
        (*at)[token] = std::move(value);
        return;
      }
      auto it = at->find(token);
      if (it == at->end()) {
        fail(walked + "/" + EscapePointerToken(token) + " does not exist");
      }
      at = &*it;
    } else if (at->is_array()) {
      const long long index = ArrayIndex(token);
      const long long size = static_cast<long long>(at->size());
      if (index < 0) fail(shown + " is an array, '" + token + "' is not an index");
      if (index > size || (index == size && !last)) {
        fail(shown + " has " + std::to_string(size) + " element" + (size == 1 ? "" : "s") +
             ", there is no " + walked + "/" + token +
             (last ? " (" + std::to_string(size) + " appends one)" : ""));
      }
      if (last) {
        if (index == size) {
          at->push_back(std::move(value));
        } else {
          (*at)[static_cast<size_t>(index)] = std::move(value);
        }
        return;
      }
      at = &(*at)[static_cast<size_t>(index)];
    } else {
      fail(shown + " holds " + Holding(*at) + ", not an object or array, so it has no '" + token +
           "'");
    }
    walked += "/" + EscapePointerToken(token);
  }
}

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
    throw ConfigError(Printable(assignment), "--set expects /json/pointer=value");
  }
  const std::string pointer = assignment.substr(0, eq);
  const std::string text = assignment.substr(eq + 1);
  try {
    (void)Json(pointer).dump();  // keys end up in run.json, which holds UTF-8 text only
  } catch (const Json::exception&) {
    throw ConfigError(Printable(pointer), "--set: the pointer is not valid UTF-8 text");
  }
  Json value;
  try {
    value = ParseJson(text, "--set value");
  } catch (const JsonSyntaxError&) {
    value = text;  // not JSON: a bare word is a string
    // ... which must be text that run.json and provenance records can hold.
    try {
      (void)value.dump();
    } catch (const Json::exception&) {
      throw ConfigError(pointer, "--set value " + Printable(text) + " is not valid UTF-8 text");
    }
  } catch (const std::exception& e) {
    // JSON, but too deep, with duplicate keys or an overflowing number: not a string either.
    throw ConfigError(pointer, e.what());
  }
  SetAtPointer(document, pointer, std::move(value), "--set");
}

}  // namespace mocap
