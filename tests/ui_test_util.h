#pragma once
// What the ui test programs share: the offscreen QApplication and the bundled face take
// tracked once per program into build/test_tmp (then copied per test).

#include <filesystem>
#include <memory>
#include <string>

#include <gtest/gtest.h>

#include <QApplication>
#include <QStandardPaths>
#include <QTest>

#include "mirrorcap/ui/main_window.h"
#include "test_util.h"

namespace mirrorcap::ui_test {

inline QApplication* App() {
  static QApplication* app = [] {
    qputenv("QT_QPA_PLATFORM", "offscreen");
    QStandardPaths::setTestModeEnabled(true);  // recent sessions etc. kept out of ~/.config
    static int argc = 1;
    static char name[] = "ui_test";
    static char* argv[] = {name, nullptr};
    auto* a = new QApplication(argc, argv);
    QApplication::setOrganizationName("MirrorCapTest");
    QApplication::setApplicationName("ui_test");
    mirrorcap::ui::ApplyTheme();
    return a;
  }();
  return app;
}

inline std::filesystem::path FixtureSession() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = test_util::ScratchDir("ui_fixture_session") / "face";
    const std::string src = std::string(MIRRORCAP_SOURCE_DIR) + "/fixtures/data/face";
    const auto r = test_util::Shell(test_util::MirrorcapBinary() + " track --input " + src +
                                    " --layout " + src + "/layout.json --rig " + src +
                                    "/rig_truth.json --session " + d.string() + " --quiet");
    EXPECT_EQ(r.code, 0) << r.out;
    return d;
  }();
  return dir;
}

inline std::filesystem::path FreshSession(const std::string& name) {
  const std::filesystem::path dir = test_util::ScratchDir("ui_" + name) / "take01";
  std::filesystem::copy(FixtureSession(), dir, std::filesystem::copy_options::recursive);
  return dir;
}

// A main window at a fixed size, shown, active and with the session `dir` open in journal
// mode: the set-up every GUI test starts from.
inline void ShowWindowOnSession(std::unique_ptr<ui::MainWindow>* window,
                                const std::filesystem::path& dir) {
  *window = std::make_unique<ui::MainWindow>();
  (*window)->resize(1600, 960);
  (*window)->show();
  ASSERT_TRUE(QTest::qWaitForWindowExposed(window->get()));
  (*window)->activateWindow();
  ASSERT_TRUE((*window)->OpenSession(QString::fromStdString(dir.string()), true));
  QApplication::processEvents();
}

}  // namespace mirrorcap::ui_test
