#include "mirrorcap/tracking/session.h"

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/tracking/marker_color.h"

namespace mirrorcap {

namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kFormat = "mirrorcap-session";
constexpr int kVersion = 1;
constexpr const char* kSessionFile = "session.json";
constexpr const char* kLayoutFile = "layout.json";
constexpr const char* kRigFile = "rig.json";
constexpr const char* kTracksFile = "tracks2d.csv";
constexpr const char* kBaseFile = "tracks2d.base.csv";
constexpr const char* kHistoryFile = "history.json";

// FNV-1a 64: ties history.json to the base it was recorded on (not a security hash).
std::string Digest(const std::string& text) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : text) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open (missing or unreadable)");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

template <typename T>
void GetField(const json& j, const char* name, T* out, const std::string& ctx) {
  if (!j.contains(name)) return;
  const json& v = j[name];
  if constexpr (std::is_same_v<T, bool>) {
    if (!v.is_boolean()) throw InputError(ctx + ": field '" + name + "' must be true or false");
  } else if constexpr (std::is_integral_v<T>) {
    if (!v.is_number_integer()) throw InputError(ctx + ": field '" + name + "' must be an integer");
  } else if constexpr (std::is_floating_point_v<T>) {
    if (!v.is_number()) throw InputError(ctx + ": field '" + name + "' must be a number");
  } else {
    if (!v.is_string()) throw InputError(ctx + ": field '" + name + "' must be a string");
  }
  *out = v.get<T>();
}

json ConfigToJson(const SessionConfig& c, bool has_rig, const std::vector<std::string>& labels) {
  return json{{"format", kFormat},
              {"version", kVersion},
              {"input", c.input},
              {"layout", kLayoutFile},
              {"rig", has_rig ? json(kRigFile) : json(nullptr)},
              {"neutral_frame", c.neutral_frame},
              {"from_frame", c.from_frame},
              {"to_frame", c.to_frame},
              {"marker_color", c.marker_color},
              {"settings", TrackerOptionsToJson(c.tracker)},
              {"labels", labels}};
}

}  // namespace

bool SessionConfig::Check(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (input.empty()) return fail("input: empty (an image folder or a video file)");
  if (neutral_frame < 0) return fail("neutral_frame: negative");
  if (from_frame < 0) return fail("from_frame: negative");
  if (to_frame >= 0 && to_frame < from_frame) return fail("to_frame: before from_frame");
  if (neutral_frame < from_frame || (to_frame >= 0 && neutral_frame > to_frame))
    return fail("neutral_frame: outside from_frame..to_frame");
  try {
    ParseMarkerColor(marker_color, "marker_color");
  } catch (const InputError& e) {
    return fail(e.what());
  }
  std::string w;
  if (!tracker.Check(&w)) return fail("settings: " + w);
  return true;
}

json TrackerOptionsToJson(const TrackerOptions& o) {
  const DetectorOptions& d = o.detector;
  const AssociationOptions& a = o.association;
  return json{
      {"detector",
       {{"color", d.color.ToString()},
        {"min_area_px", d.min_area_px},
        {"max_area_px", d.max_area_px},
        {"min_roundness", d.min_roundness},
        {"min_fill", d.min_fill},
        {"scan_step_px", d.scan_step_px},
        {"border_margin_px", d.border_margin_px},
        {"trusted_roundness", d.trusted_roundness},
        {"centroid", d.centroid == CentroidMethod::kCoverage ? "coverage" : "intensity"},
        {"max_background_scatter", d.max_background_scatter}}},
      {"association",
       {{"epipolar_tol_px", a.epipolar_tol_px},
        {"near_mm", a.near_mm},
        {"far_mm", a.far_mm},
        {"ambiguity_margin_px", a.ambiguity_margin_px},
        {"surface_tol_mm", a.surface_tol_mm}}},
      {"gate_px", o.gate_px},
      {"gate_speed_factor", o.gate_speed_factor},
      {"max_gate_px", o.max_gate_px},
      {"jump_px", o.jump_px},
      {"ambiguity_margin_px", o.ambiguity_margin_px},
      {"max_predicted_frames", o.max_predicted_frames},
      {"optical_flow", o.optical_flow},
      {"flow_window_px", o.flow_window_px},
      {"flow_levels", o.flow_levels},
      {"reacquire_px", o.reacquire_px},
      {"reacquire_rig_px", o.reacquire_rig_px},
      {"consistency_tol_px", o.consistency_tol_px},
      {"max_lost_fraction", o.max_lost_fraction},
      {"sudden_fraction", o.sudden_fraction},
      {"sudden_min_tracks", o.sudden_min_tracks},
      {"entering_depth_tol_mm", o.entering_depth_tol_mm}};
}

