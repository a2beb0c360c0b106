#pragma once
// Live cameras: one interface over the V4L2 and libcamera backends.
//
// A camera is opened, described (formats, frame sizes, frame intervals, controls), configured
// from a StreamRequest (the driver may adjust it: every adjustment is reported in
// StreamConfig::adjustments, never applied silently), started, and then read one buffer at a
// time: WaitFrame() hands out a borrowed driver buffer with the driver's sequence number and
// timestamp, Requeue() gives it back. Buffers are allocated and mapped once, in Configure().
// The capture loop around this is CapturePipeline (capture_pipeline.h).
//
// Thread-safety: a LiveCamera is thread-bound: one thread configures, starts, waits, requeues
// and stops it (CapturePipeline's capture thread while it runs). The free functions are
// reentrant.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>

namespace mirrorcap {

// V4L2 fourcc codes, used by both backends for the formats MirrorCap converts to BGR.
constexpr uint32_t MakeFourcc(char a, char b, char c, char d) {
  return static_cast<uint32_t>(a) | (static_cast<uint32_t>(b) << 8) |
         (static_cast<uint32_t>(c) << 16) | (static_cast<uint32_t>(d) << 24);
}
constexpr uint32_t kFourccYuyv = MakeFourcc('Y', 'U', 'Y', 'V');
constexpr uint32_t kFourccMjpeg = MakeFourcc('M', 'J', 'P', 'G');
constexpr uint32_t kFourccNv12 = MakeFourcc('N', 'V', '1', '2');
constexpr uint32_t kFourccGrey = MakeFourcc('G', 'R', 'E', 'Y');

std::string FourccToString(uint32_t fourcc);  // "YUYV"; non-printable bytes as '.'
// Parses a format name: yuyv, mjpeg (or mjpg), nv12, grey (or gray), or any 4-character
// fourcc. Throws InputError naming `context`.
uint32_t ParseFourcc(const std::string& name, const std::string& context);
bool IsConvertibleFourcc(uint32_t fourcc);  // YUYV, MJPG, NV12, GREY

struct FrameInterval {
  uint32_t numerator = 1;     // seconds per frame = numerator / denominator
  uint32_t denominator = 30;
  double Fps() const { return numerator ? static_cast<double>(denominator) / numerator : 0; }
};

struct FrameSizeCaps {
  cv::Size size;                         // pixels (for stepwise ranges: the maximum)
  cv::Size min_size;                     // equal to size for discrete sizes
  bool stepwise = false;                 // any size between min_size and size
  std::vector<FrameInterval> intervals;  // discrete intervals; empty when unknown
  double min_fps = 0, max_fps = 0;       // for stepwise/continuous intervals, Hz
};

struct FormatCaps {
  uint32_t fourcc = 0;
  std::string description;
  bool compressed = false;
  bool convertible = false;  // MirrorCap can convert it to BGR and record it
  std::vector<FrameSizeCaps> sizes;
};

enum class ControlType { kInteger, kBoolean, kMenu, kFloat, kButton, kOther };

struct ControlInfo {
  uint32_t id = 0;             // V4L2 control id, or libcamera control id
  std::string name;            // v4l2-ctl style (lowercase, '_'), or libcamera's name
  ControlType type = ControlType::kOther;
  double min = 0, max = 0, step = 0, default_value = 0;
  double value = 0;            // current value when it could be read
  bool readable = true;        // false when reading failed (value undefined)
  bool inactive = false;       // the driver flags it inactive (e.g. exposure while auto)
  bool read_only = false;
  std::vector<std::pair<int64_t, std::string>> menu;  // menu items: value, name
};

struct CameraDescription {
  std::string backend;  // "v4l2" or "libcamera"
  std::string id;       // device path (/dev/video0) or libcamera camera id
  std::string name;     // card / model name
  std::string driver;   // driver name and bus info, for messages
  std::vector<FormatCaps> formats;
  std::vector<ControlInfo> controls;
};

struct StreamRequest {
  uint32_t fourcc = 0;       // 0: the camera's current (V4L2) or default (libcamera) format
  cv::Size size{0, 0};       // pixels; 0x0: the current/default size
  double fps = 0;            // Hz; 0: the current/default rate
  // Driver buffers mapped once, >= 4. The capture thread copies and requeues each buffer at
  // once, so the pool adds no latency; it is the slack for a capture thread the OS did not
  // schedule in time (8 buffers: 267 ms at 30 fps).
  int buffer_count = 8;
  bool Check(std::string* why) const;
};

struct StreamConfig {
  uint32_t fourcc = 0;
  cv::Size size;
  int bytes_per_line = 0;   // of the first plane; 0 for compressed formats
  size_t image_bytes = 0;   // buffer size the driver asks for
  FrameInterval interval;   // the driver's frame interval
  double fps = 0;           // 1 / interval, Hz
  int buffer_count = 0;     // buffers actually allocated
  // What the driver changed, one line each ("size 1000x700 -> 1280x720"). Empty when the
  // request was granted as asked.
  std::vector<std::string> adjustments;
};

// One filled driver buffer, borrowed until Requeue(). `data` is valid until then.
struct RawFrame {
  const uint8_t* data = nullptr;
  size_t bytes = 0;            // bytes used (the JPEG size for MJPEG)
  uint32_t fourcc = 0;
  cv::Size size;
  int bytes_per_line = 0;
  uint32_t sequence = 0;       // driver sequence number; gaps are dropped frames
  int64_t timestamp_ns = 0;    // driver timestamp (CLOCK_MONOTONIC), ns
  bool driver_timestamp = true;  // false when the driver gave none and arrival time is used
  bool corrupt = false;        // the driver flagged the buffer as bad (still requeue it)
  int buffer_index = -1;
};

enum class WaitStatus {
  kFrame,       // *frame is filled; give it back with Requeue()
  kTimeout,     // no frame within the timeout
  kDeviceLost,  // the camera disappeared (ENODEV, unplugged)
  kError,       // another failure; *why says which
};

struct LockReport {
  bool ok = false;  // every automatic control found was switched off and its value held
  // "name=value" for each value held, and "auto_name=off" for each automatic mode turned off.
  std::vector<std::string> held;
  std::vector<std::string> problems;  // what could not be locked, one line each
};

class LiveCamera {
 public:
  virtual ~LiveCamera() = default;
  virtual const CameraDescription& Description() const = 0;
  // Negotiates and allocates the buffers. Throws InputError when the request cannot be met
  // at all (no convertible format, device gone). Not while started.
  virtual StreamConfig Configure(const StreamRequest& request) = 0;
  virtual const StreamConfig& Config() const = 0;
  // Current controls and values.
  virtual std::vector<ControlInfo> Controls() = 0;
  // Sets a control by name (as Controls() names it). Throws InputError for an unknown name,
  // an out-of-range value or a refusal by the driver.
  virtual void SetControl(const std::string& name, double value) = 0;
  // Turns off automatic exposure, gain and white balance and holds their current values.
  // V4L2 may be called before or after Start(); libcamera applies it from the next request.
  virtual LockReport LockExposureAndWhiteBalance() = 0;
  // Current values of the exposure/gain/white-balance controls, for the take's metadata.
  virtual std::vector<std::pair<std::string, double>> ExposureControlValues() = 0;

  virtual void Start() = 0;  // throws InputError
  // Hot path: no exceptions. Waits at most timeout_ms for the next filled buffer.
  virtual WaitStatus WaitFrame(int timeout_ms, RawFrame* frame, std::string* why) = 0;
  virtual void Requeue(const RawFrame& frame) = 0;
  virtual void Stop() = 0;  // returns every buffer to the camera; safe to call twice
};

struct EnumerateOptions {
  bool v4l2 = true;
  bool libcamera = true;
  // Extra V4L2 device nodes to probe besides /dev/video*; the MIRRORCAP_V4L2_DEVICES
  // environment variable (':'-separated) adds more.
  std::vector<std::string> extra_v4l2_paths;
};

// Every capture camera found; nodes that are not video capture devices (UVC metadata nodes,
// encoders) are left out. Never throws for a device that cannot be opened: it is skipped.
std::vector<CameraDescription> EnumerateCameras(const EnumerateOptions& options = {});

// A device starting with '/' is a V4L2 node; anything else is a libcamera camera id.
// Throws InputError naming the device when it cannot be opened.
std::unique_ptr<LiveCamera> OpenCamera(const std::string& device);

}  // namespace mirrorcap
