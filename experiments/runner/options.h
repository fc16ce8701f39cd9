// Options declared once: an options struct lists each field with its key and a one-line doc,
//   template <typename Visitor> void Fields(Visitor& v) { v("cost_x_limit", cost_x_limit, "[m]
//   ..."); }
// (defaults stay the in-class initialisers, validation stays Validate()), and these visitors
// read the fields from a Config under a prefix ("env."; "" for structs whose names are whole keys
// such as "algo.clip"), recursing into nested option structs ("env.randomize."), and list them for
// `tailsafe list options` and the README's option tables. Field types: bool, int, long long,
// std::uint64_t (>= 0), double (option fields are doubles; float computations cast them where they
// use them), std::vector<int>, std::vector<double>, a nested struct with Fields(), or an enum
// whose namespace declares OptionChoices(E) -> std::vector<std::pair<const char*, E>> (the
// accepted names, the canonical one of each value first).
#ifndef TAILSAFE_EXPERIMENTS_RUNNER_OPTIONS_H_
#define TAILSAFE_EXPERIMENTS_RUNNER_OPTIONS_H_

#include <charconv>
#include <cstdint>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "experiments/runner/config.h"
#include "experiments/runner/errors.h"

namespace tailsafe::experiments {

// The canonical name of value among an enum's choices.
template <typename E>
std::string ChoiceName(const std::vector<std::pair<const char*, E>>& choices, E value) {
  for (const auto& [name, v] : choices)
    if (v == value) return name;
  return "?";
}

// Reads every field of `options` from config (key prefix + name); absent keys keep the default.
class FieldReader {
 public:
  FieldReader(Config& config, std::string prefix) : c_(config), prefix_(std::move(prefix)) {}
  template <typename T>
  void operator()(const char* name, T& field, const char* /*doc*/) {
    const std::string key = prefix_ + name;
    if constexpr (std::is_same_v<T, bool>) {
      field = c_.GetBool(key, field);
    } else if constexpr (std::is_same_v<T, int>) {
      field = c_.GetInt(key, field);
    } else if constexpr (std::is_same_v<T, long long>) {
      field = c_.GetInt64(key, field);
    } else if constexpr (std::is_same_v<T, std::uint64_t>) {
      const long long v = c_.GetInt64(key, static_cast<long long>(field));
      if (v < 0) throw UsageError("option '" + key + "': must be >= 0");
      field = static_cast<std::uint64_t>(v);
    } else if constexpr (std::is_enum_v<T>) {
      const auto choices = OptionChoices(field);
      const std::string name = c_.GetString(key, ChoiceName(choices, field));
      std::string known;
      for (const auto& [n, value] : choices) {
        if (name == n) {
          field = value;
          return;
        }
        known += std::string(known.empty() ? "" : ", ") + n;
      }
      throw UsageError("option '" + key + "': expected one of " + known + ", got '" + name + "'");
    } else if constexpr (std::is_same_v<T, double>) {
      field = c_.GetDouble(key, field);
    } else if constexpr (std::is_same_v<T, std::string>) {
      field = c_.GetString(key, field);
    } else if constexpr (std::is_same_v<T, std::vector<int>>) {
      field = c_.GetInts(key, field);
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      field = c_.GetDoubles(key, field);
    } else {  // a nested options struct
      FieldReader nested(c_, key + ".");
      field.Fields(nested);
    }
  }

 private:
  Config& c_;
  std::string prefix_;
};

template <typename Options>
void ReadFields(Config& config, const std::string& prefix, Options& options) {
  FieldReader reader(config, prefix);
  options.Fields(reader);
}

// One documented option: key, type, default as text, doc line.
struct OptionDoc {
  std::string key, type, default_text, doc;
};

class FieldLister {
 public:
  FieldLister(std::vector<OptionDoc>* out, std::string prefix)
      : out_(out), prefix_(std::move(prefix)) {}
  template <typename T>
  void operator()(const char* name, T& field, const char* doc) {
    const std::string key = prefix_ + name;
    if constexpr (std::is_same_v<T, bool>) {
      out_->push_back({key, "bool", field ? "true" : "false", doc});
    } else if constexpr (std::is_enum_v<T>) {
      const auto choices = OptionChoices(field);
      std::string names;
      for (const auto& [n, v] : choices)
        if (ChoiceName(choices, v) == n) names += std::string(names.empty() ? "" : "|") + n;
      out_->push_back({key, names, ChoiceName(choices, field), doc});
    } else if constexpr (std::is_arithmetic_v<T>) {
      char buf[64];
      const auto r = std::to_chars(buf, buf + sizeof buf, field);
      out_->push_back(
          {key, std::is_integral_v<T> ? "int" : "number", std::string(buf, r.ptr), doc});
    } else if constexpr (std::is_same_v<T, std::string>) {
      out_->push_back({key, "text", field, doc});
    } else if constexpr (std::is_same_v<T, std::vector<int>>) {
      std::string text;
      for (std::size_t i = 0; i < field.size(); ++i) {
        if (i) text += ',';
        text += std::to_string(field[i]);
      }
      out_->push_back({key, "ints", text, doc});
    } else if constexpr (std::is_same_v<T, std::vector<double>>) {
      std::string text;
      for (std::size_t i = 0; i < field.size(); ++i) {
        char buf[64];
        const auto r = std::to_chars(buf, buf + sizeof buf, field[i]);
        if (i) text += ',';
        text.append(buf, r.ptr);
      }
      out_->push_back({key, "numbers", text.empty() ? "none" : text, doc});
    } else {
      FieldLister nested(out_, key + ".");
      field.Fields(nested);
    }
  }

 private:
  std::vector<OptionDoc>* out_;
  std::string prefix_;
};

template <typename Options>
std::vector<OptionDoc> ListFields(const std::string& prefix, Options options = {}) {
  std::vector<OptionDoc> out;
  FieldLister lister(&out, prefix);
  options.Fields(lister);
  return out;
}

}  // namespace tailsafe::experiments

#endif  // TAILSAFE_EXPERIMENTS_RUNNER_OPTIONS_H_