TrackerOptions TrackerOptionsFromJson(const json& j, const std::string& ctx) {
  if (!j.is_object()) throw InputError(ctx + ": must be an object");
  TrackerOptions o;
  if (j.contains("detector")) {
    const json& d = j["detector"];
    const std::string dctx = ctx + ".detector";
    if (!d.is_object()) throw InputError(dctx + ": must be an object");
    std::string color = o.detector.color.ToString(), centroid = "coverage";
    GetField(d, "color", &color, dctx);
    o.detector.color = ParseMarkerColor(color, dctx + ".color");
    GetField(d, "min_area_px", &o.detector.min_area_px, dctx);
    GetField(d, "max_area_px", &o.detector.max_area_px, dctx);
    GetField(d, "min_roundness", &o.detector.min_roundness, dctx);
    GetField(d, "min_fill", &o.detector.min_fill, dctx);
    GetField(d, "scan_step_px", &o.detector.scan_step_px, dctx);
    GetField(d, "border_margin_px", &o.detector.border_margin_px, dctx);
    GetField(d, "trusted_roundness", &o.detector.trusted_roundness, dctx);
    GetField(d, "centroid", &centroid, dctx);
    GetField(d, "max_background_scatter", &o.detector.max_background_scatter, dctx);
    if (centroid == "coverage")
      o.detector.centroid = CentroidMethod::kCoverage;
    else if (centroid == "intensity")
      o.detector.centroid = CentroidMethod::kIntensity;
    else
      throw InputError(dctx + ": field 'centroid' must be 'coverage' or 'intensity'");
  }
  if (j.contains("association")) {
    const json& a = j["association"];
    const std::string actx = ctx + ".association";
    if (!a.is_object()) throw InputError(actx + ": must be an object");
    GetField(a, "epipolar_tol_px", &o.association.epipolar_tol_px, actx);
    GetField(a, "near_mm", &o.association.near_mm, actx);
    GetField(a, "far_mm", &o.association.far_mm, actx);
    GetField(a, "ambiguity_margin_px", &o.association.ambiguity_margin_px, actx);
    GetField(a, "surface_tol_mm", &o.association.surface_tol_mm, actx);
  }
  GetField(j, "gate_px", &o.gate_px, ctx);
  GetField(j, "gate_speed_factor", &o.gate_speed_factor, ctx);
  GetField(j, "max_gate_px", &o.max_gate_px, ctx);
  GetField(j, "jump_px", &o.jump_px, ctx);
  GetField(j, "ambiguity_margin_px", &o.ambiguity_margin_px, ctx);
  GetField(j, "max_predicted_frames", &o.max_predicted_frames, ctx);
  GetField(j, "optical_flow", &o.optical_flow, ctx);
  GetField(j, "flow_window_px", &o.flow_window_px, ctx);
  GetField(j, "flow_levels", &o.flow_levels, ctx);
  GetField(j, "reacquire_px", &o.reacquire_px, ctx);
  GetField(j, "reacquire_rig_px", &o.reacquire_rig_px, ctx);
  GetField(j, "consistency_tol_px", &o.consistency_tol_px, ctx);
  GetField(j, "max_lost_fraction", &o.max_lost_fraction, ctx);
  GetField(j, "sudden_fraction", &o.sudden_fraction, ctx);
  GetField(j, "sudden_min_tracks", &o.sudden_min_tracks, ctx);
  GetField(j, "entering_depth_tol_mm", &o.entering_depth_tol_mm, ctx);
  std::string why;
  if (!o.Check(&why)) throw InputError(ctx + ": " + why);
  return o;
}

fs::path SessionData::InputPath() const {
  const fs::path p(config.input);
  return p.is_absolute() ? p : dir / p;
}

