#include "mirrorcap/ui/main_window.h"

#include <atomic>
#include <filesystem>
#include <memory>
#include <thread>

#include <QAction>
#include <QActionGroup>
#include <QApplication>
#include <QCheckBox>
#include <QCloseEvent>
#include <QComboBox>
#include <QCoreApplication>
#include <QDialog>
#include <QDialogButtonBox>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QHeaderView>
#include <QInputDialog>
#include <QLabel>
#include <QLineEdit>
#include <QListView>
#include <QListWidget>
#include <QMenuBar>
#include <QMessageBox>
#include <QPalette>
#include <QProgressBar>
#include <QProgressDialog>
#include <QPushButton>
#include <QSettings>
#include <QSpinBox>
#include <QSplitter>
#include <QStackedWidget>
#include <QStandardPaths>
#include <QStatusBar>
#include <QStyleFactory>
#include <QTableView>
#include <QTimer>
#include <QToolBar>
#include <QVBoxLayout>

#include "mirrorcap/jobs/track_job.h"
#include "mirrorcap/ui/calibrate_panel.h"
#include "mirrorcap/ui/review_panel.h"
#ifdef MIRRORCAP_UI_HAS_LIVE
#include "mirrorcap/ui/capture_panel.h"
#endif
#include "mirrorcap/ui/details_panel.h"
#include "mirrorcap/ui/export_panel.h"
#include "mirrorcap/ui/layout_panel.h"
#include "mirrorcap/ui/new_session_dialog.h"
#include "mirrorcap/ui/presenter.h"
#include "mirrorcap/ui/shortcuts.h"
#include "mirrorcap/ui/widgets.h"

namespace fs = std::filesystem;

namespace mirrorcap::ui {

namespace {
constexpr int kMaxRecent = 8;
QString Q(const std::string& s) { return QString::fromStdString(s); }
std::string S(const QString& s) { return s.toStdString(); }

// The bundled example take (fixtures/data/face), beside the build folder or in the source tree.
QString ExampleTake() {
  const QStringList candidates = {
      QCoreApplication::applicationDirPath() + "/../fixtures/data/face",
#ifdef MIRRORCAP_SOURCE_DIR
      QStringLiteral(MIRRORCAP_SOURCE_DIR "/fixtures/data/face"),
#endif
  };
  for (const QString& c : candidates)
    if (QFileInfo(c + "/layout.json").exists()) return QDir(c).absolutePath();
  return {};
}
}  // namespace

void ApplyTheme() {
  QApplication::setStyle(QStyleFactory::create("Fusion"));
  QPalette p;
  const QColor window(45, 47, 52), base(32, 34, 38), text(226, 228, 232), mid(70, 73, 80);
  p.setColor(QPalette::Window, window);
  p.setColor(QPalette::WindowText, text);
  p.setColor(QPalette::Base, base);
  p.setColor(QPalette::AlternateBase, QColor(38, 40, 45));
  p.setColor(QPalette::ToolTipBase, QColor(20, 20, 22));
  p.setColor(QPalette::ToolTipText, text);
  p.setColor(QPalette::Text, text);
  p.setColor(QPalette::Button, QColor(55, 58, 64));
  p.setColor(QPalette::ButtonText, text);
  p.setColor(QPalette::BrightText, Qt::red);
  p.setColor(QPalette::Highlight, QColor(61, 143, 214));
  p.setColor(QPalette::HighlightedText, Qt::white);
  p.setColor(QPalette::Mid, mid);
  p.setColor(QPalette::PlaceholderText, QColor(130, 132, 138));
  p.setColor(QPalette::Disabled, QPalette::Text, QColor(120, 122, 128));
  p.setColor(QPalette::Disabled, QPalette::ButtonText, QColor(120, 122, 128));
  p.setColor(QPalette::Disabled, QPalette::WindowText, QColor(120, 122, 128));
  QApplication::setPalette(p);
}

struct MainWindow::TrackRun {
  std::shared_ptr<JobContext> context = std::make_shared<JobContext>();
  std::thread worker;
  std::atomic<bool> done{false};
  std::string error;  // set by the worker before `done`
  QString session, what;
  QProgressDialog* progress = nullptr;
  QTimer* poll = nullptr;
};

MainWindow::MainWindow(QWidget* parent) : QMainWindow(parent) {
  presenter_ = new SessionPresenter(this);
  stack_ = new QStackedWidget(this);
  setCentralWidget(stack_);
  BuildStartPage();
  BuildWorkspace();
  details_ = new DetailsPanel(presenter_, stack_);
  stack_->addWidget(details_);
  layout_ = new LayoutPanel(presenter_, stack_);
  stack_->addWidget(layout_);
  export_ = new ExportPanel(presenter_, stack_);
  stack_->addWidget(export_);
  review_ = new ReviewPanel(presenter_, stack_);
  stack_->addWidget(review_);
  // A point or a plot clicked in the 3D review: correct it there.
  connect(review_, &ReviewPanel::jumpRequested, this, [this](int frame, const QString& marker) {
    presenter_->SetFrame(frame);
    if (!marker.isEmpty()) presenter_->Select(marker.toStdString());
    SetMode(Mode::kCorrect);
  });
  calibrate_ = new CalibratePanel(stack_);
  stack_->addWidget(calibrate_);
  connect(calibrate_, &CalibratePanel::calibrationFinished, this, [this](const QString& error) {
    if (!error.isEmpty()) return;
    last_rig_ = calibrate_->written_rig();
    statusBar()->showMessage(tr("rig written: %1 (offered for the next new session)").arg(last_rig_), 12000);
  });
#ifdef MIRRORCAP_UI_HAS_LIVE
  capture_ = new CapturePanel(stack_);
  stack_->addWidget(capture_);
  // A finished take goes on to tracking: the new-session dialog, as `mirrorcap gui <take>`.
  connect(capture_, &CapturePanel::takeRecorded, this, [this](const QString& take) {
    statusBar()->showMessage(tr("take recorded: %1").arg(take), 12000);
    StartNewSession(take);
  });
#endif
  BuildActions();
  status_ = new QLabel(this);
  statusBar()->addPermanentWidget(status_);
  statusBar()->setSizeGripEnabled(false);

  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] {
    // Panes follow the layout's views.
    auto* row = static_cast<QHBoxLayout*>(pane_row_->layout());
    for (ViewPane* p : panes_) delete p;
    panes_.clear();
    for (int v = 0; v < int(presenter_->layout().views.size()); ++v) {
      auto* pane = new ViewPane(presenter_, v, pane_row_);
      pane->SetUnmirrored(unmirrored_);
      row->addWidget(pane, 1);
      panes_.push_back(pane);
    }
    // Every column as wide as its content (the label column had stretched to nothing once the
    // residual column came: "..." instead of the labels, seen in the screenshots).
    table_->horizontalHeader()->setSectionResizeMode(QHeaderView::ResizeToContents);
    table_->horizontalHeader()->setStretchLastSection(false);
    UpdateModeActions();
    SetMode(Mode::kCorrect);
    UpdateTitle();
    UpdateStatus();
  });
  connect(presenter_, &SessionPresenter::frameChanged, this, [this] {
    UpdateTitle();
    UpdateStatus();
  });
  connect(presenter_, &SessionPresenter::tracksChanged, this, [this] {
    UpdateStatus();
    if (presenter_->IsOpen())
      history_->scrollTo(history_->model()->index(
          int(presenter_->session()->model().undo_stack().size()) - 1, 0));
  });
  connect(presenter_, &SessionPresenter::selectionChanged, this, [this] {
    SyncTableSelection();
    UpdateStatus();
  });
  connect(presenter_, &SessionPresenter::activeViewChanged, this, [this] { UpdateStatus(); });
  connect(presenter_, &SessionPresenter::statusMessage, this,
          [this](const QString& m) { statusBar()->showMessage(m, 8000); });
  connect(presenter_, &SessionPresenter::errorOccurred, this,
          [this](const QString& m) { statusBar()->showMessage(QStringLiteral("⚠ ") + m, 12000); });
  connect(presenter_, &SessionPresenter::retrackStarted, this, [this] {
    progress_->setRange(0, 0);
    progress_->setValue(0);
    cancel_->setEnabled(true);
    job_label_->setText(tr("re-tracking ..."));
  });
  connect(presenter_, &SessionPresenter::retrackProgress, this, [this](int done, int total) {
    progress_->setRange(0, std::max(1, total));
    progress_->setValue(done);
    job_label_->setText(tr("re-tracking: frame %1 of %2").arg(done).arg(total));
  });
  connect(presenter_, &SessionPresenter::retrackFinished, this, [this](const QString& m) {
    cancel_->setEnabled(false);
    progress_->setRange(0, 1);
    progress_->setValue(1);
    job_label_->setText(m);
    timeline_->lane()->update();
  });
  UpdateTitle();
  QSettings settings;
  if (!restoreGeometry(settings.value("window/geometry").toByteArray())) resize(1600, 960);
}

