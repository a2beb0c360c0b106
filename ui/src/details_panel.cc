#include "mirrorcap/ui/details_panel.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>

#include <QCheckBox>
#include <QDir>
#include <QFormLayout>
#include <QGridLayout>
#include <QGroupBox>
#include <QHBoxLayout>
#include <QLabel>
#include <QProgressBar>
#include <QPushButton>
#include <QSpinBox>
#include <QTemporaryDir>
#include <QVBoxLayout>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/details/details_settings.h"
#include "mirrorcap/details/session_input.h"
#include "mirrorcap/jobs/details_jobs.h"
#include "mirrorcap/ui/image_tile.h"
#include "mirrorcap/ui/job_runner.h"
#include "mirrorcap/ui/presenter.h"
#include "option_form.h"
#include "ui_text.h"

namespace fs = std::filesystem;

namespace mirrorcap::ui {

namespace {

std::string Indexed(const char* pattern, int i) {
  char buf[64];
  std::snprintf(buf, sizeof buf, pattern, i);
  return buf;
}

cv::Mat To8Bit(const cv::Mat& bgr) {
  if (bgr.depth() == CV_8U) return bgr;
  cv::Mat out;
  bgr.convertTo(out, CV_8U, 1.0 / 257.0);
  return out;
}


// Pixels the registration did not trust (confidence < 0.5 inside the mask) tinted magenta.
cv::Mat Overlay(const cv::Mat& bgr8, const cv::Mat& confidence, const cv::Mat& mask) {
  cv::Mat out = bgr8.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      if (!mask.at<uchar>(y, x) || confidence.at<uchar>(y, x) >= 128) continue;
      cv::Vec3b& p = out.at<cv::Vec3b>(y, x);
      p = cv::Vec3b(uchar((p[0] + 255) / 2), uchar(p[1] / 2), uchar((p[2] + 255) / 2));
    }
  return out;
}

constexpr double kRatioDisplayRange = 0.25;  // grey 0 .. 255 = ratio 0.75 .. 1.25
}  // namespace

struct DetailsPanel::Forms {
  OptionForm<RatioJobOptions> details{DetailSettings()};
  QTemporaryDir scratch;  // the job's outputs, read back and then removed
  int runs = 0;
};

