// Accuracy against the simulator's ground truth (docs/fixtures.md): the committed face take
// (fixtures/data/face: 640x360, 60 markers, noise sigma 1, dense truth for frames 0, 6 and 11,
// forehead lines only ~6 px apart) and a 1280x720 take rendered here with
// sim::RenderFaceTake (3 frames, dense truth for frames 0 and 2). Markers are the truth's
// front-view projections of the visible ones (perfect tracking), so what is measured is the
// warp, the ratio and the normal maps themselves.

#include <unistd.h>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include <Eigen/Dense>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/details/normal_map.h"
#include "mirrorcap/details/ratio.h"
#include "mirrorcap/sim/simulator.h"
#include "image_stats.h"

using namespace mirrorcap;
namespace fs = std::filesystem;

namespace {

const fs::path kDir = fs::path(MIRRORCAP_SOURCE_DIR) / "fixtures" / "data" / "face";

struct Take {
  fs::path dir;
  nlohmann::json truth;
  ViewLayout layout;
  cv::Mat face_mask;
  cv::Mat Frame(int i) const { return cv::imread((dir / truth["frames"][i]["image"].get<std::string>()).string()); }
  cv::Mat Dense(int i, const char* key) const {
    return cv::imread((dir / truth["frames"][i][key].get<std::string>()).string(), cv::IMREAD_UNCHANGED);
  }
  MarkerSet Markers(int i) const {
    MarkerSet m;
    for (const auto& mk : truth["frames"][i]["markers"]) {
      const auto& v = mk["views"]["front"];
      if (v["visibility"] != "visible") continue;
      m[mk["label"].get<std::string>()] = {v["px"][0].get<double>(), v["px"][1].get<double>()};
    }
    return m;
  }
};

const Take* OpenTake(const fs::path& dir) {
  if (!fs::exists(dir / "face_truth.json")) return nullptr;
  auto* t = new Take;
  t->dir = dir;
  t->truth = ReadJsonFile(dir / "face_truth.json");
  t->layout = LoadLayout(dir / "layout.json");
  t->face_mask = cv::imread((dir / "face_mask.png").string(), cv::IMREAD_GRAYSCALE);
  return t;
}

const Take* LoadTake() {
  static const Take* take = OpenTake(kDir);
  return take;
}

// 1280x720, default rig and face (markers 2.5 mm, about 4 px), 3 frames, noise sigma 1.5,
// S 3; written to the build folder and read back like the committed take.
const Take* HiResTake() {
  static const Take* take = [] {
    const fs::path dir = fs::path(MIRRORCAP_BINARY_DIR) / "test_tmp" / ("details_hires_face_" + std::to_string(::getpid()));
    fs::remove_all(dir);
    sim::RigOptions rig;  // 1280x720
    sim::RenderOptions render;
    render.supersample = 3;
    render.seed = 5;
    sim::FaceTakeOptions face;
    face.frames = 3;
    face.dense_every = 2;
    const sim::FaceTake t = sim::RenderFaceTake(rig, render, face);
    sim::WriteFaceTake(t, dir);
    return OpenTake(dir);
  }();
  return take;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  const size_t k = static_cast<size_t>(q * (v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[k];
}

struct Figures {
  double corr_median = 0, corr_p90 = 0, corr_max = 0;
  double ratio_median = 0, ratio_p90 = 0, wrinkle_corr = 0;
  double normal_mask_deg = 0, normal_wrinkle_deg = 0;
  double dropped = 0;
  double ring_median = 0;  // ratio |err| median within 3 px of the markers (eval pixels)
};

Figures Measure(const Take& t, int i, const DetailOptions& o) {
  const int front = t.layout.ViewIndex("front");
  RatioExtractor ex(t.Frame(0), t.Markers(0), ViewMask(t.layout, front), {}, o, "fixture");
  // The warp map from a call that keeps it, the ratio as the job computes it (the same).
  const FrameDetails d = ex.Process(t.Frame(i), t.Markers(i), kKeepAll);
  EXPECT_TRUE(d.ok) << d.message;
  const FrameDetails dj = ex.Process(t.Frame(i), t.Markers(i), kKeepConfidence);
  EXPECT_EQ(cv::norm(dj.ratio_luma, d.ratio_luma, cv::NORM_INF), 0);  // keep bits change no result
  cv::Mat eval;
  cv::bitwise_and(ex.mask(), t.face_mask, eval);
  const cv::Mat truth = t.Dense(i, "ratio"), corr = t.Dense(i, "correspondence"),
                wn = t.Dense(i, "wrinkle_normal");
  cv::Mat truth_n;  // (nz, ny, nx) -> (nx, ny, nz)
  cv::cvtColor(wn, truth_n, cv::COLOR_BGR2RGB);
  cv::Mat wrinkle = cv::Mat::zeros(eval.size(), CV_8U);
  Figures f;
  std::vector<double> ce, re;
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0;
  long n = 0;
  for (int y = 0; y < eval.rows; ++y)
    for (int x = 0; x < eval.cols; ++x) {
      if (!eval.at<uchar>(y, x)) continue;
      const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
      if (c[2] == 1.f) {
        const cv::Vec2f m = d.warp_map.at<cv::Vec2f>(y - d.roi.y, x - d.roi.x);
        ce.push_back(std::hypot(m[0] - c[0], m[1] - c[1]));
      }
      const cv::Vec3f r = truth.at<cv::Vec3f>(y, x);
      const double tr = (r[0] + r[1] + r[2]) / 3, mr = dj.ratio_luma.at<float>(y, x);
      re.push_back(std::abs(mr - tr));
      if (wn.at<cv::Vec3f>(y, x)[0] < std::cos(3 * CV_PI / 180)) {
        wrinkle.at<uchar>(y, x) = 255;
        sa += mr; sb += tr; saa += mr * mr; sbb += tr * tr; sab += mr * tr; ++n;
      }
    }
  f.corr_median = Quantile(ce, 0.5);
  f.corr_p90 = Quantile(ce, 0.9);
  f.corr_max = ce.empty() ? NAN : *std::max_element(ce.begin(), ce.end());
  f.ratio_median = Quantile(re, 0.5);
  f.ratio_p90 = Quantile(re, 0.9);
  if (n > 1) {
    const double cov = sab / n - sa / n * sb / n;
    f.wrinkle_corr = cov / std::sqrt((saa / n - sa / n * sa / n) * (sbb / n - sb / n * sb / n));
  }
  const cv::Mat normals = NormalsFromRatio(dj.ratio_luma, ex.mask(), NormalMapOptions{});
  f.normal_mask_deg = MeanAngularErrorDeg(normals, truth_n, eval);
  f.normal_wrinkle_deg = n > 0 ? MeanAngularErrorDeg(normals, truth_n, wrinkle) : NAN;
  f.dropped = d.dropped_fraction;
  {
    const cv::Mat mm = cv::imread((t.dir / "marker_mask.png").string(), cv::IMREAD_GRAYSCALE);
    cv::Mat ring;
    cv::dilate(mm, ring, cv::getStructuringElement(cv::MORPH_ELLIPSE, {7, 7}));
    std::vector<double> rr;
    for (int y = 0; y < eval.rows; ++y)
      for (int x = 0; x < eval.cols; ++x) {
        if (!eval.at<uchar>(y, x) || !ring.at<uchar>(y, x)) continue;
        const cv::Vec3f r = truth.at<cv::Vec3f>(y, x);
        rr.push_back(std::abs(dj.ratio_luma.at<float>(y, x) - (r[0] + r[1] + r[2]) / 3));
      }
    f.ring_median = Quantile(rr, 0.5);
  }
  if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {
    auto vis = [](const cv::Mat& r) { cv::Mat o; r.convertTo(o, CV_8U, 400, -400 + 128); return o; };
    std::vector<cv::Mat> tc;
    cv::split(truth, tc);
    const std::string tag = std::string(dump) + "/fx" + std::to_string(i) +
                            (o.refine.mode == RefineMode::kNone ? "_plain" : "_full");
    cv::imwrite(tag + "_ratio.png", vis(dj.ratio_luma));
    cv::imwrite(std::string(dump) + "/fx" + std::to_string(i) + "_truth.png", vis(tc[0]));
    cv::imwrite(tag + "_normal.png", EncodeNormalMap(normals));
    cv::imwrite(std::string(dump) + "/fx" + std::to_string(i) + "_truth_normal.png", EncodeNormalMap(truth_n));
  }
  return f;
}


// Diagnostics (MIRRORCAP_DETAILS_DIAG set): what limits the wrinkle correlation.

void Diagnose(const Take& t, int i, const DetailOptions& o) {
  const int front = t.layout.ViewIndex("front");
  RatioExtractor ex(t.Frame(0), t.Markers(0), ViewMask(t.layout, front), {}, o, "fixture");
  const FrameDetails d = ex.Process(t.Frame(i), t.Markers(i), kKeepAll);
  cv::Mat eval;
  cv::bitwise_and(ex.mask(), t.face_mask, eval);
  const cv::Mat truth3 = t.Dense(i, "ratio"), corr = t.Dense(i, "correspondence"), wn = t.Dense(i, "wrinkle_normal");
  cv::Mat truth;
  cv::transform(truth3, truth, cv::Matx13f(1.f / 3, 1.f / 3, 1.f / 3));
  std::vector<cv::Mat> wc;
  cv::split(wn, wc);
  cv::Mat wr = (wc[0] < std::cos(3 * CV_PI / 180)) & eval;
  std::printf("diag frame %d: eval px %d, wrinkle px %d, disc radius %.2f\n", i, cv::countNonZero(eval),
              cv::countNonZero(wr), ex.marker_radius_px());
  std::printf("  measured: %.3f\n", test_util::MaskedPearson(d.ratio_luma, truth, wr));
  for (double s : {0.5, 1.0, 1.5}) {
    cv::Mat ts;
    cv::GaussianBlur(truth, ts, {0, 0}, s);
    std::printf("  truth vs truth blurred %.1f: %.3f\n", s, test_util::MaskedPearson(ts, truth, wr));
  }
  // Ratio through the true correspondence (perfect registration), same guard, no fill.
  cv::Mat map(eval.size(), CV_32FC2);
  const cv::Mat full_map = [&] {
    cv::Mat m(eval.size(), CV_32FC2, cv::Scalar(-1, -1));
    d.warp_map.copyTo(m(d.roi));
    return m;
  }();
  for (int y = 0; y < eval.rows; ++y)
    for (int x = 0; x < eval.cols; ++x) {
      const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
      map.at<cv::Vec2f>(y, x) = c[2] == 1.f ? cv::Vec2f(c[0], c[1]) : full_map.at<cv::Vec2f>(y, x);
    }
  cv::Mat f0, fi, w;
  t.Frame(0).convertTo(f0, CV_32F);
  t.Frame(i).convertTo(fi, CV_32F);
  cv::remap(fi, w, map, cv::noArray(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  cv::Mat l0 = Luminance(f0), lw = Luminance(w), rt;
  cv::divide(lw + 1, l0 + 1, rt);
  std::printf("  true-corr ratio, no smoothing: %.3f\n", test_util::MaskedPearson(rt, truth, wr));
  {
    std::vector<cv::Point2d> c0;
    for (const auto& [k, p] : t.Markers(0)) c0.push_back(p);
    for (double rad : {ex.marker_radius_px(), ex.marker_radius_px() - 0.5, ex.marker_radius_px() - 1.0})
      for (double sm : {0.0, 0.5}) {
        cv::Mat rf = rt.clone();
        FillDiscs(rf, c0, rad);
        if (sm > 0) cv::GaussianBlur(rf, rf, {0, 0}, sm);
        std::printf("  true-corr ratio, discs %.2f filled, smoothing %.1f: %.3f\n", rad, sm, test_util::MaskedPearson(rf, truth, wr));
      }
  }
  for (double s : {0.7, 1.0, 1.5}) {
    cv::Mat rs;
    cv::GaussianBlur(rt, rs, {0, 0}, s);
    std::printf("  true-corr ratio, smoothing %.1f: %.3f\n", s, test_util::MaskedPearson(rs, truth, wr));
  }
  // Registration error within the wrinkle region, and how correlation depends on it.
  std::vector<double> ce;
  cv::Mat good = cv::Mat::zeros(eval.size(), CV_8U), bad = good.clone();
  for (int y = 0; y < eval.rows; ++y)
    for (int x = 0; x < eval.cols; ++x) {
      if (!wr.at<uchar>(y, x)) continue;
      const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
      if (c[2] != 1.f) continue;
      const cv::Vec2f m = full_map.at<cv::Vec2f>(y, x);
      const double e = std::hypot(m[0] - c[0], m[1] - c[1]);
      ce.push_back(e);
      (e < 0.5 ? good : bad).at<uchar>(y, x) = 255;
    }
  std::printf("  wrinkle corr err median %.2f p90 %.2f; corr where err<0.5: %.3f (%d px), >=0.5: %.3f (%d px)\n",
              Quantile(ce, 0.5), Quantile(ce, 0.9), test_util::MaskedPearson(d.ratio_luma, truth, good), cv::countNonZero(good),
              test_util::MaskedPearson(d.ratio_luma, truth, bad), cv::countNonZero(bad));
  // Disc fills and dropped pixels within the wrinkle region.
  cv::Mat discs = cv::Mat::zeros(eval.size(), CV_8U);
  for (const auto& [k, p] : t.Markers(0))
    cv::circle(discs, cv::Point(cvRound(p.x), cvRound(p.y)), static_cast<int>(std::ceil(ex.marker_radius_px())), 255, -1);
  cv::Mat nodisc = wr & ~discs;
  std::printf("  wrinkle px in discs: %d; corr outside discs: %.3f\n", cv::countNonZero(wr & discs),
              test_util::MaskedPearson(d.ratio_luma, truth, nodisc));
  {
    // Where the residual of the best linear fit measured ~ a truth + b comes from.
    cv::Scalar mt0, st0, mm0, sm0;
    cv::meanStdDev(truth, mt0, st0, wr);
    cv::meanStdDev(d.ratio_luma, mm0, sm0, wr);
    const double rho = test_util::MaskedPearson(d.ratio_luma, truth, wr), a = rho * sm0[0] / st0[0];
    double tot = 0, in_disc = 0, dropped = 0, edge = 0, rest = 0;
    const cv::Mat conf = d.confidence;
    cv::Mat res_img = cv::Mat::zeros(eval.size(), CV_32F);
    for (int y = 0; y < eval.rows; ++y)
      for (int x = 0; x < eval.cols; ++x) {
        if (!wr.at<uchar>(y, x)) continue;
        const double e = d.ratio_luma.at<float>(y, x) - mm0[0] - a * (truth.at<float>(y, x) - mt0[0]);
        res_img.at<float>(y, x) = static_cast<float>(e);
        tot += e * e;
        if (discs.at<uchar>(y, x)) in_disc += e * e;
        else if (!conf.empty() && conf.at<float>(y, x) < 0.5f) dropped += e * e;
        else rest += e * e;
      }
    (void)edge;
    std::printf("  residual variance share: discs %.2f, dropped %.2f, rest %.2f (a = %.2f)\n", in_disc / tot,
                dropped / tot, rest / tot, a);
    // The worst residuals: are they few?
    std::vector<double> r2;
    for (int y = 0; y < eval.rows; ++y)
      for (int x = 0; x < eval.cols; ++x)
        if (wr.at<uchar>(y, x)) r2.push_back(res_img.at<float>(y, x) * res_img.at<float>(y, x));
    std::sort(r2.rbegin(), r2.rend());
    double top = 0;
    for (size_t k = 0; k < r2.size() / 20; ++k) top += r2[k];
    std::printf("  top 5%% of pixels carry %.2f of the residual variance\n", top / tot);
    if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {
      cv::Mat o;
      cv::Mat ra = cv::abs(res_img)(cv::boundingRect(wr));
      ra.convertTo(o, CV_8U, 2000);
      cv::resize(o, o, {}, 3, 3, cv::INTER_NEAREST);
      cv::imwrite(std::string(dump) + "/resid_" + std::to_string(eval.cols) + "_" + std::to_string(i) + ".png", o);
    }
  }
  if (!d.confidence.empty()) {
    cv::Mat kept = wr & (d.confidence >= 0.5f);
    std::printf("  wrinkle px dropped: %d; corr over kept: %.3f\n", cv::countNonZero(wr) - cv::countNonZero(kept),
                test_util::MaskedPearson(d.ratio_luma, truth, kept));
  }
  // Error split: low-pass (shading) vs high-pass.
  cv::Mat dl, tl;
  cv::GaussianBlur(d.ratio_luma, dl, {0, 0}, 6);
  cv::GaussianBlur(truth, tl, {0, 0}, 6);
  std::printf("  high-pass corr (sigma 6): %.3f, low-pass corr: %.3f\n", test_util::MaskedPearson(d.ratio_luma - dl, truth - tl, wr),
              test_util::MaskedPearson(dl, tl, wr));
  cv::Scalar mt, st, mm, sm;
  cv::meanStdDev(truth, mt, st, wr);
  cv::meanStdDev(d.ratio_luma, mm, sm, wr);
  std::printf("  truth mean %.4f sd %.4f; measured mean %.4f sd %.4f\n", mt[0], st[0], mm[0], sm[0]);
  if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {
    const cv::Rect box = cv::boundingRect(wr);
    auto vis = [&](const cv::Mat& r) {
      cv::Mat o;
      r(box).convertTo(o, CV_8U, 800, -800 + 128);
      cv::Mat c;
      cv::cvtColor(o, c, cv::COLOR_GRAY2BGR);
      cv::resize(c, c, {}, 3, 3, cv::INTER_NEAREST);
      return c;
    };
    cv::Mat rs;
    cv::GaussianBlur(rt, rs, {0, 0}, 1.0);
    cv::Mat wv;
    cv::cvtColor(wr(box), wv, cv::COLOR_GRAY2BGR);
    cv::resize(wv, wv, {}, 3, 3, cv::INTER_NEAREST);
    cv::Mat dv = discs(box).clone();
    cv::resize(dv, dv, {}, 3, 3, cv::INTER_NEAREST);
    wv.setTo(cv::Scalar(0, 0, 255), dv);
    std::vector<cv::Mat> v = {vis(truth), vis(rs), vis(d.ratio_luma), wv};
    cv::Mat o;
    cv::vconcat(v, o);
    cv::imwrite(std::string(dump) + "/diag_" + std::to_string(eval.cols) + "_" + std::to_string(i) +
                    (o.empty() ? "" : "") + (d.confidence.empty() || cv::countNonZero(d.confidence < 0.5f) == cv::countNonZero(ex.mask() == 0) ? "_plain" : "_full") + ".png",
                o);
  }
}


// Correspondence error of alternative marker interpolants (diagnostics only).
void InterpolantExperiment(const Take& t, int i) {
  const MarkerSet m0 = t.Markers(0), mi = t.Markers(i);
  std::vector<cv::Point2d> a, b;
  for (const auto& [k, p] : mi) {
    auto it = m0.find(k);
    if (it == m0.end()) continue;
    a.push_back(it->second);
    b.push_back(p);
  }
  const int n = static_cast<int>(a.size());
  const cv::Mat corr = t.Dense(i, "correspondence"), wn = t.Dense(i, "wrinkle_normal");
  auto run = [&](const char* name, auto phi) {
    Eigen::MatrixXd A = Eigen::MatrixXd::Zero(n + 3, n + 3);
    Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n + 3, 2);
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) A(r, c) = phi(cv::norm(a[r] - a[c]));
      A(r, n) = 1; A(r, n + 1) = a[r].x; A(r, n + 2) = a[r].y;
      A(n, r) = 1; A(n + 1, r) = a[r].x; A(n + 2, r) = a[r].y;
      rhs(r, 0) = b[r].x - a[r].x; rhs(r, 1) = b[r].y - a[r].y;
    }
    const Eigen::MatrixXd sol = A.fullPivLu().solve(rhs);
    std::vector<double> ce, cw;
    for (int y = 0; y < corr.rows; ++y)
      for (int x = 0; x < corr.cols; ++x) {
        const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
        if (c[2] != 1.f || !t.face_mask.at<uchar>(y, x)) continue;
        double dx = sol(n, 0) + sol(n + 1, 0) * x + sol(n + 2, 0) * y;
        double dy = sol(n, 1) + sol(n + 1, 1) * x + sol(n + 2, 1) * y;
        for (int j = 0; j < n; ++j) {
          const double v = phi(std::hypot(x - a[j].x, y - a[j].y));
          dx += sol(j, 0) * v; dy += sol(j, 1) * v;
        }
        const double e = std::hypot(x + dx - c[0], y + dy - c[1]);
        ce.push_back(e);
        if (wn.at<cv::Vec3f>(y, x)[0] < std::cos(3 * CV_PI / 180)) cw.push_back(e);
      }
    std::printf("  %-24s corr err median %.3f p90 %.3f max %.2f | wrinkles median %.3f p90 %.3f\n", name,
                Quantile(ce, 0.5), Quantile(ce, 0.9), *std::max_element(ce.begin(), ce.end()), Quantile(cw, 0.5),
                Quantile(cw, 0.9));
  };
  std::printf("interpolants, %dx%d frame %d, %d markers\n", corr.cols, corr.rows, i, n);
  for (double k : {16.0, 32.0, 64.0, 128.0, 512.0}) {
    char nm[64];
    std::snprintf(nm, sizeof nm, "exp k %.0f", k);
    run(nm, [k](double r) { return std::exp(-r / k); });
  }
  for (double k : {32.0, 64.0, 128.0}) {
    char nm[64];
    std::snprintf(nm, sizeof nm, "matern32 k %.0f", k);
    run(nm, [k](double r) { const double q = std::sqrt(3.0) * r / k; return (1 + q) * std::exp(-q); });
    std::snprintf(nm, sizeof nm, "matern52 k %.0f", k);
    run(nm, [k](double r) { const double q = std::sqrt(5.0) * r / k; return (1 + q + q * q / 3) * std::exp(-q); });
  }
  run("tps r^2 log r", [](double r) { return r > 0 ? r * r * std::log(r) : 0.0; });
  run("r^3", [](double r) { return r * r * r; });
}


// Where the flow changes the correspondence error (diagnostics only).
void FlowEffect(const Take& t, int i, const DetailOptions& with, const char* dump) {
  DetailOptions without = with;
  without.refine.mode = RefineMode::kNone;
  without.rbf.kernel = RbfKernel::kMatern32;
  const int front = t.layout.ViewIndex("front");
  auto err = [&](const DetailOptions& o) {
    RatioExtractor ex(t.Frame(0), t.Markers(0), ViewMask(t.layout, front), {}, o, "fixture");
    const FrameDetails d = ex.Process(t.Frame(i), t.Markers(i), kKeepAll);
    const cv::Mat corr = t.Dense(i, "correspondence");
    cv::Mat e = cv::Mat::zeros(corr.size(), CV_32F);
    for (int y = d.roi.y; y < d.roi.y + d.roi.height; ++y)
      for (int x = d.roi.x; x < d.roi.x + d.roi.width; ++x) {
        const cv::Vec3f c = corr.at<cv::Vec3f>(y, x);
        if (c[2] != 1.f || !t.face_mask.at<uchar>(y, x)) continue;
        const cv::Vec2f m = d.warp_map.at<cv::Vec2f>(y - d.roi.y, x - d.roi.x);
        e.at<float>(y, x) = std::hypot(m[0] - c[0], m[1] - c[1]);
      }
    return e;
  };
  const cv::Mat e0 = err(without), e1 = err(with);
  {
    // Applied correction vs the needed one (x and y components, 64 levels per px).
    auto mapof = [&](const DetailOptions& o) {
      RatioExtractor ex(t.Frame(0), t.Markers(0), ViewMask(t.layout, front), {}, o, "fixture");
      const FrameDetails d = ex.Process(t.Frame(i), t.Markers(i), kKeepAll);
      cv::Mat m(t.face_mask.size(), CV_32FC2, cv::Scalar(0, 0));
      d.warp_map.copyTo(m(d.roi));
      return m;
    };
    const cv::Mat m0 = mapof(without), m1 = mapof(with), corr = t.Dense(i, "correspondence");
    const cv::Rect box = cv::boundingRect(t.face_mask);
    cv::Mat out(box.height * 2, box.width * 2, CV_8UC1, cv::Scalar(128));
    for (int y = 0; y < box.height; ++y)
      for (int x = 0; x < box.width; ++x) {
        const int X = x + box.x, Y = y + box.y;
        if (!t.face_mask.at<uchar>(Y, X)) continue;
        const cv::Vec3f c = corr.at<cv::Vec3f>(Y, X);
        const cv::Vec2f a = m0.at<cv::Vec2f>(Y, X), b = m1.at<cv::Vec2f>(Y, X);
        out.at<uchar>(y, x) = cv::saturate_cast<uchar>(128 + 64 * (c[0] - a[0]));
        out.at<uchar>(y, x + box.width) = cv::saturate_cast<uchar>(128 + 64 * (b[0] - a[0]));
        out.at<uchar>(y + box.height, x) = cv::saturate_cast<uchar>(128 + 64 * (c[1] - a[1]));
        out.at<uchar>(y + box.height, x + box.width) = cv::saturate_cast<uchar>(128 + 64 * (b[1] - a[1]));
      }
    if (box.width < 400) cv::resize(out, out, {}, 2, 2, cv::INTER_NEAREST);
    cv::imwrite(std::string(dump) + "/flowfield_" + std::to_string(t.face_mask.cols) + "_" + std::to_string(i) + ".png", out);
  }
  const cv::Rect box = cv::boundingRect(t.face_mask);
  cv::Mat a, b, n, g;
  e0(box).convertTo(a, CV_8U, 128);
  e1(box).convertTo(b, CV_8U, 128);
  cv::cvtColor(t.Frame(0)(box), g, cv::COLOR_BGR2GRAY);
  cv::Mat diff = e1(box) - e0(box);
  cv::Mat dc(box.size(), CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < box.height; ++y)
    for (int x = 0; x < box.width; ++x) {
      const float v = diff.at<float>(y, x);
      dc.at<cv::Vec3b>(y, x) = v > 0 ? cv::Vec3b(0, 0, cv::saturate_cast<uchar>(v * 255)) : cv::Vec3b(0, cv::saturate_cast<uchar>(-v * 255), 0);
    }
  cv::Mat ac, bc, gc;
  cv::cvtColor(a, ac, cv::COLOR_GRAY2BGR);
  cv::cvtColor(b, bc, cv::COLOR_GRAY2BGR);
  cv::cvtColor(g, gc, cv::COLOR_GRAY2BGR);
  cv::Mat top, bot, o;
  cv::hconcat(gc, dc, top);
  cv::hconcat(ac, bc, bot);
  cv::vconcat(top, bot, o);
  if (box.width < 400) cv::resize(o, o, {}, 2, 2, cv::INTER_NEAREST);
  cv::imwrite(std::string(dump) + "/floweffect_" + std::to_string(t.face_mask.cols) + "_" + std::to_string(i) + ".png", o);
}

void Print(const char* name, int i, const Figures& f) {
  std::printf("frame %2d %-22s corr err median %.2f p90 %.2f max %.2f px | ratio |err| median %.4f p90 %.4f | "
              "wrinkle corr %.3f | normals mean err %.2f deg (mask) %.2f deg (wrinkles) | dropped %.3f | ring %.4f\n",
              i, name, f.corr_median, f.corr_p90, f.corr_max, f.ratio_median, f.ratio_p90, f.wrinkle_corr,
              f.normal_mask_deg, f.normal_wrinkle_deg, f.dropped, f.ring_median);
}

}  // namespace

TEST(DetailsFixture, RatioNormalsAndWarpAgainstGroundTruth) {
  const Take* t = LoadTake();
  if (!t) GTEST_SKIP() << "fixtures/data/face not present";
  DetailOptions plain;
  plain.refine.mode = RefineMode::kNone;
  plain.refine.confidence = false;
  DetailOptions flow_only;
  flow_only.refine.confidence = false;
  const DetailOptions full;
  for (int i : {6, 11}) {
    const Figures fp = Measure(*t, i, plain), ff = Measure(*t, i, flow_only), fu = Measure(*t, i, full);
    // Goal (issue 6): wrinkle correlation > 0.9 at the full expression. Measured 0.905 at frame
    // 11 (its forehead lines are ~6 px apart, the dots 2-3 px in radius; with the true
    // correspondence the same pipeline reaches ~0.93); asserted with margin. Frame 6 carries
    // wrinkles at half weight (truth sd 0.019) and is noise-bound: 0.88 with either warp,
    // ~0.89 with the true correspondence.
    if (i == 11) {
      EXPECT_GT(fu.wrinkle_corr, 0.89);
    }
    Print("plain RBF", i, fp);
    Print("RBF + flow", i, ff);
    Print("RBF + flow + confidence", i, fu);
    EXPECT_LT(fu.ratio_median, 0.02) << "frame " << i;
    // The refinement (smooth kernel + validated flow) improves the median, the 90th
    // percentile and the worst case of the correspondence.
    EXPECT_LT(ff.corr_median, fp.corr_median) << "frame " << i;
    EXPECT_LE(ff.corr_p90, fp.corr_p90) << "frame " << i;
    EXPECT_LT(ff.corr_max, fp.corr_max) << "frame " << i;
    EXPECT_LT(fu.ratio_p90, fp.ratio_p90) << "frame " << i;
    EXPECT_LT(fu.normal_mask_deg, 10.0) << "frame " << i;
    EXPECT_GT(fu.wrinkle_corr, fp.wrinkle_corr) << "frame " << i;
    EXPECT_LT(fu.dropped, 0.16) << "frame " << i;
  }
}

TEST(DetailsFixture, RepeatedFrameGivesIdenticalResults) {
  // The extractor keeps only buffers between frames: processing a frame again (after another
  // one) must give exactly the same warp and ratio. (Regression: a MatExpr assigned into a
  // header of the texture weights shrank them with every frame.)
  const Take* t = LoadTake();
  if (!t) GTEST_SKIP() << "fixtures/data/face not present";
  RatioExtractor ex(t->Frame(0), t->Markers(0), ViewMask(t->layout, t->layout.ViewIndex("front")), {}, {}, "fixture");
  const FrameDetails a = ex.Process(t->Frame(11), t->Markers(11), kKeepAll);
  ex.Process(t->Frame(6), t->Markers(6), kKeepNothing);
  const FrameDetails b = ex.Process(t->Frame(11), t->Markers(11), kKeepAll);
  EXPECT_EQ(cv::norm(a.warp_map, b.warp_map, cv::NORM_INF), 0);
  EXPECT_EQ(cv::norm(a.ratio, b.ratio, cv::NORM_INF), 0);
}

TEST(DetailsFixture, NeutralFrameAgainstItselfIsExactlyOne) {
  const Take* t = LoadTake();
  if (!t) GTEST_SKIP() << "fixtures/data/face not present";
  RatioExtractor ex(t->Frame(0), t->Markers(0), ViewMask(t->layout, t->layout.ViewIndex("front")), {}, {}, "fixture");
  const FrameDetails d = ex.Process(t->Frame(0), t->Markers(0), kKeepAll);
  ASSERT_TRUE(d.ok);
  cv::Mat ne = d.ratio != 1.0f;
  EXPECT_EQ(cv::countNonZero(ne.reshape(1)), 0);
}

TEST(DetailsFixture, HiResTakeMeetsTheGoals) {
  const Take* t = HiResTake();
  ASSERT_NE(t, nullptr);
  DetailOptions plain;
  plain.refine.mode = RefineMode::kNone;
  plain.refine.confidence = false;
  const DetailOptions full;
  const int i = 2;  // full expression and wrinkles
  const Figures fp = Measure(*t, i, plain), fu = Measure(*t, i, full);
  Print("1280x720 plain RBF", i, fp);
  Print("1280x720 full", i, fu);
  for (const Figures* f : {&fp, &fu}) {
    EXPECT_LT(f->ratio_median, 0.02);
    EXPECT_LT(f->normal_mask_deg, 10.0);
    EXPECT_LT(f->normal_wrinkle_deg, 10.0);
  }
  // Goal (issue 6): wrinkle correlation > 0.9 (measured 0.95 with the defaults, 0.68 for the
  // plain RBF warp).
  EXPECT_GT(fu.wrinkle_corr, 0.9);
  EXPECT_GT(fu.wrinkle_corr, fp.wrinkle_corr + 0.2);
  // The refinement makes the correspondence better than the paper's plain warp (measured
  // median 0.26 vs 0.62 px, p90 0.84 vs 1.69 px).
  EXPECT_LT(fu.corr_median, 0.75 * fp.corr_median);
  EXPECT_LT(fu.corr_p90, 0.75 * fp.corr_p90);
  EXPECT_LT(fu.dropped, 0.1);
}

// What limits the figures above (not a check; run with MIRRORCAP_DETAILS_DIAG=1, and
// MIRRORCAP_DETAILS_DUMP=<dir> for images; MIRRORCAP_DETAILS_INTERP=1 compares marker
// interpolants; MIRRORCAP_DETAILS_VARIANTS=all|<name part> measures option variants).
TEST(DetailsFixture, Diagnostics) {
  if (!std::getenv("MIRRORCAP_DETAILS_DIAG") && !std::getenv("MIRRORCAP_DETAILS_INTERP") &&
      !std::getenv("MIRRORCAP_DETAILS_VARIANTS"))
    GTEST_SKIP() << "diagnostics only on request";
  const Take* t = HiResTake();
  ASSERT_NE(t, nullptr);
  if (std::getenv("MIRRORCAP_DETAILS_DIAG")) {
    DetailOptions o;
    if (std::getenv("MIRRORCAP_DETAILS_NOCONF")) o.refine.confidence = false;
    Diagnose(*t, 2, o);
    const Take* c = LoadTake();
    if (c) { Diagnose(*c, 11, o); Diagnose(*c, 6, o); }
    if (const char* dump = std::getenv("MIRRORCAP_DETAILS_DUMP")) {
      FlowEffect(*t, 2, o, dump);
      if (c) FlowEffect(*c, 11, o, dump);
    }
  }
  if (std::getenv("MIRRORCAP_DETAILS_INTERP")) {
    InterpolantExperiment(*t, 2);
    if (const Take* c = LoadTake()) { InterpolantExperiment(*c, 11); InterpolantExperiment(*c, 6); }
  }
  if (std::getenv("MIRRORCAP_DETAILS_VARIANTS")) {
    const Take* c = LoadTake();
    auto base = [] {
      DetailOptions o;
      return o;
    };
    std::vector<std::pair<std::string, DetailOptions>> vs;
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.confidence = false; o.rbf.kernel = RbfKernel::kMatern32; vs.emplace_back("matern only", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.measured_uncertainty = false; o.rbf.kernel = RbfKernel::kMatern32; vs.emplace_back("matern + conf", o); }
    { auto o = base(); o.refine.confidence = false; vs.emplace_back("matern + flow", o); }
    { auto o = base(); vs.emplace_back("matern + flow + conf", o); }
    { auto o = base(); o.refine.flow_scale = 1; vs.emplace_back("flow scale 1", o); }
    { auto o = base(); o.refine.prior_weight = 1.0; vs.emplace_back("prior 1", o); }
    { auto o = base(); o.refine.prior_weight = 3.0; vs.emplace_back("prior 3", o); }
    { auto o = base(); o.refine.robust_px = 0.4; vs.emplace_back("robust 0.4", o); }
    { auto o = base(); o.refine.smooth_sigma_px = 4; vs.emplace_back("flow smooth 4", o); }
    { auto o = base(); o.refine.smooth_sigma_px = 16; vs.emplace_back("flow smooth 16", o); }
    { auto o = base(); o.rbf.k_px = 48; vs.emplace_back("k 48", o); }
    { auto o = base(); o.rbf.grid_step_px = 4; vs.emplace_back("grid 4", o); }
    { auto o = base(); o.rbf.grid_step_px = 2; vs.emplace_back("grid 2", o); }
    { auto o = base(); o.refine.flow_scale = 1; vs.emplace_back("fs1", o); }
    { auto o = base(); o.refine.max_false_ratio = 0.04; vs.emplace_back("false 0.04", o); }
    { auto o = base(); o.refine.measured_uncertainty = false; vs.emplace_back("fixed uncertainty", o); }
    { auto o = base(); o.refine.measured_uncertainty = false; o.refine.validate_flow = false; vs.emplace_back("fixed unc, no validation", o); }
    { auto o = base(); o.refine.measured_uncertainty = false; o.refine.confidence = false; vs.emplace_back("validated flow, no conf", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.confidence = false; o.rbf.kernel = RbfKernel::kMatern32; o.rbf.grid_step_px = 1; vs.emplace_back("matern exact", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.confidence = false; o.rbf.kernel = RbfKernel::kMatern32; o.rbf.grid_step_px = 4; vs.emplace_back("matern grid 4", o); }
    { auto o = base(); o.refine.edge_floor = 0.1; vs.emplace_back("edge floor 0.1", o); }
    { auto o = base(); o.refine.edge_floor = 0.15; vs.emplace_back("edge floor 0.15", o); }
    { auto o = base(); o.ratio.marker_margin_px = 2; vs.emplace_back("margin 2", o); }
    { auto o = base(); o.ratio.marker_margin_px = 1; vs.emplace_back("margin 1", o); }
    { auto o = base(); o.ratio.marker_margin_px = 0; vs.emplace_back("margin 0", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.confidence = false; o.ratio.marker_margin_px = 2; vs.emplace_back("margin plain 2", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.refine.confidence = false; o.ratio.marker_margin_px = 0.5; vs.emplace_back("margin plain 0.5", o); }
    { auto o = base(); o.refine.edge_floor = 0.1; o.refine.max_false_ratio = 0.02; vs.emplace_back("edge floor 0.1 false 0.02", o); }
    { auto o = base(); o.refine.edge_floor = 0.1; o.ratio.smooth_sigma_px = 0; vs.emplace_back("edge floor 0.1 s0", o); }
    { auto o = base(); o.refine.edge_floor = 0.1; o.ratio.marker_margin_px = 0.5; vs.emplace_back("edge floor 0.1 mg0.5", o); }
    { auto o = base(); o.refine.edge_floor = 0.1; o.refine.fill_sigma_px = 3; vs.emplace_back("edge floor 0.1 fill 3", o); }
    { auto o = base(); o.refine.max_false_ratio = 0.02; vs.emplace_back("false 0.02", o); }
    { auto o = base(); o.refine.max_false_ratio = 0.05; vs.emplace_back("false 0.05", o); }
    { auto o = base(); o.refine.residual_sigma_px = 3; vs.emplace_back("res sigma 3", o); }
    { auto o = base(); o.refine.mode = RefineMode::kNone; o.rbf.kernel = RbfKernel::kMatern32; vs.emplace_back("matern + mconf", o); }
    { auto o = base(); o.refine.evidence_sigma_px = 0; vs.emplace_back("no evidence", o); }
    { auto o = base(); o.refine.evidence_sigma_px = 2; vs.emplace_back("evidence 2", o); }
    { auto o = base(); o.refine.evidence_sigma_px = 8; vs.emplace_back("evidence 8", o); }
    { auto o = base(); o.refine.evidence_noise = 0.02; vs.emplace_back("evidence noise 0.02", o); }
    { auto o = base(); o.refine.evidence_noise = 0.005; vs.emplace_back("evidence noise 0.005", o); }
    { auto o = base(); o.refine.confidence = false; vs.emplace_back("evidence, no conf", o); }
    { auto o = base(); o.rbf.k_px = 96; vs.emplace_back("k 96", o); }
    const char* want = std::getenv("MIRRORCAP_DETAILS_VARIANTS");
    for (const auto& [name, o] : vs) {
      if (std::strcmp(want, "all") != 0 && name.find(want) == std::string::npos) continue;
      Print(name.c_str(), 2, Measure(*t, 2, o));
      if (c) { Print(name.c_str(), 11, Measure(*c, 11, o)); Print(name.c_str(), 6, Measure(*c, 6, o)); }
    }
  }
}
