#pragma once
// One definition per option field: name, unit, range and help, next to the member it binds.
// Everything that reads, writes, checks or shows an options struct goes through its table:
// the JSON a session or summary records (ToJson / FromJson), the range part of Check(), the
// CLI's `--set name=value` and `mirrorcap settings`, and (later) the GUI's forms. The default is
// the struct's own member initialiser (read from a default-constructed T), so it too exists
// once.
//
// Names are JSON paths: "gate_px" or "detector.min_area_px" (nested objects in JSON).
// Thread-safety: a table is immutable once built; its functions are reentrant.

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/errors.h"

namespace mirrorcap {

// An inclusive or exclusive numeric range; infinite ends mean unbounded.
struct OptionRange {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = false, hi_open = false;  // true: the end itself is outside

  static OptionRange AtLeast(double lo) { return {lo, std::numeric_limits<double>::infinity()}; }
  static OptionRange Positive() {
    return {0, std::numeric_limits<double>::infinity(), true, false};
  }
  static OptionRange Between(double lo, double hi) { return {lo, hi}; }
  bool Contains(double v) const {
    if (std::isnan(v)) return false;
    if (lo_open ? !(v > lo) : !(v >= lo)) return false;
    if (hi_open ? !(v < hi) : !(v <= hi)) return false;
    return true;
  }
  std::string Text() const;  // "(0, inf)", "[1, 6]"
};

inline std::string OptionRange::Text() const {
  auto num = [](double x) {
    if (std::isinf(x)) return std::string(x < 0 ? "-inf" : "inf");
    nlohmann::json j = x;
    if (x == std::floor(x) && std::abs(x) < 1e15) j = static_cast<long long>(x);
    return j.dump();
  };
  const bool open_lo = lo_open || std::isinf(lo), open_hi = hi_open || std::isinf(hi);
  return std::string(open_lo ? "(" : "[") + num(lo) + ", " + num(hi) + (open_hi ? ")" : "]");
}

enum class OptionKind { kNumber, kInteger, kBool, kText };

template <class T>
class OptionTable {
 public:
  struct Field {
    std::string name, unit, help;
    OptionKind kind = OptionKind::kNumber;
    OptionRange range;
    std::function<nlohmann::json(const T&)> get;
    // Sets from JSON; returns "" or what is wrong with the value.
    std::function<std::string(T&, const nlohmann::json&)> set;
  };

  // A double member (accessor: a generic lambda returning a reference to it, e.g.
  // [](auto& o) -> auto& { return o.detector.min_area_px; }).
  template <class Access>
  OptionTable& Number(std::string name, Access access, std::string unit, OptionRange range,
                      std::string help) {
    Field f{std::move(name), std::move(unit), std::move(help), OptionKind::kNumber, range, {}, {}};
    f.get = [access](const T& t) { return nlohmann::json(static_cast<double>(access(t))); };
    f.set = [access](T& t, const nlohmann::json& v) -> std::string {
      if (!v.is_number()) return "must be a number";
      access(t) = v.get<double>();
      return "";
    };
    fields_.push_back(std::move(f));
    return *this;
  }
  template <class Access>
  OptionTable& Integer(std::string name, Access access, std::string unit, OptionRange range,
                       std::string help) {
    Field f{std::move(name), std::move(unit), std::move(help), OptionKind::kInteger, range, {}, {}};
    f.get = [access](const T& t) { return nlohmann::json(access(t)); };
    f.set = [access](T& t, const nlohmann::json& v) -> std::string {
      if (!v.is_number_integer()) return "must be an integer";
      const long long x = v.get<long long>();
      if (x < std::numeric_limits<int>::min() || x > std::numeric_limits<int>::max())
        return "is out of range";
      access(t) = static_cast<int>(x);
      return "";
    };
    fields_.push_back(std::move(f));
    return *this;
  }
  template <class Access>
  OptionTable& Bool(std::string name, Access access, std::string help) {
    Field f{std::move(name), "", std::move(help), OptionKind::kBool, {}, {}, {}};
    f.get = [access](const T& t) { return nlohmann::json(static_cast<bool>(access(t))); };
    f.set = [access](T& t, const nlohmann::json& v) -> std::string {
      if (!v.is_boolean()) return "must be true or false";
      access(t) = v.get<bool>();
      return "";
    };
    fields_.push_back(std::move(f));
    return *this;
  }
  // A field stored as text (an enum's name, a colour): `to_text` and `from_text` convert;
  // from_text returns "" or what is wrong.
  OptionTable& Text(std::string name, std::function<std::string(const T&)> to_text,
                    std::function<std::string(T&, const std::string&)> from_text,
                    std::string help) {
    Field f{std::move(name), "", std::move(help), OptionKind::kText, {}, {}, {}};
    f.get = [to_text](const T& t) { return nlohmann::json(to_text(t)); };
    f.set = [from_text](T& t, const nlohmann::json& v) -> std::string {
      if (!v.is_string()) return "must be a string";
      return from_text(t, v.get<std::string>());
    };
    fields_.push_back(std::move(f));
    return *this;
  }
  // Every field of `sub` under "<prefix>.", reached through `access` (a generic lambda
  // returning a reference to the nested struct).
  template <class S, class Access>
  OptionTable& Include(const std::string& prefix, const OptionTable<S>& sub, Access access) {
    for (const auto& sf : sub.fields()) {
      Field f{prefix + "." + sf.name, sf.unit, sf.help, sf.kind, sf.range, {}, {}};
      auto get = sf.get;
      auto set = sf.set;
      f.get = [get, access](const T& t) { return get(access(t)); };
      f.set = [set, access](T& t, const nlohmann::json& v) { return set(access(t), v); };
      fields_.push_back(std::move(f));
    }
    return *this;
  }