DetailsPanel::DetailsPanel(SessionPresenter* presenter, QWidget* parent)
    : QWidget(parent), presenter_(presenter), runner_(new JobRunner(this)),
      forms_(std::make_unique<Forms>()) {
  auto* h = new QHBoxLayout(this);
  h->setContentsMargins(4, 4, 4, 4);
  auto* grid_host = new QWidget(this);
  auto* grid = new QGridLayout(grid_host);
  grid->setContentsMargins(0, 0, 0, 0);
  grid->setSpacing(4);
  const QString titles[4] = {tr("neutral frame"), tr("warped frame (ratio × neutral)"),
                             tr("ratio image (luminance)"), tr("normal map")};
  for (int i = 0; i < 4; ++i) {
    tiles_[i] = new ImageTile(titles[i], grid_host);
    tiles_[i]->setObjectName(QStringLiteral("tile_%1").arg(i));
    grid->addWidget(tiles_[i], i / 2, i % 2);
  }
  h->addWidget(grid_host, 1);

  auto* side = new QWidget(this);
  side->setMinimumWidth(300);
  side->setMaximumWidth(380);
  auto* sv = new QVBoxLayout(side);
  sv->setContentsMargins(4, 0, 0, 0);
  frame_label_ = new QLabel(side);
  frame_label_->setObjectName("details_frame");
  frame_label_->setWordWrap(true);
  sv->addWidget(frame_label_);
  auto* box = new QGroupBox(tr("Settings"), side);
  auto* form = new QFormLayout(box);
  form->setFieldGrowthPolicy(QFormLayout::AllNonFixedFieldsGrow);
  forms_->details.Add(form, "rbf.k_px", tr("RBF k"));
  // rbf.kernel is the plain warp's (the refined warp uses Matern 3/2): the result line names
  // the kernel used, which differed from this box in the first screenshots.
  forms_->details.Add(form, "rbf.kernel", tr("RBF kernel (plain warp)"), {"exp", "matern32"});
  every_ = new QSpinBox(box);
  every_->setObjectName("every");
  every_->setRange(1, 10000);
  every_->setValue(RatioJobOptions{}.every);
  every_->setToolTip(tr("Keyframe spacing, frames (--every): the frame is computed as the "
                        "sequence would be, cosine-interpolated between its keyframes"));
  form->addRow(tr("keyframe step"), every_);
  forms_->details.Add(form, "normal.strength", tr("normal strength"));
  sv->addWidget(box);
  overlay_ = new QCheckBox(tr("confidence mask overlay (magenta: not trusted, refilled)"), side);
  overlay_->setObjectName("confidence_overlay");
  connect(overlay_, &QCheckBox::toggled, this, &DetailsPanel::SetConfidenceOverlay);
  sv->addWidget(overlay_);
  compute_ = new QPushButton(tr("Compute this frame"), side);
  compute_->setObjectName("compute");
  compute_->setMinimumHeight(32);
  connect(compute_, &QPushButton::clicked, this, [this] { Compute(); });
  sv->addWidget(compute_);
  auto* job = new QHBoxLayout;
  progress_ = new QProgressBar(side);
  progress_->setObjectName("details_progress");
  progress_->setRange(0, 1);
  progress_->setValue(0);
  cancel_ = new QPushButton(tr("Cancel"), side);
  cancel_->setObjectName("details_cancel");
  cancel_->setEnabled(false);
  connect(cancel_, &QPushButton::clicked, this, &DetailsPanel::Cancel);
  job->addWidget(progress_, 1);
  job->addWidget(cancel_);
  sv->addLayout(job);
  result_label_ = new QLabel(tr("Compute runs the ratio job for the current frame."), side);
  result_label_->setObjectName("details_result");
  result_label_->setWordWrap(true);
  result_label_->setAlignment(Qt::AlignTop | Qt::AlignLeft);
  result_label_->setTextInteractionFlags(Qt::TextSelectableByMouse);
  sv->addWidget(result_label_, 1);
  h->addWidget(side);

  connect(presenter_, &SessionPresenter::frameChanged, this, &DetailsPanel::UpdateFrameLabel);
  connect(presenter_, &SessionPresenter::sessionOpened, this, [this] {
    result_.reset();
    computed_frame_ = -1;
    for (ImageTile* t : tiles_) t->SetImage({}, {});
    UpdateFrameLabel();
  });
  connect(runner_, &JobRunner::progressed, this, [this](const QString& stage, int done, int total) {
    progress_->setRange(0, std::max(0, total));
    progress_->setValue(std::max(0, done));
    progress_->setFormat(total > 0 ? stage + QStringLiteral(" %v / %m") : stage);
  });
  connect(runner_, &JobRunner::finished, this, &DetailsPanel::Finished);
  UpdateFrameLabel();
}

DetailsPanel::~DetailsPanel() = default;

bool DetailsPanel::running() const { return runner_->running(); }
void DetailsPanel::Cancel() { runner_->Cancel(); }
QString DetailsPanel::result_text() const { return result_label_->text(); }

void DetailsPanel::UpdateFrameLabel() {
  if (!presenter_->IsOpen()) {
    frame_label_->clear();
    return;
  }
  QString text = tr("frame %1 (neutral frame %2)")
                     .arg(presenter_->frame())
                     .arg(presenter_->session()->config().neutral_frame);
  if (computed_frame_ >= 0 && computed_frame_ != presenter_->frame())
    text += tr("\nshowing frame %1: Compute for this one").arg(computed_frame_);
  frame_label_->setText(text);
}

