#include "mirrorcap/ui/new_session_dialog.h"

#include <QDialogButtonBox>
#include <QDir>
#include <QFileDialog>
#include <QFileInfo>
#include <QFormLayout>
#include <QHBoxLayout>
#include <QLabel>
#include <QLineEdit>
#include <QPushButton>
#include <QVBoxLayout>

namespace mirrorcap::ui {

TakeNeighbours FindBesideTake(const QString& take) {
  const QFileInfo info(take);
  // An image folder holds its layout (as fixtures/data/face does) or has it beside it.
  QStringList dirs;
  if (info.isDir()) dirs << info.absoluteFilePath();
  dirs << info.absolutePath();
  TakeNeighbours found;
  for (const QString& d : dirs) {
    const QDir dir(d);
    if (found.layout.isEmpty() && dir.exists("layout.json")) found.layout = dir.filePath("layout.json");
    if (found.rig.isEmpty()) {
      if (dir.exists("rig.json")) {
        found.rig = dir.filePath("rig.json");
      } else {  // rig_truth.json, rig_calibrated.json ...: the first, by name
        const QStringList rigs = dir.entryList({"rig*.json"}, QDir::Files, QDir::Name);
        if (!rigs.isEmpty()) found.rig = dir.filePath(rigs.first());
      }
    }
  }
  return found;
}

QString DefaultSessionDir(const QString& take) {
  const QFileInfo info(take);
  const QString base = info.absolutePath() + "/" +
                       (info.isDir() ? info.fileName() : info.completeBaseName()) + "-session";
  QString dir = base;
  for (int i = 2; QFileInfo::exists(dir); ++i) dir = base + "-" + QString::number(i);
  return dir;
}

namespace {
QWidget* Row(QLineEdit* edit, QPushButton* browse, QWidget* parent) {
  auto* w = new QWidget(parent);
  auto* h = new QHBoxLayout(w);
  h->setContentsMargins(0, 0, 0, 0);
  h->addWidget(edit, 1);
  h->addWidget(browse);
  return w;
}
}  // namespace

NewSessionDialog::NewSessionDialog(const QString& take, QWidget* parent)
    : QDialog(parent), take_(QFileInfo(take).absoluteFilePath()) {
  setObjectName("new_session_dialog");
  setWindowTitle(tr("Track a new take"));
  setMinimumWidth(640);
  const TakeNeighbours found = FindBesideTake(take_);
  auto* v = new QVBoxLayout(this);
  auto* intro = new QLabel(
      tr("<b>%1</b> has no session yet. MirrorCap tracks it (as <tt>mirrorcap track</tt> "
         "does) into a session folder and opens it.")
          .arg(take_.toHtmlEscaped()),
      this);
  intro->setWordWrap(true);
  v->addWidget(intro);
  auto* form = new QFormLayout;
  layout_ = new QLineEdit(found.layout, this);
  layout_->setObjectName("layout");
  layout_->setPlaceholderText(tr("layout.json: where the front view and the mirrors are"));
  rig_ = new QLineEdit(found.rig, this);
  rig_->setObjectName("rig");
  rig_->setPlaceholderText(tr("optional: rig.json from mirrorcap calibrate"));
  session_ = new QLineEdit(DefaultSessionDir(take_), this);
  session_->setObjectName("session");
  auto browse = [this](const QString& text) {
    auto* b = new QPushButton(text, this);
    b->setAutoDefault(false);
    return b;
  };
  QPushButton* layout_browse = browse(tr("Browse ..."));
  QPushButton* rig_browse = browse(tr("Browse ..."));
  QPushButton* session_browse = browse(tr("Choose ..."));
  connect(layout_browse, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getOpenFileName(this, tr("The take's layout"), QFileInfo(take_).absolutePath(),
                                                   tr("Layout (*.json)"));
    if (!f.isEmpty()) layout_->setText(f);
  });
  connect(rig_browse, &QPushButton::clicked, this, [this] {
    const QString f = QFileDialog::getOpenFileName(this, tr("The calibrated rig"), QFileInfo(take_).absolutePath(),
                                                   tr("Rig (*.json)"));
    if (!f.isEmpty()) rig_->setText(f);
  });
  connect(session_browse, &QPushButton::clicked, this, [this] {
    const QString d = QFileDialog::getExistingDirectory(this, tr("Folder for the new session"),
                                                        QFileInfo(take_).absolutePath());
    if (!d.isEmpty()) session_->setText(d + "/" + QFileInfo(DefaultSessionDir(take_)).fileName());
  });
  form->addRow(tr("layout"), Row(layout_, layout_browse, this));
  form->addRow(tr("rig"), Row(rig_, rig_browse, this));
  form->addRow(tr("new session folder"), Row(session_, session_browse, this));
  v->addLayout(form);
  QStringList offered;
  if (!found.layout.isEmpty()) offered << QFileInfo(found.layout).fileName();
  if (!found.rig.isEmpty()) offered << QFileInfo(found.rig).fileName();
  auto* note = new QLabel(offered.isEmpty() ? tr("No layout.json or rig.json beside the take: choose them.")
                                            : tr("Found beside the take: %1").arg(offered.join(", ")),
                          this);
  note->setStyleSheet("color: #a8abb2");
  v->addWidget(note);
  problem_ = new QLabel(this);
  problem_->setStyleSheet("color: #ef5350");
  problem_->setWordWrap(true);
  v->addWidget(problem_);
  auto* buttons = new QDialogButtonBox(QDialogButtonBox::Ok | QDialogButtonBox::Cancel, this);
  ok_ = buttons->button(QDialogButtonBox::Ok);
  ok_->setText(tr("Track"));
  v->addWidget(buttons);
  connect(buttons, &QDialogButtonBox::accepted, this, &QDialog::accept);
  connect(buttons, &QDialogButtonBox::rejected, this, &QDialog::reject);
  for (QLineEdit* e : {layout_, rig_, session_})
    connect(e, &QLineEdit::textChanged, this, [this] { Validate(); });
  Validate();
}

QString NewSessionDialog::layout() const { return layout_->text().trimmed(); }
QString NewSessionDialog::rig() const { return rig_->text().trimmed(); }
QString NewSessionDialog::session() const { return session_->text().trimmed(); }

void NewSessionDialog::Validate() {
  // What a person can be told before the job runs; the job checks the rest (docs/jobs.md).
  QString why;
  if (layout().isEmpty()) why = tr("choose the layout");
  else if (!QFileInfo(layout()).isFile()) why = tr("the layout %1 does not exist").arg(layout());
  else if (!rig().isEmpty() && !QFileInfo(rig()).isFile()) why = tr("the rig %1 does not exist").arg(rig());
  else if (session().isEmpty()) why = tr("choose the folder for the new session");
  else if (QFileInfo(session()).exists() && !QFileInfo(session() + "/session.json").exists())
    why = tr("%1 exists and is not a session: choose a new folder").arg(session());
  problem_->setText(why);
  ok_->setEnabled(why.isEmpty());
}

}  // namespace mirrorcap::ui