MainWindow::~MainWindow() {
  if (track_) {  // a closing window drops an unfinished track job (the job writes nothing then)
    track_->context->Cancel();
    track_->worker.join();
  }
  // Closed while the window is whole: the presenter is a child, and ~QWidget would delete it
  // after MainWindow's part is gone, when its sessionClosed and the table model's reset still
  // reach MainWindow's handlers (UBSan: a member call on a QWidget).
  presenter_->Close();
}

void MainWindow::BuildStartPage() {
  start_page_ = new QWidget(stack_);
  auto* outer = new QVBoxLayout(start_page_);
  auto* column = new QWidget(start_page_);
  column->setMaximumWidth(560);
  auto* v = new QVBoxLayout(column);
  auto* title = new QLabel(tr("MirrorCap"), column);
  QFont tf = title->font();
  tf.setPointSizeF(tf.pointSizeF() * 2.4);
  tf.setBold(true);
  title->setFont(tf);
  auto* sub = new QLabel(tr("Marker correction for mirror-rig facial capture.\n"
                            "Open a session folder written by `mirrorcap track`."),
                         column);
  sub->setStyleSheet("color: #a8abb2");
  auto* open = new QPushButton(tr("Open session ..."), column);
  auto* example = new QPushButton(tr("Open bundled example"), column);
  example->setToolTip(tr("Tracks the bundled 12-frame face take into a session of its own "
                         "(once) and opens it"));
  open->setMinimumHeight(34);
  example->setMinimumHeight(34);
  connect(open, &QPushButton::clicked, this, [this] { OpenDialog(); });
  connect(example, &QPushButton::clicked, this, [this] { OpenExample(); });
  auto* buttons = new QHBoxLayout;
  buttons->addWidget(open);
  buttons->addWidget(example);
  recent_ = new QListWidget(column);
  recent_->setMinimumHeight(180);
  connect(recent_, &QListWidget::itemActivated, this,
          [this](QListWidgetItem* item) { OpenSession(item->data(Qt::UserRole).toString()); });
  v->addWidget(title);
  v->addWidget(sub);
  v->addSpacing(16);
  v->addLayout(buttons);
  v->addSpacing(16);
  v->addWidget(new QLabel(tr("Recent sessions (double-click to open)"), column));
  v->addWidget(recent_);
  outer->addStretch(1);
  outer->addWidget(column, 0, Qt::AlignHCenter);
  outer->addStretch(2);
  stack_->addWidget(start_page_);
  RefreshRecent();
}

