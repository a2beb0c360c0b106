#pragma once
// A FrameSource over rendered synthetic frames (cached), with their truth.

#include <map>
#include <memory>

#include "mirrorcap/capture/frame_source.h"
#include "tracking_synth.h"

namespace mirrorcap::synth {

class MemorySource : public FrameSource {
 public:
  MemorySource(const SynthScene& scene, int frames, double dt) : scene_(scene), n_(frames), dt_(dt) {}
  // From frame `from` on, scene time runs `extra` ahead (a sudden jump).
  void SetTimeWarp(int from, double extra) { warp_from_ = from; warp_ = extra; }
  double Time(int i) const { return i * dt_ + (i >= warp_from_ ? warp_ : 0.0); }
  int FrameCount() const override { return n_; }
  double Fps() const override { return 30; }
  cv::Size FrameSize() const override { return scene_.rig.image_size; }
  double TimestampS(int i) const override { return i / 30.0; }
  std::string Describe() const override { return "synthetic scene"; }
  Frame Read(int i) override {
    Require(i >= 0 && i < n_, "synthetic scene", "frame " + std::to_string(i) + " out of range");
    auto it = cache_.find(i);
    if (it == cache_.end()) it = cache_.emplace(i, scene_.Render(Time(i), i)).first;
    return Frame{it->second, i, i / 30.0};
  }
  SynthTruth truth(int i) const { return scene_.Truth(Time(i)); }

 private:
  const SynthScene& scene_;
  int n_;
  double dt_;
  int warp_from_ = 1 << 30;
  double warp_ = 0;
  std::map<int, cv::Mat> cache_;
};

}  // namespace mirrorcap::synth
