#pragma once
// Every keyboard shortcut of the operator application, in one declarative table: the main
// window makes one QAction per row, the help overlay (`?`) lists the rows, and a test fails
// when two actions share a key in one context. Thread-safety: constant data, reentrant.

#include <string>
#include <vector>

#include <QString>

namespace mirrorcap::ui {

struct ShortcutSpec {
  std::string id;                 // the action's id (MainWindow::action(id))
  std::string context;            // keys must be unique within a context ("window")
  std::string group;              // heading in the help overlay
  std::string text;               // what it does, for menus and the help overlay
  std::vector<std::string> keys;  // QKeySequence portable text, e.g. "Ctrl+Shift+Z"
};

const std::vector<ShortcutSpec>& ShortcutTable();

// One line per key bound to two actions of one context ("Ctrl+Z: undo, redo in window");
// empty when the table is consistent. Keys are compared in QKeySequence's normal form.
std::vector<QString> ShortcutConflicts(const std::vector<ShortcutSpec>& table);

}  // namespace mirrorcap::ui