void MainWindow::BuildWorkspace() {
  workspace_ = new QWidget(stack_);
  auto* v = new QVBoxLayout(workspace_);
  v->setContentsMargins(4, 4, 4, 0);
  v->setSpacing(4);
  auto* split = new QSplitter(Qt::Horizontal, workspace_);

  auto* left = new QWidget(split);
  auto* lv = new QVBoxLayout(left);
  lv->setContentsMargins(0, 0, 0, 0);
  lv->setSpacing(2);
  pane_row_ = new QWidget(left);
  auto* row = new QHBoxLayout(pane_row_);
  row->setContentsMargins(0, 0, 0, 0);
  row->setSpacing(4);
  lv->addWidget(pane_row_, 1);
  lv->addWidget(new LegendWidget(left));

  auto* side = new QSplitter(Qt::Vertical, split);
  auto* markers = new QGroupBox(tr("Markers at this frame"), side);
  auto* mv = new QVBoxLayout(markers);
  mv->setContentsMargins(4, 4, 4, 4);
  marker_model_ = new MarkerTableModel(presenter_, this);
  table_ = new QTableView(markers);
  table_->setModel(marker_model_);
  table_->setSelectionBehavior(QAbstractItemView::SelectRows);
  table_->setSelectionMode(QAbstractItemView::SingleSelection);
  table_->setFocusPolicy(Qt::NoFocus);  // keys belong to the window's shortcuts
  table_->verticalHeader()->hide();
  table_->verticalHeader()->setDefaultSectionSize(table_->fontMetrics().height() + 6);
  table_->setAlternatingRowColors(true);
  table_->setEditTriggers(QAbstractItemView::NoEditTriggers);
  mv->addWidget(table_);
  connect(table_->selectionModel(), &QItemSelectionModel::currentRowChanged, this,
          [this](const QModelIndex& current) {
            if (current.isValid()) presenter_->Select(marker_model_->MarkerOf(current.row()));
          });
  connect(marker_model_, &QAbstractItemModel::modelReset, this, [this] { SyncTableSelection(); });

  auto* history = new QGroupBox(tr("History (undo / redo)"), side);
  auto* hv = new QVBoxLayout(history);
  hv->setContentsMargins(4, 4, 4, 4);
  history_model_ = new HistoryModel(presenter_, this);
  history_ = new QListView(history);
  history_->setModel(history_model_);
  history_->setFocusPolicy(Qt::NoFocus);
  history_->setSelectionMode(QAbstractItemView::NoSelection);
  history_->setToolTip(tr("Every correction is one step, saved as it is made. "
                          "Greyed: undone, Ctrl+Shift+Z brings it back"));
  hv->addWidget(history_);

  auto* job = new QGroupBox(tr("Re-track"), side);
  auto* jv = new QVBoxLayout(job);
  jv->setContentsMargins(6, 4, 6, 6);
  job_label_ = new QLabel(tr("T forward, Shift+T backward from this frame"), job);
  job_label_->setWordWrap(true);
  // Room for a three-line result: at 1366x768 the splitter clipped it otherwise (screenshots).
  job_label_->setMinimumHeight(job_label_->fontMetrics().lineSpacing() * 3 + 4);
  progress_ = new QProgressBar(job);
  progress_->setRange(0, 1);
  progress_->setValue(0);
  progress_->setTextVisible(true);
  cancel_ = new QPushButton(tr("Cancel"), job);
  cancel_->setEnabled(false);
  cancel_->setFocusPolicy(Qt::NoFocus);
  connect(cancel_, &QPushButton::clicked, presenter_, &SessionPresenter::CancelRetrack);
  auto* jr = new QHBoxLayout;
  jr->addWidget(progress_, 1);
  jr->addWidget(cancel_);
  jv->addWidget(job_label_);
  jv->addLayout(jr);
  side->addWidget(markers);
  side->addWidget(history);
  side->addWidget(job);
  side->setStretchFactor(0, 3);
  side->setStretchFactor(1, 2);
  side->setStretchFactor(2, 0);

  split->addWidget(left);
  split->addWidget(side);
  split->setStretchFactor(0, 1);
  split->setStretchFactor(1, 0);
  split->setSizes({1300, 430});
  side->setMinimumWidth(300);

  timeline_ = new TimelineWidget(presenter_, workspace_);
  v->addWidget(split, 1);
  v->addWidget(timeline_);
  help_ = new HelpOverlay(workspace_);
  stack_->addWidget(workspace_);
}

