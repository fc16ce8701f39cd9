#include "experiments/runner/config.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "experiments/runner/errors.h"

namespace tailsafe::experiments {
namespace {

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

}  // namespace

void Config::LoadIni(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw UsageError("cannot read config file '" + path + "'");
  std::string line, section;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const auto comment_at = line.find_first_of("#;");
    const std::string t = Trim(line.substr(0, comment_at));
    // config.ini's provenance marks (ToIni) survive a rerun from it.
    const std::string comment =
        comment_at == std::string::npos ? "" : Trim(line.substr(comment_at + 1));
    if (t.empty()) continue;
    if (t.front() == '[') {
      if (t.back() != ']')
        throw UsageError(path + ":" + std::to_string(number) + ": bad section header '" + t + "'");
      section = Trim(t.substr(1, t.size() - 2));
      continue;
    }
    const auto eq = t.find('=');
    if (eq == std::string::npos)
      throw UsageError(path + ":" + std::to_string(number) + ": expected 'key = value', got '" + t +
                       "'");
    const std::string key = Trim(t.substr(0, eq));
    if (key.empty()) throw UsageError(path + ":" + std::to_string(number) + ": empty key");
    const std::string full = section.empty() ? key : section + "." + key;
    ValueSource source = ValueSource::kConfig;
    if (comment.rfind("task: ", 0) == 0) {
      source = ValueSource::kTask;
      recommended_[full] = {Trim(t.substr(eq + 1)), comment.substr(6)};
    } else if (comment == ValueSourceName(ValueSource::kCommandLine)) {
      source = ValueSource::kCommandLine;
    }
    Set(full, Trim(t.substr(eq + 1)), source);
  }
}

const char* ValueSourceName(ValueSource source) {
  switch (source) {
    case ValueSource::kDefault:
      return "default";
    case ValueSource::kTask:
      return "task";
    case ValueSource::kConfig:
      return "config";
    case ValueSource::kCommandLine:
      return "command line";
  }
  return "default";
}

void Config::Recommend(const std::string& key, const std::string& value, const std::string& why) {
  recommended_[key] = {value, why};
}

ValueSource Config::SourceOf(const std::string& key) const {
  const auto it = resolved_source_.find(key);
  return it == resolved_source_.end() ? ValueSource::kDefault : it->second;
}

void Config::Set(const std::string& assignment) {
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0)
    throw UsageError("--set '" + assignment + "': expected key=value");
  Set(Trim(assignment.substr(0, eq)), Trim(assignment.substr(eq + 1)));
}

std::string Config::Raw(const std::string& key, const std::string& fallback) {
  std::string v = fallback;
  ValueSource source = ValueSource::kDefault;
  if (const auto it = given_.find(key); it != given_.end()) {
    v = it->second;
    source = given_source_.at(key);
  } else if (const auto r = recommended_.find(key); r != recommended_.end()) {
    v = r->second.first;
    source = ValueSource::kTask;
  }
  resolved_[key] = v;
  resolved_source_[key] = source;
  return v;
}

std::string Config::GetString(const std::string& key, const std::string& fallback) {
  return Raw(key, fallback);
}

