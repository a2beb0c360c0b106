#include "mirrorcap/ui/shortcuts.h"

#include <map>

#include <QKeySequence>

namespace mirrorcap::ui {

const std::vector<ShortcutSpec>& ShortcutTable() {
  // Single keys for what operators do all day (XMALab's lesson); Shift for the reverse.
  static const std::vector<ShortcutSpec> table = {
      {"next_frame", "window", "Frames", "next frame", {"Right"}},
      {"prev_frame", "window", "Frames", "previous frame", {"Left"}},
      {"first_frame", "window", "Frames", "first frame", {"Home"}},
      {"last_frame", "window", "Frames", "last frame", {"End"}},
      {"forward_10", "window", "Frames", "10 frames forward", {"PgDown"}},
      {"back_10", "window", "Frames", "10 frames back", {"PgUp"}},
      {"next_flagged", "window", "Frames", "next frame with a flagged observation", {"N"}},
      {"prev_flagged", "window", "Frames", "previous frame with a flagged observation",
       {"Shift+N"}},
      {"next_marker", "window", "Selection", "next marker in the active view", {"Tab"}},
      {"prev_marker", "window", "Selection", "previous marker in the active view",
       {"Backtab", "Shift+Backtab"}},
      {"view_1", "window", "Selection", "make the 1st view active", {"1"}},
      {"view_2", "window", "Selection", "make the 2nd view active", {"2"}},
      {"view_3", "window", "Selection", "make the 3rd view active", {"3"}},
      {"nudge_left", "window", "Correct", "move the selected marker 1 px left", {"Alt+Left"}},
      {"nudge_right", "window", "Correct", "move 1 px right", {"Alt+Right"}},
      {"nudge_up", "window", "Correct", "move 1 px up", {"Alt+Up"}},
      {"nudge_down", "window", "Correct", "move 1 px down", {"Alt+Down"}},
      {"fine_left", "window", "Correct", "move 0.1 px left", {"Alt+Shift+Left"}},
      {"fine_right", "window", "Correct", "move 0.1 px right", {"Alt+Shift+Right"}},
      {"fine_up", "window", "Correct", "move 0.1 px up", {"Alt+Shift+Up"}},
      {"fine_down", "window", "Correct", "move 0.1 px down", {"Alt+Shift+Down"}},
      {"accept", "window", "Correct", "accept the flagged observation as it is",
       {"Return", "Enter"}},
      {"place_predicted", "window", "Correct", "place at the position predicted by the rig",
       {"P"}},
      {"delete", "window", "Correct", "delete the observation at this frame", {"Del"}},
      {"delete_track", "window", "Correct", "delete the whole track in the active view",
       {"Shift+Del"}},
      {"occlude", "window", "Correct", "mark occluded in the active view", {"O"}},
      {"relabel", "window", "Correct", "relabel the selected marker ...", {"R"}},
      {"merge", "window", "Correct", "merge another marker into the selected ...", {"M"}},
      {"swap", "window", "Correct", "swap with another marker over frames ...", {"S"}},
      {"fill", "window", "Correct", "fill gaps ...", {"F"}},
      {"undo", "window", "Correct", "undo", {"Ctrl+Z"}},
      {"redo", "window", "Correct", "redo", {"Ctrl+Shift+Z", "Ctrl+Y"}},
      {"retrack_forward", "window", "Track", "re-track forward from this frame", {"T"}},
      {"retrack_backward", "window", "Track", "re-track backward from this frame", {"Shift+T"}},
      {"retrack_selected", "window", "Track", "re-track the selected marker forward",
       {"Ctrl+T"}},
      {"cancel", "window", "Track", "cancel the re-track (or close this help)", {"Esc"}},
      {"unmirror", "window", "View", "mirror views un-mirrored / as captured", {"U"}},
      {"reset_zoom", "window", "View", "reset zoom and pan in every view", {"0"}},
      {"help", "window", "View", "this help", {"?", "F1"}},
      {"mode_correct", "window", "Mode", "correction workspace", {"Ctrl+1"}},
      {"mode_details", "window", "Mode", "expression details of this frame", {"Ctrl+2"}},
      {"mode_layout", "window", "Mode", "layout editor (view polygons)", {"Ctrl+3"}},
      {"mode_export", "window", "Mode", "export trajectories, ratio images, normal maps",
       {"Ctrl+4"}},
      {"mode_calibrate", "window", "Mode", "calibration: board take -> rig.json", {"Ctrl+5"}},
      {"mode_capture", "window", "Mode", "capture: camera preview and recording", {"Ctrl+6"}},
      {"mode_review", "window", "Mode", "3D review of the markers and their plots", {"Ctrl+7"}},
      {"compute_details", "window", "Mode", "(details) compute this frame",
       {"Ctrl+Return"}},
      {"confidence_overlay", "window", "Mode", "(details) confidence mask overlay on / off", {"C"}},
      {"open", "window", "Session", "open a session ...", {"Ctrl+O"}},
      {"quit", "window", "Session", "quit", {"Ctrl+Q"}},
  };
  return table;
}

std::vector<QString> ShortcutConflicts(const std::vector<ShortcutSpec>& table) {
  std::map<std::pair<std::string, QString>, std::string> seen;  // (context, key) -> action id
  std::vector<QString> conflicts;
  for (const ShortcutSpec& s : table)
    for (const std::string& key : s.keys) {
      const QString k = QKeySequence(QString::fromStdString(key)).toString(QKeySequence::PortableText);
      auto [it, fresh] = seen.emplace(std::make_pair(s.context, k), s.id);
      if (!fresh && it->second != s.id)
        conflicts.push_back(QStringLiteral("%1: %2, %3 in %4")
                                .arg(k, QString::fromStdString(it->second),
                                     QString::fromStdString(s.id), QString::fromStdString(s.context)));
    }
  return conflicts;
}

}  // namespace mirrorcap::ui