void MainWindow::BuildActions() {
  const std::map<std::string, std::function<void()>> handlers = {
      {"next_frame", [this] { presenter_->SetFrame(presenter_->frame() + 1); }},
      {"prev_frame", [this] { presenter_->SetFrame(presenter_->frame() - 1); }},
      {"first_frame", [this] { presenter_->SetFrame(presenter_->FirstFrame()); }},
      {"last_frame", [this] { presenter_->SetFrame(presenter_->LastFrame()); }},
      {"forward_10", [this] { presenter_->SetFrame(presenter_->frame() + 10); }},
      {"back_10", [this] { presenter_->SetFrame(presenter_->frame() - 10); }},
      {"next_flagged",
       [this] {
         const int f = presenter_->NextFlaggedFrame(+1);
         if (f >= 0) presenter_->SetFrame(f);
         else statusBar()->showMessage(tr("no flagged observation after this frame"), 5000);
       }},
      {"prev_flagged",
       [this] {
         const int f = presenter_->NextFlaggedFrame(-1);
         if (f >= 0) presenter_->SetFrame(f);
         else statusBar()->showMessage(tr("no flagged observation before this frame"), 5000);
       }},
      {"next_marker",
       [this] {
         if (!presenter_->SelectNextWithPosition(+1))
           statusBar()->showMessage(tr("no marker with a position in this view"), 5000);
       }},
      {"prev_marker",
       [this] {
         if (!presenter_->SelectNextWithPosition(-1))
           statusBar()->showMessage(tr("no marker with a position in this view"), 5000);
       }},
      {"view_1", [this] { presenter_->SetActiveView(0); }},
      {"view_2", [this] { presenter_->SetActiveView(1); }},
      {"view_3", [this] { presenter_->SetActiveView(2); }},
      {"nudge_left", [this] { Nudge(-1, 0); }},
      {"nudge_right", [this] { Nudge(1, 0); }},
      {"nudge_up", [this] { Nudge(0, -1); }},
      {"nudge_down", [this] { Nudge(0, 1); }},
      {"fine_left", [this] { Nudge(-0.1, 0); }},
      {"fine_right", [this] { Nudge(0.1, 0); }},
      {"fine_up", [this] { Nudge(0, -0.1); }},
      {"fine_down", [this] { Nudge(0, 0.1); }},
      {"accept", [this] { presenter_->Accept(presenter_->active_view(), presenter_->selected()); }},
      {"place_predicted",
       [this] {
         const int v = presenter_->active_view();
         const auto pred = presenter_->PredictedPosition(v, presenter_->selected());
         if (!pred) {
           statusBar()->showMessage(tr("no prediction: place the marker in two other views first"), 6000);
           return;
         }
         if (presenter_->At(v, presenter_->selected()))
           presenter_->Move(v, presenter_->selected(), QPointF(pred->x, pred->y));
         else
           presenter_->Add(v, presenter_->selected(), QPointF(pred->x, pred->y), false);
       }},
      {"delete",
       [this] { presenter_->Delete(presenter_->active_view(), presenter_->selected(), false); }},
      {"delete_track",
       [this] { presenter_->Delete(presenter_->active_view(), presenter_->selected(), true); }},
      {"occlude", [this] { presenter_->Occlude(presenter_->active_view(), presenter_->selected()); }},
      {"relabel", [this] { RelabelDialog(); }},
      {"merge", [this] { MergeDialog(); }},
      {"swap", [this] { SwapDialog(); }},
      {"fill", [this] { FillDialog(); }},
      {"undo", [this] { presenter_->Undo(); }},
      {"redo", [this] { presenter_->Redo(); }},
      {"retrack_forward", [this] { presenter_->StartRetrack(+1, false); }},
      {"retrack_backward", [this] { presenter_->StartRetrack(-1, false); }},
      {"retrack_selected", [this] { presenter_->StartRetrack(+1, true); }},
      {"cancel",
       [this] {
         if (help_->isVisible()) help_->hide();
         else presenter_->CancelRetrack();
       }},
      {"unmirror", [this] { SetUnmirrored(!unmirrored_); }},
      {"reset_zoom",
       [this] {
         for (ViewPane* p : panes_) p->ResetZoom();
       }},
      {"help",
       [this] {
         if (help_->isVisible()) {
           help_->hide();
           return;
         }
         help_->setGeometry(workspace_->rect());
         help_->raise();
         help_->show();
       }},
      {"mode_correct", [this] { SetMode(Mode::kCorrect); }},
      {"mode_details", [this] { SetMode(Mode::kDetails); }},
      {"mode_layout", [this] { SetMode(Mode::kLayout); }},
      {"mode_export", [this] { SetMode(Mode::kExport); }},
      {"mode_calibrate", [this] { SetMode(Mode::kCalibrate); }},
      {"mode_review", [this] { SetMode(Mode::kReview); }},
      {"mode_capture", [this] { SetMode(Mode::kCapture); }},
      {"compute_details",
       [this] {
         if (mode_ == Mode::kDetails) details_->Compute();
       }},
      {"confidence_overlay",
       [this] {
         if (mode_ == Mode::kDetails) details_->SetConfidenceOverlay(!details_->confidence_overlay());
       }},
      {"open", [this] { OpenDialog(); }},
      {"quit", [this] { close(); }},
  };
  // Actions that need a selected marker say so instead of failing quietly.
  const std::set<std::string> need_selection = {
      "nudge_left", "nudge_right", "nudge_up", "nudge_down", "fine_left", "fine_right",
      "fine_up", "fine_down", "accept", "place_predicted", "delete", "delete_track",
      "occlude", "relabel", "merge", "swap"};
  // Actions that work without a session.
  const std::set<std::string> no_session_needed = {"open",           "quit",
                                                   "help",           "cancel",
                                                   "mode_correct",   "mode_calibrate",
                                                   "mode_capture",   "mode_layout"};

  std::map<std::string, QMenu*> menus;
  const std::map<std::string, QString> menu_of = {
      {"Session", tr("&File")}, {"Frames", tr("&Navigate")}, {"Selection", tr("&Navigate")},
      {"Correct", tr("&Edit")}, {"Track", tr("&Track")},     {"View", tr("&View")},
      {"Mode", tr("&Mode")}};
  for (const QString& name :
       {tr("&File"), tr("&Edit"), tr("&Navigate"), tr("&Track"), tr("&View"), tr("&Mode")})
    menus[S(name)] = menuBar()->addMenu(name);

  for (const ShortcutSpec& spec : ShortcutTable()) {
    auto* a = new QAction(Q(spec.text), this);
    QList<QKeySequence> keys;
    for (const std::string& k : spec.keys) keys << QKeySequence(Q(k));
    a->setShortcuts(keys);
    a->setShortcutContext(Qt::WindowShortcut);
    a->setObjectName(Q(spec.id));
    const auto it = handlers.find(spec.id);
    const std::function<void()> fn = it == handlers.end() ? std::function<void()>() : it->second;
    const bool selection = need_selection.count(spec.id) > 0;
    const bool session = no_session_needed.count(spec.id) == 0;
    connect(a, &QAction::triggered, this, [this, fn, selection, session] {
      if (session && !presenter_->IsOpen()) return;
      if (selection && presenter_->selected().empty()) {
        statusBar()->showMessage(tr("select a marker first (Tab, or click one)"), 5000);
        return;
      }
      if (fn) fn();
    });
    addAction(a);  // shortcuts work whichever widget has focus
    actions_[spec.id] = a;
    action_group_[spec.id] = spec.group;
    const auto m = menu_of.find(spec.group);
    if (m != menu_of.end()) menus[S(m->second)]->addAction(a);
  }
  actions_["unmirror"]->setCheckable(true);
  // The mode bar: one checkable button per mode, the current one down.
  mode_bar_ = new QToolBar(tr("Mode"), this);
  mode_bar_->setObjectName("mode_bar");
  mode_bar_->setMovable(false);
  mode_bar_->setToolButtonStyle(Qt::ToolButtonTextOnly);
  auto* modes = new QActionGroup(this);
  // Short button texts (the menu keeps the long ones): the long ones crowded the menu bar.
  // In the order of the operator's day.
  const std::pair<const char*, QString> mode_buttons[] = {{"mode_capture", tr("Capture")},
                                                          {"mode_calibrate", tr("Calibrate")},
                                                          {"mode_correct", tr("Correct")},
                                                          {"mode_review", tr("3D")},
                                                          {"mode_details", tr("Details")},
                                                          {"mode_layout", tr("Layout")},
                                                          {"mode_export", tr("Export")}};
  for (const auto& [id, button] : mode_buttons) {
    QAction* a = actions_[id];
    a->setCheckable(true);
    a->setIconText(button);
    modes->addAction(a);
    mode_bar_->addAction(a);
  }
  actions_["mode_correct"]->setChecked(true);
  menuBar()->setCornerWidget(mode_bar_, Qt::TopRightCorner);  // no row of its own
  UpdateModeActions();
  // File menu extras.
  QMenu* file = menus[S(tr("&File"))];
  auto* example = new QAction(tr("Open bundled example"), this);
  connect(example, &QAction::triggered, this, [this] { OpenExample(); });
  file->insertAction(actions_["quit"], example);
  file->insertSeparator(actions_["quit"]);
  auto* close_session = new QAction(tr("Close session"), this);
  connect(close_session, &QAction::triggered, this, [this] {
    presenter_->Close();
    RefreshRecent();
    SetMode(Mode::kCorrect);  // the start page
    UpdateModeActions();
  });
  file->insertAction(actions_["quit"], close_session);
}