bool DetailsPanel::Compute() {
  auto refuse = [this](const QString& why) {
    result_label_->setText(QStringLiteral("⚠ ") + why);
    Q_EMIT computeFinished(why);
    return false;
  };
  if (runner_->running()) return refuse(tr("a computation is running"));
  if (!presenter_->IsOpen()) return refuse(tr("no session is open"));
  if (!forms_->scratch.isValid()) return refuse(tr("no temporary folder: %1").arg(forms_->scratch.errorString()));
  RatioSessionJobOptions o;
  o.session = presenter_->session()->dir();
  o.out = fs::path(forms_->scratch.path().toStdString()) / ("run" + std::to_string(++forms_->runs));
  o.job.every = every_->value();
  o.job.normals = true;
  o.job.confidence_maps = true;
  const std::string form_error = forms_->details.Apply(&o.job);
  if (!form_error.empty()) return refuse(Q(form_error));
  // The keyframe interval holding the frame, keyframes every `every` from the tracked range's
  // first frame (as the sequence's), so this frame comes out as an export writes it.
  const SessionConfig& config = presenter_->session()->config();
  const int frame = presenter_->frame();
  const int from = std::max(config.from_frame, presenter_->FirstFrame());
  const int to = presenter_->LastFrame();
  const int every = o.job.every;
  o.job.first_frame = from + (frame - from) / every * every;
  o.job.last_frame = std::min(o.job.first_frame + (every > 1 ? every : 0), to);
  std::string why;
  if (!o.Check(&why)) return refuse(Q(why));
  presenter_->session()->Flush();  // the job reads the session from disk

  auto res = std::make_shared<Result>();
  res->frame = frame;
  res->first_frame = o.job.first_frame;
  res->last_frame = o.job.last_frame;
  pending_ = res;
  compute_->setEnabled(false);
  cancel_->setEnabled(true);
  progress_->setRange(0, 0);
  result_label_->setText(tr("computing frame %1 (keyframes %2..%3) ...")
                             .arg(frame)
                             .arg(o.job.first_frame)
                             .arg(o.job.last_frame));
  const int delay_ms = delay_ms_;
  runner_->Start([o, res, delay_ms](JobContext& ctx) -> std::string {
    if (delay_ms > 0)
      ctx.OnProgress([delay_ms](const JobProgress&) {
        std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms));
      });
    const RatioSessionJobSummary s = RunRatioSessionJob(o, ctx);
    if (!s.IsUsable()) return s.message.empty() ? std::string("nothing computed") : s.message;
    const RatioJobSummary& r = s.ratio;
    res->neutral_frame = s.neutral_frame;
    res->keyframes = r.keyframes;
    res->mask_fraction = r.mask_fraction;
    res->dropped_fraction = r.mean_dropped_fraction;
    res->refine_rms_px = r.mean_refine_rms_px;
    res->marker_radius_px = r.marker_radius_px;
    res->kernel = RbfKernelName(EffectiveKernel(o.job.details));
    const fs::path ratio_dir = o.out / "ratio";
    res->ratio = cv::imread((ratio_dir / Indexed("ratio_%05d.exr", res->frame)).string(),
                            cv::IMREAD_UNCHANGED);
    res->confidence = cv::imread((ratio_dir / Indexed("confidence_%05d.png", res->frame)).string(),
                                 cv::IMREAD_GRAYSCALE);
    res->mask = cv::imread((ratio_dir / "mask.png").string(), cv::IMREAD_GRAYSCALE);
    const cv::Mat normal = cv::imread(
        (o.out / "normal" / Indexed("normal_%05d.png", res->frame)).string(), cv::IMREAD_COLOR);
    if (res->ratio.empty() || res->mask.empty() || normal.empty() || res->confidence.empty())
      return "the ratio job wrote no output for frame " + std::to_string(res->frame);
    DetailsSession session = LoadDetailsSession(o.session);
    const cv::Mat neutral = To8Bit(session.source->Read(res->neutral_frame).image);
    std::error_code ec;
    fs::remove_all(o.out, ec);

    // The crop: the face mask's box grown by a tenth of its size, within the image.
    cv::Rect box = cv::boundingRect(res->mask);
    if (box.empty()) box = cv::Rect(0, 0, neutral.cols, neutral.rows);
    const int grow = std::max(box.width, box.height) / 10;
    box = cv::Rect(box.x - grow, box.y - grow, box.width + 2 * grow, box.height + 2 * grow) &
          cv::Rect(0, 0, neutral.cols, neutral.rows);
    res->crop = box;
    const cv::Mat n = neutral(box), ratio = res->ratio(box), mask = res->mask(box),
                  conf = res->confidence(box);
    cv::Mat n32, warped32, warped;
    n.convertTo(n32, CV_32FC3);
    cv::multiply(n32, ratio, warped32);
    warped32.convertTo(warped, CV_8UC3);
    cv::Mat dim;  // outside the mask the ratio is 1 by definition: shown dimmed
    n.convertTo(dim, CV_8UC3, 0.4);
    dim.copyTo(warped, ~mask);
    cv::Mat luma;
    cv::cvtColor(ratio, luma, cv::COLOR_BGR2GRAY);
    cv::Mat grey;
    luma.convertTo(grey, CV_8U, 127.5 / kRatioDisplayRange, 127.5 - 127.5 / kRatioDisplayRange);
    cv::Mat grey3;
    cv::cvtColor(grey, grey3, cv::COLOR_GRAY2BGR);
    res->neutral = BgrToQImage(n);
    res->warped = BgrToQImage(warped);
    res->ratio_image = BgrToQImage(grey3);
    res->normal = BgrToQImage(normal(box));
    res->ratio_overlay = BgrToQImage(Overlay(grey3, conf, mask));
    res->warped_overlay = BgrToQImage(Overlay(warped, conf, mask));
    return "";
  });
  return true;
}

