// `mirrorcap correct`: the operator's corrections from the command line (a contract,
// docs/corrections.md). Each verb is one undo step, saved exactly as the GUI saves it (the
// session's edit journal, then every file):
//   mirrorcap correct --session <dir> move --frame F --view V --marker M --to U,V
//   ... add | delete | relabel | merge | swap | occlude | accept | fill | retrack | undo |
//   redo | history
// Positions are full-image px. Bad marker, view or frame: exit 2, one line naming it, and the
// session is unchanged.

#include <cmath>
#include <cstdio>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "commands.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/jobs/review.h"
#include "mirrorcap/jobs/track_job.h"
#include "mirrorcap/tracking/session.h"
#include "progress.h"

namespace mirrorcap::cli {

namespace {

struct CorrectArgs {
  std::string session;
  int frame = -1;
  std::string view, marker, to, at, keep, absorb, markers, frames, method = "linear",
                                                                   direction;
  bool all_frames = false;
  int max_gap = 10, to_frame = -1;
};

cv::Point2d ParsePoint(const std::string& text, const std::string& option) {
  double u = 0, v = 0;
  char extra = 0;
  Require(std::sscanf(text.c_str(), "%lf,%lf%c", &u, &v, &extra) == 2 && std::isfinite(u) &&
              std::isfinite(v),
          option, "expected U,V in full-image px (e.g. 412.5,230.25), got '" +
                      text.substr(0, 64) + "'");
  return {u, v};
}

std::vector<std::string> ParseList(const std::string& text, const std::string& option) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= text.size()) {
    const size_t comma = text.find(',', start);
    const std::string item = text.substr(start, comma == std::string::npos ? std::string::npos
                                                                          : comma - start);
    Require(!item.empty(), option, "empty name in '" + text.substr(0, 64) + "'");
    out.push_back(item);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

std::pair<int, int> ParseFrameSpan(const std::string& text, const std::string& option) {
  int a = 0, b = 0;
  char extra = 0;
  if (std::sscanf(text.c_str(), "%d-%d%c", &a, &b, &extra) == 2 && a >= 0 && b >= a) return {a, b};
  if (std::sscanf(text.c_str(), "%d%c", &a, &extra) == 1 && a >= 0) return {a, a};
  throw InputError(option + ": expected F1-F2 (frame indices, F1 <= F2), got '" +
                   text.substr(0, 64) + "'");
}

void Report(const Edit& e) {
  if (e.empty()) {
    std::printf("nothing changed\n");
    return;
  }
  std::printf("done: %s (%zu observations changed)\n", e.description.c_str(), e.changes.size());
}

void PrintHistory(const Session& s) {
  const auto& undo = s.model().undo_stack();
  const auto& redo = s.model().redo_stack();
  std::printf("history: %zu edits to undo, %zu to redo\n", undo.size(), redo.size());
  for (size_t i = 0; i < undo.size(); ++i)
    std::printf("%4zu  %-8s %s\n", i + 1, EditKindName(undo[i].kind), undo[i].description.c_str());
  for (size_t i = redo.size(); i-- > 0;)
    std::printf("redo  %-8s %s\n", EditKindName(redo[i].kind), redo[i].description.c_str());
}

using Verb = std::function<void(Session&, const CorrectArgs&)>;

// Opens the session (journal mode, as the GUI does), runs the verb, flushes every file.
void RunVerb(const CorrectArgs& a, const Verb& verb) {
  auto session = Session::Open(a.session, SessionSaveMode::kJournal);
  verb(*session, a);
  session->Flush();
}

void Retrack(Session& s, const CorrectArgs& a) {
  CheckFrame(s, a.frame);
  RetrackJobOptions o;
  o.frame = a.frame;
  Require(a.direction == "forward" || a.direction == "backward", "--direction",
          "must be forward or backward, got '" + a.direction.substr(0, 32) + "'");
  o.direction = a.direction == "forward" ? 1 : -1;
  if (a.to_frame >= 0) {
    CheckFrame(s, a.to_frame, "--to");
    o.limit_frame = a.to_frame;
  }
  if (!a.markers.empty()) {
    o.markers = ParseList(a.markers, "--markers");
    for (const std::string& m : o.markers) CheckMarker(s, m);
  }
  const SessionData data = LoadSession(s.dir());
  JobContext ctx;
  AttachProgress(ctx);
  const RetrackJobSummary sum = RunRetrackJob(data, s.model().tracks(), o, ctx);
  s.model().Apply(sum.edit);
  std::printf("re-track: %s (%s)\n", JobTerminationName(sum.termination), sum.message.c_str());
  Report(sum.edit);
}

void AddCorrectCommand(CLI::App& app, Runner& run) {
  auto a = std::make_shared<CorrectArgs>();
  CLI::App* cmd = app.add_subcommand(
      "correct", "Correct a session's 2D tracks: one verb, one undo step (docs/corrections.md)");
  cmd->add_option("--session", a->session, "Session folder (from mirrorcap track)")->required();
  cmd->require_subcommand(1);

  auto verb = [&](const char* name, const char* help, Verb fn) {
    CLI::App* v = cmd->add_subcommand(name, help);
    v->callback([a, fn, &run] { run = [a, fn] { RunVerb(*a, fn); }; });
    return v;
  };
  auto frame_view_marker = [a](CLI::App* v) {
    v->add_option("--frame", a->frame, "Frame index")->required();
    v->add_option("--view", a->view, "View name (front, left, right, ...)")->required();
    v->add_option("--marker", a->marker, "Marker label")->required();
  };

  CLI::App* move = verb("move", "Move a marker at one frame (status manual: a keyframe)",
                        [](Session& s, const CorrectArgs& a) {
                          CheckCorrectionTarget(s, a.frame, a.view, a.marker);
                          Report(s.model().Move(a.frame, a.view, a.marker, ParsePoint(a.to, "--to")));
                        });
  frame_view_marker(move);
  move->add_option("--to", a->to, "New position U,V, full-image px")->required();

  CLI::App* add = verb("add", "Add a missing observation (status manual; a new label is a new marker)",
                       [](Session& s, const CorrectArgs& a) {
                         CheckCorrectionTarget(s, a.frame, a.view, a.marker, false);
                         Report(s.model().Add(a.frame, a.view, a.marker, ParsePoint(a.at, "--at")));
                       });
  frame_view_marker(add);
  add->add_option("--at", a->at, "Position U,V, full-image px")->required();

  CLI::App* del = verb("delete", "Delete an observation (or the marker's whole track in the view)",
                       [](Session& s, const CorrectArgs& a) {
                         CheckCorrectionTarget(s, a.frame, a.view, a.marker);
                         Report(s.model().Delete(a.frame, a.view, a.marker, a.all_frames));
                       });
  frame_view_marker(del);
  del->add_flag("--all-frames", a->all_frames, "The whole track in this view");

  CLI::App* relabel = verb("relabel", "Rename a marker everywhere",
                           [](Session& s, const CorrectArgs& a) {
                             CheckMarker(s, a.marker);
                             Report(s.model().Relabel(a.marker, a.to));
                           });
  relabel->add_option("--marker", a->marker, "Marker label")->required();
  relabel->add_option("--to", a->to, "New label (not in use)")->required();

  CLI::App* merge = verb("merge", "Merge one marker's observations into another's",
                         [](Session& s, const CorrectArgs& a) {
                           CheckMarker(s, a.keep);
                           CheckMarker(s, a.absorb);
                           if (!a.view.empty()) CheckView(s, a.view);
                           Report(s.model().Merge(a.keep, a.absorb, a.view));
                         });
  merge->add_option("--keep", a->keep, "Marker that stays")->required();
  merge->add_option("--absorb", a->absorb, "Marker merged into it")->required();
  merge->add_option("--view", a->view, "Only in this view (default: every view)");

  CLI::App* swap = verb("swap", "Swap two markers' identities in a view over a frame range",
                        [](Session& s, const CorrectArgs& a) {
                          CheckView(s, a.view);
                          const auto m = ParseList(a.markers, "--markers");
                          Require(m.size() == 2 && m[0] != m[1], "--markers",
                                  "expected two different markers A,B");
                          CheckMarker(s, m[0]);
                          CheckMarker(s, m[1]);
                          const auto [f1, f2] = ParseFrameSpan(a.frames, "--frames");
                          CheckFrame(s, f1, "--frames");
                          CheckFrame(s, f2, "--frames");
                          Report(s.model().Swap(a.view, m[0], m[1], f1, f2));
                        });
  swap->add_option("--view", a->view, "View name")->required();
  swap->add_option("--markers", a->markers, "The two markers, A,B")->required();
  swap->add_option("--frames", a->frames, "Frame range F1-F2 (inclusive)")->required();

  CLI::App* occlude = verb("occlude", "Mark a marker occluded at one frame",
                           [](Session& s, const CorrectArgs& a) {
                             CheckCorrectionTarget(s, a.frame, a.view, a.marker);
                             Report(s.model().MarkOccluded(a.frame, a.view, a.marker));
                           });
  frame_view_marker(occlude);

  CLI::App* accept = verb("accept", "Accept a flagged observation as it is (status manual)",
                          [](Session& s, const CorrectArgs& a) {
                            CheckCorrectionTarget(s, a.frame, a.view, a.marker);
                            Report(s.model().Accept(a.frame, a.view, a.marker));
                          });
  frame_view_marker(accept);

  CLI::App* fill = verb("fill", "Fill gaps between observed rows (status interpolated)",
                        [](Session& s, const CorrectArgs& a) {
                          Require(a.method == "linear" || a.method == "spline", "--method",
                                  "must be linear or spline, got '" + a.method.substr(0, 32) + "'");
                          Require(a.max_gap >= 1, "--max-gap", "must be >= 1 frame");
                          if (!a.view.empty()) CheckView(s, a.view);
                          if (!a.marker.empty()) CheckMarker(s, a.marker);
                          Report(s.model().FillGaps(
                              a.method == "spline" ? GapFill::kSpline : GapFill::kLinear,
                              a.max_gap, a.view, a.marker));
                        });
  fill->add_option("--method", a->method, "linear or spline")->capture_default_str();
  fill->add_option("--max-gap", a->max_gap, "Longest gap filled, frames")->capture_default_str();
  fill->add_option("--view", a->view, "Only this view (default: all)");
  fill->add_option("--marker", a->marker, "Only this marker (default: all)");

  CLI::App* retrack = verb("retrack", "Re-track from a corrected frame, keeping manual rows", Retrack);
  retrack->add_option("--frame", a->frame, "Corrected frame to restart from")->required();
  retrack->add_option("--direction", a->direction, "forward or backward")->required();
  retrack->add_option("--to", a->to_frame, "Last frame to re-track (default: the session's end)");
  retrack->add_option("--markers", a->markers, "Only these markers, A,B,... (default: all)");

  verb("undo", "Undo the last edit", [](Session& s, const CorrectArgs&) {
    Require(s.model().CanUndo(), "undo", "nothing to undo");
    const std::string d = s.model().undo_stack().back().description;
    s.model().Undo();
    std::printf("undone: %s\n", d.c_str());
  });
  verb("redo", "Redo the last undone edit", [](Session& s, const CorrectArgs&) {
    Require(s.model().CanRedo(), "redo", "nothing to redo");
    const std::string d = s.model().redo_stack().back().description;
    s.model().Redo();
    std::printf("redone: %s\n", d.c_str());
  });
  verb("history", "List the edits (undo stack, oldest first, then the redo stack)",
       [](Session& s, const CorrectArgs&) { PrintHistory(s); });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(45, AddCorrectCommand);

}  // namespace mirrorcap::cli