  const std::vector<Field>& fields() const { return fields_; }
  const Field* Find(const std::string& name) const {
    for (const Field& f : fields_)
      if (f.name == name) return &f;
    return nullptr;
  }

  // Every field, nested by its dotted name.
  nlohmann::json ToJson(const T& t) const {
    nlohmann::json j = nlohmann::json::object();
    for (const Field& f : fields_) j[nlohmann::json::json_pointer(Pointer(f.name))] = f.get(t);
    return j;
  }
  // Fields present in `j` are set (missing ones keep `t`'s values; unknown keys are ignored,
  // for files written by later versions); then the ranges are checked. InputError names
  // `context` and the field.
  void FromJson(const nlohmann::json& j, T* t, const std::string& context) const {
    if (!j.is_object()) throw InputError(context + ": must be an object");
    for (const Field& f : fields_) {
      const nlohmann::json::json_pointer p(Pointer(f.name));
      if (!j.contains(p)) continue;
      const std::string err = f.set(*t, j.at(p));
      if (!err.empty()) throw InputError(context + ": field '" + f.name + "' " + err);
    }
    std::string why;
    if (!CheckRanges(*t, &why)) throw InputError(context + ": " + why);
  }
  // The single-field part of Check(): every number within its range.
  bool CheckRanges(const T& t, std::string* why) const {
    for (const Field& f : fields_) {
      if (f.kind != OptionKind::kNumber && f.kind != OptionKind::kInteger) continue;
      const double v = f.get(t).template get<double>();
      if (!f.range.Contains(v)) {
        if (why)
          *why = f.name + " must be in " + f.range.Text() + (f.unit.empty() ? "" : " " + f.unit) +
                 ", got " + f.get(t).dump();
        return false;
      }
    }
    return true;
  }
  // "name=value" from the command line: the value is read as JSON where it parses (numbers,
  // true/false), else as text. InputError names `option` and the field.
  void SetFromText(T* t, const std::string& assignment, const std::string& option) const {
    const size_t eq = assignment.find('=');
    if (eq == std::string::npos || eq == 0)
      throw InputError(option + ": expected name=value, got '" + assignment.substr(0, 80) + "'");
    const std::string name = assignment.substr(0, eq), text = assignment.substr(eq + 1);
    const Field* f = Find(name);
    if (!f)
      throw InputError(option + ": no setting '" + name.substr(0, 80) +
                       "' (mirrorcap settings lists them)");
    nlohmann::json v;
    if (f->kind == OptionKind::kText) {
      v = text;
    } else {
      v = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
      if (v.is_discarded())
        throw InputError(option + ": " + name + ": '" + text.substr(0, 80) + "' is not a value");
    }
    const std::string err = f->set(*t, v);
    if (!err.empty()) throw InputError(option + ": " + name + " " + err);
    std::string why;
    if (!CheckRanges(*t, &why)) throw InputError(option + ": " + why);
  }
  // One line per field: name, default (from a default-constructed T), unit, range, help.
  std::string Describe() const {
    const T defaults{};
    std::string out;
    for (const Field& f : fields_) {
      std::string line = "  " + f.name + " = " + f.get(defaults).dump();
      if (!f.unit.empty()) line += " " + f.unit;
      if (f.kind == OptionKind::kNumber || f.kind == OptionKind::kInteger)
        line += "  " + f.range.Text();
      if (line.size() < 52) line.resize(52, ' ');
      out += line + "  " + f.help + "\n";
    }
    return out;
  }

 private:
  static std::string Pointer(const std::string& dotted) {
    std::string p = "/";
    for (char c : dotted) p += c == '.' ? '/' : c;
    return p;
  }
  std::vector<Field> fields_;
};

}  // namespace mirrorcap