namespace {

// The shortest text that reads back to exactly v (std::to_chars): 0.2 for 0.2 and for 0.2f.
template <typename T>
std::string Shortest(T v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

}  // namespace

std::string ShortestText(double v) { return Shortest(v); }

double Config::ParseDouble(const std::string& key, const std::string& v) {
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod(v.c_str(), &end);
  if (v.empty() || *end != '\0' || errno == ERANGE)
    throw UsageError("option '" + key + "': cannot parse '" + v + "' as a number");
  // No option takes NaN or an infinity (e.g. algo.entropy_coef = inf trains to NaN).
  if (!std::isfinite(d)) throw UsageError("option '" + key + "': must be finite, got '" + v + "'");
  return d;
}

double Config::GetDouble(const std::string& key, double fallback) {
  const std::string v = Raw(key, Shortest(fallback));
  const double d = ParseDouble(key, v);
  resolved_[key] = Shortest(d);  // config.ini: the value, shortest round trip
  return d;
}

long long Config::GetInt64(const std::string& key, long long fallback) {
  const std::string v = Raw(key, std::to_string(fallback));
  char* end = nullptr;
  errno = 0;
  const long long i = std::strtoll(v.c_str(), &end, 10);
  if (v.empty() || *end != '\0' || errno == ERANGE)
    throw UsageError("option '" + key + "': cannot parse '" + v + "' as an integer");
  return i;
}

int Config::GetInt(const std::string& key, int fallback) {
  const long long i = GetInt64(key, fallback);
  if (i < -2147483647LL || i > 2147483647LL)
    throw UsageError("option '" + key + "': value out of range");
  return static_cast<int>(i);
}

bool Config::GetBool(const std::string& key, bool fallback) {
  const std::string v = Raw(key, fallback ? "true" : "false");
  if (v == "true" || v == "1" || v == "yes") {
    resolved_[key] = "true";
    return true;
  }
  if (v == "false" || v == "0" || v == "no") {
    resolved_[key] = "false";
    return false;
  }
  throw UsageError("option '" + key + "': cannot parse '" + v + "' as true/false");
}

std::vector<int> Config::GetInts(const std::string& key, const std::vector<int>& fallback) {
  std::string def;
  for (std::size_t i = 0; i < fallback.size(); ++i)
    def += std::string(i ? "," : "") + std::to_string(fallback[i]);
  const std::string v = Raw(key, def);
  std::vector<int> out;
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const std::string t = Trim(item);
    const long x = std::strtol(t.c_str(), &end, 10);
    if (t.empty() || *end != '\0' || x <= 0)
      throw UsageError("option '" + key +
                       "': expected a comma-separated list of positive integers, got '" + v + "'");
    out.push_back(static_cast<int>(x));
  }
  return out;
}

std::vector<double> Config::GetDoubles(const std::string& key,
                                       const std::vector<double>& fallback) {
  std::string def;
  for (std::size_t i = 0; i < fallback.size(); ++i)
    def += std::string(i ? "," : "") + Shortest(fallback[i]);
  const std::string v = Raw(key, def.empty() ? "none" : def);
  std::vector<double> out;
  if (Trim(v).empty() || Trim(v) == "none") {
    resolved_[key] = "none";
    return out;
  }
  std::stringstream ss(v);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const std::string t = Trim(item);
    const double x = std::strtod(t.c_str(), &end);
    if (t.empty() || *end != '\0' || !std::isfinite(x))
      throw UsageError("option '" + key + "': expected a comma-separated list of numbers, got '" +
                       v + "'");
    out.push_back(x);
  }
  std::string text;  // config.ini: each value, shortest round trip
  for (std::size_t i = 0; i < out.size(); ++i) text += std::string(i ? "," : "") + Shortest(out[i]);
  resolved_[key] = text;
  return out;
}

void Config::CheckAllUsed() const {
  for (const auto& [key, value] : given_)
    if (!resolved_.count(key))
      throw UsageError("unknown option key '" + key + "' (= " + value + ")");
}

std::string Config::ToIni() const {
  std::map<std::string, std::vector<std::pair<std::string, std::string>>> sections;
  for (const auto& [key, value] : resolved_) {
    const auto dot = key.find('.');
    sections[dot == std::string::npos ? "" : key.substr(0, dot)].emplace_back(
        dot == std::string::npos ? key : key.substr(dot + 1), value);
  }
  std::string out =
      "# Resolved tailsafe options: rerun with tailsafe train --config config.ini\n"
      "# Marked: a task's recommended setting (with why) and a value from the command line;\n"
      "# unmarked: the option's default or a config file's value.\n";
  for (const auto& [section, entries] : sections) {
    out += "\n[" + section + "]\n";
    for (const auto& [k, v] : entries) {
      const std::string key = section.empty() ? k : section + "." + k;
      const ValueSource source = SourceOf(key);
      out += k + " = " + v;
      if (source == ValueSource::kTask)
        out += "  # task: " + recommended_.at(key).second;
      else if (source == ValueSource::kCommandLine)
        out += std::string("  # ") + ValueSourceName(source);
      out += "\n";
    }
  }
  return out;
}

}  // namespace tailsafe::experiments