void DetailsPanel::Finished(const QString& error, bool cancelled) {
  compute_->setEnabled(true);
  cancel_->setEnabled(false);
  progress_->setRange(0, 1);
  progress_->setValue(error.isEmpty() ? 1 : 0);
  progress_->setFormat(error.isEmpty() ? tr("done") : cancelled ? tr("cancelled") : tr("failed"));
  std::shared_ptr<Result> res = std::move(pending_);
  if (!error.isEmpty()) {
    result_label_->setText(cancelled ? tr("cancelled: the frame shown is unchanged")
                                     : QStringLiteral("⚠ ") + error);
    Q_EMIT computeFinished(error);
    return;
  }
  result_ = res;
  computed_frame_ = res->frame;
  ShowResult();
  UpdateFrameLabel();
  result_label_->setText(
      tr("frame %1 against neutral frame %2 (keyframes %3..%4, %5 computed)\n"
         "kernel used %6; marker radius %7 px; mask %8 % of the image; not trusted and refilled "
         "%9 %; dense correction rms %10 px\n"
         "ratio image: grey = 1, black %11, white %12")
          .arg(res->frame)
          .arg(res->neutral_frame)
          .arg(res->first_frame)
          .arg(res->last_frame)
          .arg(res->keyframes)
          .arg(Q(res->kernel))
          .arg(res->marker_radius_px, 0, 'f', 1)
          .arg(100 * res->mask_fraction, 0, 'f', 1)
          .arg(100 * res->dropped_fraction, 0, 'f', 1)
          .arg(res->refine_rms_px, 0, 'f', 2)
          .arg(1 - kRatioDisplayRange)
          .arg(1 + kRatioDisplayRange));
  Q_EMIT computeFinished(QString());
}

void DetailsPanel::SetConfidenceOverlay(bool on) {
  if (overlay_->isChecked() != on) overlay_->setChecked(on);  // comes back through toggled
  else ShowResult();
}

bool DetailsPanel::confidence_overlay() const { return overlay_->isChecked(); }

void DetailsPanel::ShowResult() {
  if (!result_) return;
  const Result& r = *result_;
  const bool overlay = overlay_->isChecked();
  const QString box = tr("x %1..%2, y %3..%4 px")
                          .arg(r.crop.x)
                          .arg(r.crop.x + r.crop.width)
                          .arg(r.crop.y)
                          .arg(r.crop.y + r.crop.height);
  tiles_[0]->SetImage(r.neutral, tr("frame %1; %2").arg(r.neutral_frame).arg(box));
  tiles_[1]->SetImage(overlay ? r.warped_overlay : r.warped,
                      tr("frame %1 in the neutral frame's pixels (dots: the neutral's)").arg(r.frame));
  tiles_[2]->SetImage(overlay ? r.ratio_overlay : r.ratio_image,
                      tr("frame %1 / neutral, %2 ± %3").arg(r.frame).arg(1).arg(kRatioDisplayRange));
  tiles_[3]->SetImage(r.normal, tr("frame %1, tangent space (+y up)").arg(r.frame));
}

}  // namespace mirrorcap::ui
