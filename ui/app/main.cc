// mirrorcap-gui: the operator application (docs/gui.md).
//   mirrorcap-gui [session-dir | video | image-folder]   (a take without a session: the
//                                                        new-session dialog tracks it first)
// Options for scripts (scripts/gui_screenshots.sh) and tests:
//   --size WxH            window size (default: the last one, or 1600x960)
//   --do a,b,...          trigger these actions (shortcut table ids) once the frame is shown
//                         (click:NAME clicks the window's button of that object name;
//                         fill:NAME=TEXT types TEXT into its line edit of that name)
//   --select M            select marker M (in order with the --do actions)
//   --unmirror            mirror views un-mirrored
//   --retrack-delay-ms N  slow re-tracks down (a screenshot of one running)
//   --screenshot FILE     save a PNG of the window after that, and quit
//   --selftest-moves N    make N move edits at frame 0 (printing "ack <i> <marker> <u> <v>" once
//                         each is acknowledged), then keep running (the kill-and-reopen test)

#include <cstdio>

#include <QAbstractButton>
#include <QApplication>
#include <QElapsedTimer>
#include <QLineEdit>
#include <QScreen>
#include <QStringList>
#include <QTimer>

#include "mirrorcap/ui/calibrate_panel.h"
#include "mirrorcap/ui/details_panel.h"
#include "mirrorcap/ui/export_panel.h"
#include "mirrorcap/ui/main_window.h"
#include "mirrorcap/ui/review_panel.h"
#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/widgets.h"

using mirrorcap::ui::MainWindow;

namespace {
void WaitFor(const std::function<bool()>& ready, int ms) {
  QElapsedTimer t;
  t.start();
  while (!ready() && t.elapsed() < ms) QApplication::processEvents(QEventLoop::AllEvents, 20);
}
void Pump(int ms) { WaitFor([] { return false; }, ms); }
}  // namespace

int main(int argc, char** argv) {
  QApplication app(argc, argv);
  QApplication::setOrganizationName("MirrorCap");
  QApplication::setApplicationName("mirrorcap-gui");
  mirrorcap::ui::ApplyTheme();

  QString session, screenshot;
  QStringList actions;
  QSize size;
  bool unmirror = false;
  int delay_ms = 0, selftest_moves = -1;
  const QStringList args = QApplication::arguments();
  for (int i = 1; i < args.size(); ++i) {
    const QString& a = args[i];
    auto next = [&]() -> QString {
      if (i + 1 >= args.size()) {
        std::fprintf(stderr, "mirrorcap-gui: error: %s needs a value\n", qPrintable(a));
        std::exit(2);
      }
      return args[++i];
    };
    if (a == "--screenshot") screenshot = next();
    else if (a == "--do") actions += next().split(',', Qt::SkipEmptyParts);
    else if (a == "--select") actions << "select:" + next();
    else if (a == "--unmirror") unmirror = true;
    else if (a == "--retrack-delay-ms") delay_ms = next().toInt();
    else if (a == "--selftest-moves") selftest_moves = next().toInt();
    else if (a == "--size") {
      const QStringList wh = next().split('x');
      if (wh.size() == 2) size = QSize(wh[0].toInt(), wh[1].toInt());
    } else if (a == "--help" || a == "-h") {
      std::printf("usage: mirrorcap-gui [session-dir | video | image-folder] [--size WxH] [--screenshot FILE] ...\n");
      return 0;
    } else if (a.startsWith("--")) {
      std::fprintf(stderr, "mirrorcap-gui: error: unknown option %s\n", qPrintable(a));
      return 2;
    } else {
      session = a;
    }
  }

  MainWindow window;
  if (size.isValid()) window.resize(size);
  window.show();
  if (!session.isEmpty() && !window.OpenPath(session, !screenshot.isEmpty() || selftest_moves >= 0)) {
    if (selftest_moves >= 0 || !screenshot.isEmpty()) return 2;
  }
  auto* presenter = window.presenter();
  presenter->SetRetrackFrameDelayForTesting(delay_ms);
  if (unmirror) window.SetUnmirrored(true);

  if (selftest_moves >= 0) {
    const auto& labels = presenter->labels();
    int done = 0;
    for (int i = 0; done < selftest_moves && i < int(labels.size()) * 4; ++i) {
      const std::string& m = labels[i % labels.size()];
      const auto* o = presenter->At(0, m);
      if (!o || !mirrorcap::HasPosition(o->status)) continue;
      const double u = o->u_px + 0.25, v = o->v_px - 0.5;
      if (!presenter->Move(0, m, QPointF(u, v))) return 1;
      std::printf("ack %d %s %.4f %.4f\n", done++, m.c_str(), u, v);
      std::fflush(stdout);
    }
    std::printf("all acknowledged\n");
    std::fflush(stdout);
    return app.exec();
  }

  if (!screenshot.isEmpty()) {
    WaitFor([&] { return !presenter->IsOpen() || presenter->image_frame() == presenter->frame(); }, 5000);
    for (const QString& id : actions) {
      if (id.startsWith("select:")) presenter->Select(id.mid(7).toStdString());
      else if (id.startsWith("click:")) {  // a button of the window by its object name
        auto* b = window.findChild<QAbstractButton*>(id.mid(6));
        if (!b) {
          std::fprintf(stderr, "mirrorcap-gui: error: --do: no button '%s'\n", qPrintable(id.mid(6)));
          return 2;
        }
        b->click();
      }
      else if (id.startsWith("fill:") && id.contains('=')) {  // a line edit by its object name
        const QString name = id.mid(5, id.indexOf('=') - 5);
        auto* e = window.findChild<QLineEdit*>(name);
        if (!e) {
          std::fprintf(stderr, "mirrorcap-gui: error: --do: no field '%s'\n", qPrintable(name));
          return 2;
        }
        e->setText(id.mid(id.indexOf('=') + 1));
        Q_EMIT e->editingFinished();
      }
      else if (QAction* a = window.action(id.toStdString())) a->trigger();
      else {
        std::fprintf(stderr, "mirrorcap-gui: error: --do: no action '%s'\n", qPrintable(id));
        return 2;
      }
      Pump(50);
    }
    WaitFor([&] { return !presenter->IsOpen() || presenter->image_frame() == presenter->frame(); }, 5000);
    // Exports and detail computations started by the actions: their result is the picture.
    WaitFor([&] {
      return !window.details_panel()->running() && !window.export_panel()->running() &&
             !window.calibrate_panel()->running() && !window.review_panel()->running();
    }, 60000);
    Pump(delay_ms > 0 ? 700 : 200);
    // A dialog over the window (the new-take dialog) is what the screen shows: grab it.
    QWidget* modal = QApplication::activeModalWidget();
    const bool ok = (modal && modal != &window ? modal->grab() : window.grab()).save(screenshot);
    std::printf("%s %s\n", ok ? "saved" : "could not save", qPrintable(screenshot));
    return ok ? 0 : 1;
  }
  return app.exec();
}
