#pragma once
// The dialog for a take that has no session yet (`mirrorcap gui <video | image-folder>`): it
// asks for the layout and the rig (file dialogs), offers the layout.json / rig.json found
// beside the take, and for the session folder to write (default beside the take). The main
// window runs the track job (jobs/track_job.h, as `mirrorcap track` does) with these answers.
// Thread-safety: GUI thread only.

#include <QDialog>
#include <QString>

class QLabel;
class QLineEdit;
class QPushButton;

namespace mirrorcap::ui {

// The layout.json and rig file found beside a take: in an image folder or beside it, beside
// a video. Empty strings where none is found.
struct TakeNeighbours {
  QString layout, rig;
};
TakeNeighbours FindBesideTake(const QString& take);
// A session folder name beside the take that does not exist yet: <take>-session, -2, ...
QString DefaultSessionDir(const QString& take);

class NewSessionDialog : public QDialog {
  Q_OBJECT
 public:
  NewSessionDialog(const QString& take, QWidget* parent = nullptr);
  QString take() const { return take_; }
  QString layout() const;
  QString rig() const;  // empty: views tracked independently
  QString session() const;
  // The fields (tests fill them like a person would).
  QLineEdit* layout_edit() const { return layout_; }
  QLineEdit* rig_edit() const { return rig_; }
  QLineEdit* session_edit() const { return session_; }
  QPushButton* ok_button() const { return ok_; }

 private:
  void Validate();
  QString take_;
  QLineEdit* layout_;
  QLineEdit* rig_;
  QLineEdit* session_;
  QLabel* problem_;
  QPushButton* ok_;
};

}  // namespace mirrorcap::ui
