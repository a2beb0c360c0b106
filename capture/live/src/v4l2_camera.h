#pragma once
// V4L2 capture device (mmap streaming). Private to mirrorcap_live; use OpenCamera().
//
// Talks to the kernel API directly (open/ioctl/mmap/poll). libv4l2 is deliberately not used:
// its format emulation would hide the camera's own format (MirrorCap records the MJPEG
// bitstream exactly as the camera sent it and converts the raw formats itself), and its
// wrappers issue raw syscalls that an LD_PRELOAD emulation cannot see.
// Thread-safety: thread-bound (see LiveCamera).

#include <linux/videodev2.h>

#include <string>
#include <vector>

#include "mirrorcap/live/live_camera.h"

namespace mirrorcap::live_internal {

class V4l2Camera : public LiveCamera {
 public:
  // Opens `path` and reads its capabilities, formats and controls. Throws InputError when
  // the node cannot be opened or is not a streaming video capture device.
  explicit V4l2Camera(const std::string& path);
  ~V4l2Camera() override;
  V4l2Camera(const V4l2Camera&) = delete;
  V4l2Camera& operator=(const V4l2Camera&) = delete;

  const CameraDescription& Description() const override { return description_; }
  StreamConfig Configure(const StreamRequest& request) override;
  const StreamConfig& Config() const override { return config_; }
  std::vector<ControlInfo> Controls() override;
  void SetControl(const std::string& name, double value) override;
  LockReport LockExposureAndWhiteBalance() override;
  std::vector<std::pair<std::string, double>> ExposureControlValues() override;
  void Start() override;
  WaitStatus WaitFrame(int timeout_ms, RawFrame* frame, std::string* why) override;
  void Requeue(const RawFrame& frame) override;
  void Stop() override;

 private:
  struct Buffer {
    void* start = nullptr;
    size_t length = 0;
  };
  int Ioctl(unsigned long request, void* arg) const;  // retries EINTR; returns errno or 0
  std::vector<FormatCaps> EnumerateFormats() const;
  std::vector<ControlInfo> QueryControls() const;
  const ControlInfo* FindControl(uint32_t id, const std::vector<ControlInfo>& controls) const;
  bool GetControl(uint32_t id, int64_t* value) const;
  int SetControlId(uint32_t id, int64_t value) const;  // errno or 0
  void FreeBuffers();
  std::string Where() const { return description_.id; }

  int fd_ = -1;
  CameraDescription description_;
  StreamConfig config_;
  std::vector<Buffer> buffers_;
  bool streaming_ = false;
  bool lost_ = false;
};

}  // namespace mirrorcap::live_internal
