#include "path_review.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <vector>

#include <opencv2/core/types.hpp>

namespace mirrorcap::internal {

namespace {

double Median(std::vector<double>& v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

PathReviewReport ReviewTakePaths(const TrackerOptions& opt, int from, int to, Tracks2D* tracks,
                                 int flag_from, int flag_to,
                                 const std::set<std::pair<std::string, std::string>>& which) {
  PathReviewReport rep;
  if (opt.path_review_tol_px <= 0 || to - from < 2) return rep;
  const std::vector<std::string> labels = tracks->Markers();
  const int nf = to - from + 1, nm = static_cast<int>(labels.size());
  const int k_near = std::max(1, opt.path_review_neighbours);
  const bool diag = std::getenv("MIRRORCAP_PATH_DIAG") != nullptr;
  for (const std::string& view : tracks->Views()) {
    // Trusted positions [frame][marker] of this view.
    std::vector<std::vector<std::optional<cv::Point2d>>> pos(
        nf, std::vector<std::optional<cv::Point2d>>(nm));
    std::vector<std::vector<bool>> manual(nf, std::vector<bool>(nm, false));
    for (int f = 0; f < nf; ++f)
      for (int m = 0; m < nm; ++m) {
        const Observation* o = tracks->Find(from + f, view, labels[m]);
        if (o && IsObserved(o->status)) {
          pos[f][m] = cv::Point2d(o->u_px, o->v_px);
          manual[f][m] = o->status == TrackStatus::kManual;
        }
      }
    std::vector<std::vector<bool>> judged(nf, std::vector<bool>(nm, false));
    for (int round = 0; round < 8; ++round) {
      // Residual kinks of this round: centred where the track has rows on both sides, else
      // the one-sided second difference p(t) - 2 p(t-1) + p(t-2) (or forward), whose noise is
      // twice the centred one's: its residual counts half.
      std::vector<std::vector<double>> res(nf, std::vector<double>(nm, 0));
      auto kink = [&](int kind, int f, int m) -> std::optional<cv::Point2d> {
        auto at = [&](int g) { return g >= 0 && g < nf && pos[g][m]; };
        if (kind == 0 && at(f) && at(f - 1) && at(f + 1))
          return *pos[f][m] - 0.5 * (*pos[f - 1][m] + *pos[f + 1][m]);
        const int s = kind == 1 ? -1 : 1;
        if (kind != 0 && at(f) && at(f + s) && at(f + 2 * s))
          return *pos[f][m] - 2.0 * *pos[f + s][m] + *pos[f + 2 * s][m];
        return std::nullopt;
      };
      for (int f = 0; f < nf; ++f) {
        std::vector<std::optional<cv::Point2d>> kinks[3];
        for (int kind = 0; kind < 3; ++kind) {
          kinks[kind].resize(nm);
          for (int m = 0; m < nm; ++m) kinks[kind][m] = kink(kind, f, m);
        }
        for (int m = 0; m < nm; ++m) {
          int kind = 0;
          while (kind < 3 && !kinks[kind][m]) ++kind;
          if (kind == 3) continue;
          const auto& kk = kinks[kind];
          std::vector<std::pair<double, int>> near;
          for (int j = 0; j < nm; ++j)
            if (j != m && kk[j]) {
              const cv::Point2d d = *pos[f][j] - *pos[f][m];
              near.emplace_back(d.dot(d), j);
            }
          if (static_cast<int>(near.size()) < std::min(3, k_near)) continue;
          const int n = std::min<int>(k_near, static_cast<int>(near.size()));
          std::partial_sort(near.begin(), near.begin() + n, near.end());
          std::vector<double> kx, ky;
          for (int i = 0; i < n; ++i) {
            kx.push_back(kk[near[i].second]->x);
            ky.push_back(kk[near[i].second]->y);
          }
          const cv::Point2d r = *kk[m] - cv::Point2d(Median(kx), Median(ky));
          res[f][m] = std::hypot(r.x, r.y) * (kind == 0 ? 1.0 : 0.5);
          judged[f][m] = true;
        }
      }
      // Flag where the residual is above the tolerance and largest along the track.
      int flagged = 0;
      for (int f = 0; f < nf; ++f)
        for (int m = 0; m < nm; ++m) {
          const double r = res[f][m];
          if (r <= opt.path_review_tol_px || (f > 0 && r < res[f - 1][m]) ||
              (f + 1 < nf && r < res[f + 1][m]))
            continue;
          const int frame = from + f;
          if (manual[f][m] || frame < flag_from || frame > flag_to) continue;
          if (!which.empty() && !which.count({view, labels[m]})) continue;
          if (diag)
            std::fprintf(stderr, "[ path    ] flagged frame %d view %s marker %s residual %.2f px\n",
                         frame, view.c_str(), labels[m].c_str(), r);
          Observation o = *tracks->Find(frame, view, labels[m]);
          o.status = TrackStatus::kAmbiguous;
          tracks->Set(o);
          pos[f][m].reset();
          ++flagged;
        }
      rep.flagged_rows += flagged;
      if (flagged == 0) break;
    }
    for (int f = 0; f < nf; ++f)
      for (int m = 0; m < nm; ++m) rep.rows += judged[f][m] ? 1 : 0;
  }
  return rep;
}

}  // namespace mirrorcap::internal