void MainWindow::UpdateModeActions() {
  for (const char* id : {"mode_review", "mode_details", "mode_export"})
    actions_[id]->setEnabled(presenter_->IsOpen());
  actions_["mode_capture"]->setEnabled(capture_ != nullptr);
  if (!capture_) actions_["mode_capture"]->setToolTip(tr("capture needs the live module (V4L2, libcamera)"));
}

bool MainWindow::SetMode(Mode mode) {
  // The layout editor works on a take opened in it too (the step before tracking).
  const bool needs_session =
      mode == Mode::kDetails || mode == Mode::kExport || mode == Mode::kReview;
  if (needs_session && !presenter_->IsOpen()) return false;
  if (mode == Mode::kCapture && !capture_) return false;
  mode_ = mode;
  QWidget* page = mode == Mode::kExport      ? static_cast<QWidget*>(export_)
                  : mode == Mode::kDetails   ? static_cast<QWidget*>(details_)
                  : mode == Mode::kLayout    ? static_cast<QWidget*>(layout_)
                  : mode == Mode::kCalibrate ? static_cast<QWidget*>(calibrate_)
                  : mode == Mode::kReview    ? static_cast<QWidget*>(review_)
                  : mode == Mode::kCapture   ? static_cast<QWidget*>(capture_)
                  : presenter_->IsOpen()     ? workspace_
                                             : start_page_;
  stack_->setCurrentWidget(page);
  actions_[mode == Mode::kExport      ? "mode_export"
           : mode == Mode::kDetails   ? "mode_details"
           : mode == Mode::kLayout    ? "mode_layout"
           : mode == Mode::kCalibrate ? "mode_calibrate"
           : mode == Mode::kReview    ? "mode_review"
           : mode == Mode::kCapture   ? "mode_capture"
                                      : "mode_correct"]
      ->setChecked(true);
  // The workspace's single keys belong to the workspace: typing in a form elsewhere must not
  // move markers. Frame navigation and the session/view/mode actions stay.
  const bool workspace = mode == Mode::kCorrect;
  for (const auto& [id, group] : action_group_)
    if (group == "Correct" || group == "Selection" || group == "Track")
      actions_[id]->setEnabled(workspace || id == "cancel");
  if (help_->isVisible() && !workspace) help_->hide();
  if (!workspace) page->setFocus();
  if (mode == Mode::kReview) review_->Entered();  // brings a stale result up to date
  UpdateTitle();
  return true;
}