SessionData LoadSession(const fs::path& dir) {
  Require(fs::is_directory(dir), dir.string(), "session folder not found");
  SessionData s;
  s.dir = dir;
  const fs::path sp = dir / kSessionFile;
  Require(fs::exists(sp), sp.string(), "missing (not a tracking session; run mirrorcap track)");
  const json j = ReadJsonFile(sp);
  const std::string ctx = sp.string();
  Require(j.is_object(), ctx, "must be a JSON object");
  Require(j.value("format", std::string()) == kFormat, ctx,
          std::string("field 'format' must be '") + kFormat + "'");
  Require(j.contains("version") && j["version"].is_number_integer() &&
              j["version"].get<int>() == kVersion,
          ctx, "field 'version' must be " + std::to_string(kVersion));
  Require(j.contains("input") && j["input"].is_string(), ctx,
          "field 'input' missing or not a string");
  SessionConfig& c = s.config;
  c.input = j["input"].get<std::string>();
  GetField(j, "neutral_frame", &c.neutral_frame, ctx);
  GetField(j, "from_frame", &c.from_frame, ctx);
  GetField(j, "to_frame", &c.to_frame, ctx);
  GetField(j, "marker_color", &c.marker_color, ctx);
  if (j.contains("settings")) c.tracker = TrackerOptionsFromJson(j["settings"], ctx + ": settings");
  c.tracker.detector.color = ParseMarkerColor(c.marker_color, ctx + ": marker_color");
  std::string why;
  Require(c.Check(&why), ctx, why);

  std::string layout_name = kLayoutFile;
  GetField(j, "layout", &layout_name, ctx);
  s.layout = LoadLayout(dir / layout_name);
  if (j.contains("rig") && !j["rig"].is_null()) {
    Require(j["rig"].is_string(), ctx, "field 'rig' must be a file name or null");
    s.rig = LoadRig(dir / j["rig"].get<std::string>());
    for (const ViewRegion& v : s.layout.views)
      Require(s.rig->ViewIndex(v.name) >= 0, (dir / j["rig"].get<std::string>()).string(),
              "has no view '" + v.name + "' of the layout");
  }

  // Base + history, checked against each other; tracks2d.csv is derived from them.
  std::vector<std::string> base_labels;
  if (j.contains("labels")) {
    Require(j["labels"].is_array(), ctx, "field 'labels' must be an array");
    for (const json& l : j["labels"]) {
      Require(l.is_string(), ctx, "field 'labels' must hold strings");
      base_labels.push_back(l.get<std::string>());
    }
  }
  const fs::path bp = dir / kBaseFile, hp = dir / kHistoryFile, tp = dir / kTracksFile;
  if (!fs::exists(bp)) {
    // A session written by hand or by another tool: tracks2d.csv alone, no history.
    if (fs::exists(tp)) s.tracks = LoadTracks2D(tp);
    s.labels = base_labels;
  } else {
    const std::string base_text = ReadText(bp);
    Tracks2D tracks = Tracks2DFromCsv(base_text, bp.string());
    std::vector<std::string> labels = base_labels;
    if (fs::exists(hp)) {
      const json h = ReadJsonFile(hp);
      const std::string hctx = hp.string();
      Require(h.is_object() && h.contains("base_digest") && h["base_digest"].is_string(), hctx,
              "field 'base_digest' missing");
      // A digest for another base: the process stopped between writing a new base and its
      // (empty) history; the base is the newer state.
      if (h["base_digest"].get<std::string>() == Digest(base_text)) {
        Require(h.contains("base_labels") && h["base_labels"].is_array(), hctx,
                "field 'base_labels' missing");
        labels.clear();
        for (const json& l : h["base_labels"]) {
          Require(l.is_string(), hctx, "field 'base_labels' must hold strings");
          labels.push_back(l.get<std::string>());
        }
        for (const char* stack : {"undo", "redo"}) {
          Require(h.contains(stack) && h[stack].is_array(), hctx,
                  std::string("field '") + stack + "' missing or not an array");
          auto& out = std::string(stack) == "undo" ? s.undo : s.redo;
          int n = 0;
          for (const json& e : h[stack])
            out.push_back(EditFromJson(e, hctx + ": " + stack + "[" + std::to_string(n++) + "]"));
        }
        for (const Edit& e : s.undo) ApplyEditRows(e, true, &tracks, &labels);
      } else {
        labels.clear();  // the new base's markers (CorrectionModel adds them in order)
      }
    }
    s.tracks = std::move(tracks);
    s.labels = std::move(labels);
    s.recovered = !fs::exists(tp) || ReadText(tp) != Tracks2DToCsv(s.tracks);
  }
  for (const Observation& o : s.tracks.All())
    Require(s.layout.ViewIndex(o.view) >= 0, (dir / kTracksFile).string(),
            "view '" + o.view + "' (frame " + std::to_string(o.frame) + ") is not in the layout");
  return s;
}

Session::~Session() { model_.Unsubscribe(listener_); }

