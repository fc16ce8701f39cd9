#include "experiments/runner/files.h"

#include <unistd.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "experiments/runner/errors.h"

namespace tailsafe::experiments {
namespace fs = std::filesystem;

void WriteFileAtomically(const fs::path& path, const std::string& text) {
  const fs::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream out(tmp);
    out << text;
    if (!out) throw std::runtime_error("cannot write '" + tmp.string() + "'");
  }
  fs::rename(tmp, path);
}

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw UsageError("cannot read '" + path.string() + "'");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::map<std::string, double> ReadJsonNumbers(const fs::path& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  if (!doc.is_object()) throw UsageError("'" + path.string() + "' is not a JSON object");
  std::map<std::string, double> out;
  for (const auto& [key, value] : doc.items()) {
    if (value.is_number())
      out[key] = value.get<double>();
    else if (value.is_null())
      out[key] = NAN;
  }
  return out;
}

std::vector<FrontPoint> ReadFront(const fs::path& path) {
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(ReadFile(path));
  } catch (const nlohmann::json::exception& e) {
    throw UsageError("'" + path.string() + "' is not valid JSON: " + e.what());
  }
  const auto bad = [&](const std::string& what) {
    return UsageError("'" + path.string() + "' is not a front: " + what);
  };
  if (!doc.is_object() || !doc.contains("points") || !doc["points"].is_array() ||
      doc["points"].empty() || !doc.contains("reward_names") || !doc["reward_names"].is_array())
    throw bad("expected {\"reward_names\": [...], \"points\": [...]} with at least one point");
  const std::size_t m = doc["reward_names"].size();
  std::vector<FrontPoint> out;
  for (const auto& p : doc["points"]) {
    if (!p.is_object() || !p.contains("weights") || !p["weights"].is_array() ||
        p["weights"].size() != m)
      throw bad("a point without " + std::to_string(m) + " weights");
    FrontPoint f;
    for (const auto& w : p["weights"]) {
      if (!w.is_number()) throw bad("a weight that is not a number");
      f.weights.push_back(w.get<double>());
    }
    for (const auto& [key, value] : p.items()) {
      if (value.is_number())
        f.metrics[key] = value.get<double>();
      else if (value.is_null())
        f.metrics[key] = NAN;
    }
    out.push_back(std::move(f));
  }
  return out;
}

}  // namespace tailsafe::experiments