void MainWindow::Trigger(const std::string& id) {
  if (QAction* a = action(id)) a->trigger();
}

QAction* MainWindow::action(const std::string& id) const {
  const auto it = actions_.find(id);
  return it == actions_.end() ? nullptr : it->second;
}

void MainWindow::Nudge(double dx, double dy) {
  const int v = presenter_->active_view();
  const Observation* o = presenter_->At(v, presenter_->selected());
  if (!o || !HasPosition(o->status)) {
    statusBar()->showMessage(tr("the selected marker has no position in this view"), 5000);
    return;
  }
  // Arrows move on screen: an un-mirrored mirror view is flipped left-right.
  if (unmirrored_ && presenter_->layout().views[v].mirror) dx = -dx;
  presenter_->Move(v, presenter_->selected(), QPointF(o->u_px + dx, o->v_px + dy));
}

void MainWindow::SetUnmirrored(bool unmirrored) {
  unmirrored_ = unmirrored;
  for (ViewPane* p : panes_) p->SetUnmirrored(unmirrored);
  if (QAction* a = action("unmirror")) a->setChecked(unmirrored);
}

bool MainWindow::OpenSession(const QString& dir, bool quiet) {
  QString error;
  if (!presenter_->Open(dir, &error)) {
    if (quiet)
      statusBar()->showMessage(QStringLiteral("⚠ ") + error);
    else
      QMessageBox::warning(this, tr("Cannot open the session"), error);
    return false;
  }
  AddRecent(QDir(dir).absolutePath());
  const int flagged = presenter_->FlaggedTotal();
  statusBar()->showMessage(
      tr("opened %1: %2 markers, frames %3..%4, %5 observations flagged for review (N jumps to "
         "the next)")
          .arg(presenter_->SessionName())
          .arg(presenter_->labels().size())
          .arg(presenter_->FirstFrame())
          .arg(presenter_->LastFrame())
          .arg(flagged),
      15000);
  return true;
}

void MainWindow::OpenDialog() {
  const QString dir = QFileDialog::getExistingDirectory(this, tr("Open a session folder"));
  if (!dir.isEmpty()) OpenSession(dir);
}

void MainWindow::OpenExample() {
  const QString take = ExampleTake();
  if (take.isEmpty()) {
    QMessageBox::warning(this, tr("No bundled example"),
                         tr("fixtures/data/face was not found beside this program."));
    return;
  }
  const QString dir =
      QStandardPaths::writableLocation(QStandardPaths::AppLocalDataLocation) + "/example-session";
  if (QFileInfo(dir + "/session.json").exists()) {  // tracked before: keep its corrections
    OpenSession(dir);
    return;
  }
  QDir().mkpath(QFileInfo(dir).absolutePath());
  StartTrackJob(take, take + "/layout.json", take + "/rig_truth.json", dir, tr("the bundled example"));
}

bool MainWindow::OpenPath(const QString& path, bool quiet) {
  const QFileInfo info(path);
  if (info.isDir() && QFileInfo::exists(path + "/session.json")) return OpenSession(path, quiet);
  if (info.exists()) return StartNewSession(path) != nullptr;
  const QString error = tr("%1 does not exist").arg(path);
  if (quiet) statusBar()->showMessage(QStringLiteral("⚠ ") + error);
  else QMessageBox::warning(this, tr("Cannot open"), error);
  return false;
}

NewSessionDialog* MainWindow::StartNewSession(const QString& take) {
  auto* d = new NewSessionDialog(take, this);
  d->setAttribute(Qt::WA_DeleteOnClose);
  // No rig beside the take: the one just calibrated is the likely one.
  if (d->rig_edit()->text().isEmpty() && !last_rig_.isEmpty()) d->rig_edit()->setText(last_rig_);
  connect(d, &QDialog::accepted, this, [this, d] {
    StartTrackJob(d->take(), d->layout(), d->rig(), d->session(), QFileInfo(d->take()).fileName());
  });
  d->open();  // window-modal, returns at once: the event loop (and tests) keep running
  return d;
}

QProgressDialog* MainWindow::track_progress() const { return track_ ? track_->progress : nullptr; }

void MainWindow::CancelTrackJob() {
  if (track_) track_->context->Cancel();
}