std::unique_ptr<Session> Session::Create(const fs::path& dir, const SessionConfig& config,
                                         const ViewLayout& layout, const Rig* rig) {
  std::string why;
  Require(config.Check(&why), "session " + dir.string(), why);
  Require(ValidateLayout(layout, &why), "session " + dir.string() + ": layout", why);
  std::error_code ec;
  fs::create_directories(dir, ec);
  Require(fs::is_directory(dir), dir.string(), "cannot create the session folder");
  std::unique_ptr<Session> s(new Session());
  s->data_.dir = dir;
  s->data_.config = config;
  s->data_.config.tracker.detector.color = ParseMarkerColor(config.marker_color, "marker_color");
  s->data_.layout = layout;
  if (rig) s->data_.rig = *rig;
  SaveLayout(dir / kLayoutFile, layout);
  if (rig)
    WriteJsonAtomic(dir / kRigFile, RigToJson(*rig));
  else
    fs::remove(dir / kRigFile, ec);
  s->listener_ = s->model_.Subscribe([p = s.get()](const TracksChange& ch) {
    if (ch.cause != TracksChange::Cause::kReset) {
      p->SaveHistory();
      p->SaveCurrent();
    }
  });
  s->SetAutomaticResult(Tracks2D(), {});
  return s;
}

std::unique_ptr<Session> Session::Open(const fs::path& dir) {
  std::unique_ptr<Session> s(new Session());
  s->data_ = LoadSession(dir);
  s->model_.Reset(s->data_.tracks, s->data_.labels);
  s->model_.SetHistory(s->data_.undo, s->data_.redo);
  const fs::path bp = dir / kBaseFile;
  if (fs::exists(bp)) {
    s->base_digest_ = Digest(ReadText(bp));
  } else {
    // No base yet (tracks2d.csv alone): the current tracks become the base.
    const std::string text = Tracks2DToCsv(s->model_.tracks());
    WriteFileAtomic(bp, text);
    s->base_digest_ = Digest(text);
  }
  s->data_.labels = s->model_.labels();
  s->SaveHistory();
  if (s->data_.recovered || !fs::exists(dir / kHistoryFile)) s->SaveCurrent();
  s->listener_ = s->model_.Subscribe([p = s.get()](const TracksChange& ch) {
    if (ch.cause != TracksChange::Cause::kReset) {
      p->SaveHistory();
      p->SaveCurrent();
    }
  });
  return s;
}

void Session::SaveHistory() {
  json undo = json::array(), redo = json::array();
  for (const Edit& e : model_.undo_stack()) undo.push_back(EditToJson(e));
  for (const Edit& e : model_.redo_stack()) redo.push_back(EditToJson(e));
  // Base labels: the current labels with the undo stack rolled back.
  std::vector<std::string> labels = model_.labels();
  const auto& stack = model_.undo_stack();
  for (auto it = stack.rbegin(); it != stack.rend(); ++it)
    if (it->labels_after) labels = *it->labels_before;
  WriteJsonAtomic(data_.dir / kHistoryFile,
                  json{{"version", kVersion},
                       {"base_digest", base_digest_},
                       {"base_labels", labels},
                       {"undo", undo},
                       {"redo", redo}});
}

void Session::SaveCurrent() {
  SaveTracks2D(data_.dir / kTracksFile, model_.tracks());
  data_.labels = model_.labels();
  WriteJsonAtomic(data_.dir / kSessionFile,
                  ConfigToJson(data_.config, data_.rig.has_value(), model_.labels()));
}

void Session::SetAutomaticResult(const Tracks2D& tracks, const std::vector<std::string>& labels) {
  model_.Reset(tracks, labels);
  const std::string text = Tracks2DToCsv(model_.tracks());
  // Order: base, then its (empty) history, then the derived files. A stop between the first
  // two leaves a history whose digest does not match, which LoadSession ignores.
  WriteFileAtomic(data_.dir / kBaseFile, text);
  base_digest_ = Digest(text);
  SaveHistory();
  SaveCurrent();
}

void Session::SetConfig(const SessionConfig& config) {
  std::string why;
  Require(config.Check(&why), "session " + data_.dir.string(), why);
  data_.config = config;
  data_.config.tracker.detector.color = ParseMarkerColor(config.marker_color, "marker_color");
  SaveCurrent();
}

void Session::SaveAll() {
  SaveLayout(data_.dir / kLayoutFile, data_.layout);
  if (data_.rig) WriteJsonAtomic(data_.dir / kRigFile, RigToJson(*data_.rig));
  SaveHistory();
  SaveCurrent();
}

}  // namespace mirrorcap
