// JSON at the edge, typed structs inside: every plugin reads its options block through a
// ConfigReader, which knows the block's JSON pointer, checks types and ranges, and refuses
// unknown keys. Errors read "/search/0/options/layers: must be >= 1, got 0".
#pragma once

#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace mocap {

using Json = nlohmann::json;

// A configuration error; what() starts with the JSON pointer of the offending value.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& pointer, const std::string& message);
  ~ConfigError() override;
  const std::string& pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

// A JSON value together with its JSON pointer inside the whole document.
class ConfigNode {
 public:
  ConfigNode(const Json& value, std::string pointer)
      : value_(&value), pointer_(std::move(pointer)) {}
  const Json& json() const { return *value_; }
  const std::string& pointer() const { return pointer_; }
  std::string ChildPointer(const std::string& key) const;
  [[noreturn]] void Fail(const std::string& message) const { throw ConfigError(pointer_, message); }

 private:
  const Json* value_;
  std::string pointer_;
};

// Reads one JSON object. Each accessor consumes its key; Finish() fails on any key not consumed.
class ConfigReader {
 public:
  // `node` must be an object (or null, read as {}).
  explicit ConfigReader(const ConfigNode& node);

  bool Has(const std::string& key) const;
  int Int(const std::string& key, int fallback, int min_value, int max_value);
  double Double(const std::string& key, double fallback, double min_value, double max_value);
  bool Bool(const std::string& key, bool fallback);
  std::string String(const std::string& key, const std::string& fallback);
  // One of `choices`; the error lists them.
  std::string Choice(const std::string& key, const std::string& fallback,
                     const std::vector<std::string>& choices);
  std::vector<double> Doubles(const std::string& key, const std::vector<double>& fallback);
  // A required key of any type; fails with "missing key" when absent.
  ConfigNode Require(const std::string& key);
  // An optional sub-object (null JSON when absent).
  ConfigNode Child(const std::string& key);
  // Fails with "/pointer/key: unknown key" for the first key that no accessor consumed.
  void Finish() const;
  const ConfigNode& node() const { return node_; }

 private:
  const Json* Find(const std::string& key);
  ConfigNode node_;
  std::set<std::string> consumed_;
};

// The deepest nesting ParseJson accepts. Manifests and headers nest a few levels; the limit
// keeps nlohmann's recursive copy and dump from overflowing the stack on hostile input.
constexpr int kMaxJsonDepth = 64;

// A syntax error in JSON text (as opposed to valid JSON that ParseJson refuses).
class JsonSyntaxError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
  ~JsonSyntaxError() override;
};

// Parses JSON text from `source` (a file name, or e.g. "--set /seed") and refuses what
// nlohmann would accept or crash on: nesting deeper than kMaxJsonDepth, duplicate keys (nlohmann
// keeps the last), numbers that overflow a double. Errors are one line, "SOURCE: /json/path:
// what" (or "SOURCE: invalid JSON: parse error at line L, column C: ..."), without nlohmann's
// "[json.exception...]" prefix; syntax errors throw JsonSyntaxError, the rest
// std::runtime_error. Usable on any text, e.g. by fuzz targets.
Json ParseJson(const std::string& text, const std::string& source);

// nlohmann's exception text without its "[json.exception.type.NNN] " prefix.
std::string JsonErrorText(const std::exception& e);

// Sets `document` at a JSON pointer. Every parent must exist and be an object or an array; an
// array index must be an existing element or the one past the end (append). Throws ConfigError
// at `pointer` saying which step failed, after `context` (e.g. "--set"; may be empty):
// "/seed/x: --set: /seed holds a number, not an object or array, so it has no 'x'".
void SetAtPointer(Json* document, const std::string& pointer, Json value,
                  const std::string& context);

// Applies `--set /json/pointer=value` edits: value is parsed as JSON when it is JSON (ParseJson:
// too deep, duplicate keys and overflowing numbers are errors), otherwise taken as a string.
// Throws ConfigError naming the pointer when it is malformed or does not lead into the document.
void ApplyOverride(Json* document, const std::string& assignment);

}  // namespace mocap