bool MainWindow::StartTrackJob(const QString& input, const QString& layout, const QString& rig,
                               const QString& session, const QString& what) {
  if (track_) {
    statusBar()->showMessage(tr("⚠ a track job is running"), 8000);
    return false;
  }
  TrackJobOptions options;
  options.input = S(input);
  options.layout = S(layout);
  options.rig = S(rig);
  options.session = S(session);
  std::string why;
  if (!options.Check(&why)) {
    QMessageBox::warning(this, tr("Cannot track %1").arg(what), Q(why));
    return false;
  }
  track_ = std::make_unique<TrackRun>();
  TrackRun* run = track_.get();
  run->session = session;
  run->what = what;
  run->progress = new QProgressDialog(tr("Tracking %1 ...").arg(what), tr("Cancel"), 0, 0, this);
  run->progress->setObjectName("track_progress");
  run->progress->setWindowModality(Qt::WindowModal);
  run->progress->setMinimumDuration(0);
  run->progress->setAutoReset(false);
  run->progress->setAutoClose(false);
  run->progress->setMinimumWidth(420);
  connect(run->progress, &QProgressDialog::canceled, this, [run] { run->context->Cancel(); });
  run->worker = std::thread([options, run] {
    try {
      const TrackJobSummary s = RunTrackJob(options, *run->context);
      if (!s.IsUsable()) run->error = s.message.empty() ? std::string("cancelled") : s.message;
    } catch (const std::exception& e) {
      run->error = e.what();
    }
    run->done.store(true);
  });
  // The worker only sets flags; the GUI thread polls them (no Qt object crosses threads).
  run->poll = new QTimer(this);
  connect(run->poll, &QTimer::timeout, this, [this, run] {
    const JobProgress p = run->context->Snapshot();
    run->progress->setLabelText(tr("Tracking %1: %2").arg(run->what, Q(p.stage)));
    run->progress->setMaximum(std::max(0, p.total));
    run->progress->setValue(std::max(0, p.done));
    if (run->done.load()) OnTrackJobDone();
  });
  run->poll->start(50);
  run->progress->show();
  return true;
}

void MainWindow::OnTrackJobDone() {
  std::unique_ptr<TrackRun> run = std::move(track_);
  run->worker.join();
  run->poll->stop();
  run->poll->deleteLater();
  run->progress->hide();
  run->progress->deleteLater();
  const QString error = Q(run->error);
  if (!error.isEmpty()) {
    if (run->context->cancelled())
      statusBar()->showMessage(tr("tracking %1 cancelled: nothing written").arg(run->what), 10000);
    else
      QMessageBox::warning(this, tr("%1 could not be tracked").arg(run->what), error);
    Q_EMIT trackJobFinished(error);
    return;
  }
  OpenSession(run->session);
  Q_EMIT trackJobFinished(QString());
}

void MainWindow::AddRecent(const QString& dir) {
  QSettings settings;
  QStringList recent = settings.value("recent").toStringList();
  recent.removeAll(dir);
  recent.prepend(dir);
  while (recent.size() > kMaxRecent) recent.removeLast();
  settings.setValue("recent", recent);
  RefreshRecent();
}

void MainWindow::RefreshRecent() {
  recent_->clear();
  QSettings settings;
  for (const QString& dir : settings.value("recent").toStringList()) {
    if (!QFileInfo(dir + "/session.json").exists()) continue;
    auto* item = new QListWidgetItem(QFileInfo(dir).fileName() + "    " + dir, recent_);
    item->setData(Qt::UserRole, dir);
  }
  if (recent_->count() == 0) {
    auto* item = new QListWidgetItem(tr("(none yet)"), recent_);
    item->setFlags(Qt::NoItemFlags);
  }
}

void MainWindow::UpdateTitle() {
  const QString mode = mode_ == Mode::kExport      ? tr(" — export")
                       : mode_ == Mode::kDetails   ? tr(" — expression details")
                       : mode_ == Mode::kLayout    ? tr(" — layout")
                       : mode_ == Mode::kCalibrate ? tr(" — calibration")
                       : mode_ == Mode::kReview    ? tr(" — 3D review")
                       : mode_ == Mode::kCapture   ? tr(" — capture")
                                                   : QString();
  if (!presenter_->IsOpen()) {
    setWindowTitle(tr("MirrorCap%1").arg(mode));
    return;
  }
  setWindowTitle(tr("%1 — frame %2%3 — MirrorCap")
                     .arg(presenter_->SessionName())
                     .arg(presenter_->frame())
                     .arg(mode));
}

void MainWindow::UpdateStatus() {
  if (!presenter_->IsOpen()) {
    status_->clear();
    return;
  }
  const std::string& sel = presenter_->selected();
  const int v = presenter_->active_view();
  QString text = tr("active view: %1").arg(Q(presenter_->layout().views[v].name));
  if (!sel.empty()) {
    text += tr("   selected: %1").arg(Q(sel));
    const Observation* o = presenter_->At(v, sel);
    if (o && HasPosition(o->status))
      text += QStringLiteral(" (%1, %2 px, %3)")
                  .arg(o->u_px, 0, 'f', 2)
                  .arg(o->v_px, 0, 'f', 2)
                  .arg(QString::fromUtf8(TrackStatusName(o->status)));
    else
      text += o ? QStringLiteral(" (%1)").arg(QString::fromUtf8(TrackStatusName(o->status)))
                : tr(" (not in this view: click to place)");
  }
  status_->setText(text + "   ");
}

void MainWindow::SyncTableSelection() {
  const int row = marker_model_->RowOf(presenter_->selected());
  const QSignalBlocker block(table_->selectionModel());
  if (row < 0) {
    table_->selectionModel()->clearSelection();
    table_->selectionModel()->setCurrentIndex(QModelIndex(), QItemSelectionModel::Clear);
  } else {
    const QModelIndex index = marker_model_->index(row, 0);
    table_->selectionModel()->setCurrentIndex(
        index, QItemSelectionModel::ClearAndSelect | QItemSelectionModel::Rows);
    table_->scrollTo(index);
  }
  table_->viewport()->update();
}

QStringList MainWindow::OtherMarkers() const {
  QStringList out;
  for (const std::string& l : presenter_->labels())
    if (l != presenter_->selected()) out << Q(l);
  return out;
}

bool MainWindow::RelabelSelected(const QString& to) {
  return presenter_->Relabel(presenter_->selected(), S(to.trimmed()));
}

bool MainWindow::MergeIntoSelected(const QString& absorbed, bool active_view_only) {
  return presenter_->Merge(presenter_->selected(), S(absorbed),
                           active_view_only ? presenter_->active_view() : -1);
}

bool MainWindow::SwapSelected(const QString& other, int from, int to) {
  return presenter_->Swap(presenter_->active_view(), presenter_->selected(), S(other), from, to);
}

bool MainWindow::Fill(bool spline, int max_gap, bool selected_only) {
  return presenter_->FillGaps(spline ? GapFill::kSpline : GapFill::kLinear, max_gap, -1,
                              selected_only ? presenter_->selected() : std::string());
}

// The correction dialogs open window-modal and return at once (QDialog::open): the answer
// arrives through accepted(), the dialog deletes itself when closed, and tests find it by its
// object name and fill it like a person would.
namespace {
QDialog* NewDialog(QWidget* parent, const char* name, const QString& title) {
  auto* d = new QDialog(parent);
  d->setObjectName(name);
  d->setAttribute(Qt::WA_DeleteOnClose);
  d->setWindowTitle(title);
  return d;
}
QDialogButtonBox* OkCancel(QDialog* d) {
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Ok | QDialogButtonBox::Cancel, d);
  QObject::connect(buttons, &QDialogButtonBox::accepted, d, &QDialog::accept);
  QObject::connect(buttons, &QDialogButtonBox::rejected, d, &QDialog::reject);
  return buttons;
}
}  // namespace

void MainWindow::RelabelDialog() {
  auto* d = new QInputDialog(this);
  d->setObjectName("relabel_dialog");
  d->setAttribute(Qt::WA_DeleteOnClose);
  d->setWindowTitle(tr("Relabel"));
  d->setLabelText(tr("New label for %1 (in every view and frame):").arg(Q(presenter_->selected())));
  d->setTextValue(Q(presenter_->selected()));
  connect(d, &QInputDialog::textValueSelected, this, [this](const QString& to) {
    if (!to.trimmed().isEmpty()) RelabelSelected(to);
  });
  d->open();
}

void MainWindow::MergeDialog() {
  QDialog* d = NewDialog(this, "merge_dialog", tr("Merge into %1").arg(Q(presenter_->selected())));
  auto* form = new QFormLayout(d);
  auto* marker = new QComboBox(d);
  marker->setObjectName("marker");
  marker->addItems(OtherMarkers());
  auto* scope = new QComboBox(d);
  scope->setObjectName("scope");
  scope->addItems({tr("every view"), tr("the active view only")});
  form->addRow(tr("absorb marker"), marker);
  form->addRow(tr("in"), scope);
  form->addRow(OkCancel(d));
  connect(d, &QDialog::accepted, this, [this, marker, scope] {
    MergeIntoSelected(marker->currentText(), scope->currentIndex() == 1);
  });
  d->open();
}

void MainWindow::SwapDialog() {
  QDialog* d = NewDialog(this, "swap_dialog",
                         tr("Swap %1 in %2")
                             .arg(Q(presenter_->selected()),
                                  Q(presenter_->layout().views[presenter_->active_view()].name)));
  auto* form = new QFormLayout(d);
  auto* marker = new QComboBox(d);
  marker->setObjectName("marker");
  marker->addItems(OtherMarkers());
  auto* from = new QSpinBox(d);
  from->setObjectName("from");
  auto* to = new QSpinBox(d);
  to->setObjectName("to");
  for (QSpinBox* s : {from, to}) s->setRange(presenter_->FirstFrame(), presenter_->LastFrame());
  from->setValue(presenter_->frame());
  to->setValue(presenter_->LastFrame());
  form->addRow(tr("with marker"), marker);
  form->addRow(tr("from frame"), from);
  form->addRow(tr("to frame"), to);
  form->addRow(OkCancel(d));
  connect(d, &QDialog::accepted, this, [this, marker, from, to] {
    SwapSelected(marker->currentText(), from->value(), to->value());
  });
  d->open();
}

void MainWindow::FillDialog() {
  QDialog* d = NewDialog(this, "fill_dialog", tr("Fill gaps"));
  auto* form = new QFormLayout(d);
  auto* method = new QComboBox(d);
  method->setObjectName("method");
  method->addItems({tr("linear"), tr("spline (cubic Hermite)")});
  auto* gap = new QSpinBox(d);
  gap->setObjectName("max_gap");
  gap->setRange(1, 1000);
  gap->setValue(10);
  auto* scope = new QComboBox(d);
  scope->setObjectName("scope");
  scope->addItem(tr("every marker"));
  if (!presenter_->selected().empty()) scope->addItem(tr("only %1").arg(Q(presenter_->selected())));
  form->addRow(tr("method"), method);
  form->addRow(tr("longest gap, frames"), gap);
  form->addRow(tr("markers"), scope);
  form->addRow(OkCancel(d));
  connect(d, &QDialog::accepted, this, [this, method, gap, scope] {
    Fill(method->currentIndex() == 1, gap->value(), scope->currentIndex() == 1);
  });
  d->open();
}

void MainWindow::resizeEvent(QResizeEvent* e) {
  QMainWindow::resizeEvent(e);
  if (help_ && help_->isVisible()) help_->setGeometry(workspace_->rect());
}

void MainWindow::closeEvent(QCloseEvent* e) {
  QSettings settings;
  settings.setValue("window/geometry", saveGeometry());
  presenter_->Close();  // flushes: every derived file written, the journal folded in
  e->accept();
}

}  // namespace mirrorcap::ui
