#include "v4l2_camera.h"

#include <fcntl.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <ctime>
#include <numeric>

#include <spdlog/spdlog.h>

#include "mirrorcap/common/errors.h"
#include "mirrorcap/live/pixel_convert.h"

namespace mirrorcap::live_internal {

namespace {

std::string Errno(int e) { return std::strerror(e); }

// v4l2-ctl's control names: lowercase, runs of other characters become one '_'.
std::string ControlName(const char* label) {
  std::string out;
  for (const char* p = label; *p; ++p) {
    const unsigned char c = static_cast<unsigned char>(*p);
    if (std::isalnum(c)) {
      out += static_cast<char>(std::tolower(c));
    } else if (!out.empty() && out.back() != '_') {
      out += '_';
    }
  }
  while (!out.empty() && out.back() == '_') out.pop_back();
  return out;
}

std::string SizeString(cv::Size s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

int64_t NowMonotonicNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

}  // namespace

V4l2Camera::V4l2Camera(const std::string& path) {
  description_.backend = "v4l2";
  description_.id = path;
  fd_ = ::open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw InputError(path + ": cannot open video device: " + Errno(errno));
  v4l2_capability cap{};
  if (int e = Ioctl(VIDIOC_QUERYCAP, &cap)) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(path + ": not a V4L2 device (VIDIOC_QUERYCAP: " + Errno(e) + ")");
  }
  const uint32_t caps = (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps
                                                                   : cap.capabilities;
  if (!(caps & V4L2_CAP_VIDEO_CAPTURE) || !(caps & V4L2_CAP_STREAMING)) {
    ::close(fd_);
    fd_ = -1;
    throw InputError(path + ": not a streaming video capture device (a metadata or output "
                            "node?)");
  }
  description_.name = reinterpret_cast<const char*>(cap.card);
  description_.driver = std::string(reinterpret_cast<const char*>(cap.driver)) + " at " +
                        reinterpret_cast<const char*>(cap.bus_info);
  description_.formats = EnumerateFormats();
  description_.controls = QueryControls();
}

V4l2Camera::~V4l2Camera() {
  Stop();
  FreeBuffers();
  if (fd_ >= 0) ::close(fd_);
}

int V4l2Camera::Ioctl(unsigned long request, void* arg) const {
  int r;
  do {
    r = ::ioctl(fd_, request, arg);
  } while (r < 0 && errno == EINTR);
  return r < 0 ? errno : 0;
}

std::vector<FormatCaps> V4l2Camera::EnumerateFormats() const {
  std::vector<FormatCaps> formats;
  for (uint32_t i = 0;; ++i) {
    v4l2_fmtdesc desc{};
    desc.index = i;
    desc.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (Ioctl(VIDIOC_ENUM_FMT, &desc)) break;
    FormatCaps f;
    f.fourcc = desc.pixelformat;
    f.description = reinterpret_cast<const char*>(desc.description);
    f.compressed = desc.flags & V4L2_FMT_FLAG_COMPRESSED;
    f.convertible = IsConvertibleFourcc(f.fourcc);
    for (uint32_t j = 0;; ++j) {
      v4l2_frmsizeenum fs{};
      fs.index = j;
      fs.pixel_format = f.fourcc;
      if (Ioctl(VIDIOC_ENUM_FRAMESIZES, &fs)) break;
      FrameSizeCaps s;
      if (fs.type == V4L2_FRMSIZE_TYPE_DISCRETE) {
        s.size = s.min_size = {static_cast<int>(fs.discrete.width),
                               static_cast<int>(fs.discrete.height)};
      } else {
        s.stepwise = true;
        s.min_size = {static_cast<int>(fs.stepwise.min_width),
                      static_cast<int>(fs.stepwise.min_height)};
        s.size = {static_cast<int>(fs.stepwise.max_width),
                  static_cast<int>(fs.stepwise.max_height)};
      }
      for (uint32_t k = 0;; ++k) {
        v4l2_frmivalenum fi{};
        fi.index = k;
        fi.pixel_format = f.fourcc;
        fi.width = s.size.width;
        fi.height = s.size.height;
        if (Ioctl(VIDIOC_ENUM_FRAMEINTERVALS, &fi)) break;
        if (fi.type == V4L2_FRMIVAL_TYPE_DISCRETE) {
          s.intervals.push_back({fi.discrete.numerator, fi.discrete.denominator});
        } else {
          const FrameInterval lo{fi.stepwise.min.numerator, fi.stepwise.min.denominator};
          const FrameInterval hi{fi.stepwise.max.numerator, fi.stepwise.max.denominator};
          s.max_fps = lo.Fps();
          s.min_fps = hi.Fps();
          break;
        }
      }
      f.sizes.push_back(s);
      if (fs.type != V4L2_FRMSIZE_TYPE_DISCRETE) break;
    }
    formats.push_back(f);
  }
  return formats;
}

std::vector<ControlInfo> V4l2Camera::QueryControls() const {
  std::vector<ControlInfo> controls;
  v4l2_queryctrl q{};
  q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
  while (Ioctl(VIDIOC_QUERYCTRL, &q) == 0) {
    const uint32_t id = q.id;
    if (!(q.flags & V4L2_CTRL_FLAG_DISABLED) && q.type != V4L2_CTRL_TYPE_CTRL_CLASS) {
      ControlInfo c;
      c.id = id;
      c.name = ControlName(reinterpret_cast<const char*>(q.name));
      switch (q.type) {
        case V4L2_CTRL_TYPE_INTEGER:
        case V4L2_CTRL_TYPE_INTEGER64: c.type = ControlType::kInteger; break;
        case V4L2_CTRL_TYPE_BOOLEAN: c.type = ControlType::kBoolean; break;
        case V4L2_CTRL_TYPE_MENU:
        case V4L2_CTRL_TYPE_INTEGER_MENU: c.type = ControlType::kMenu; break;
        case V4L2_CTRL_TYPE_BUTTON: c.type = ControlType::kButton; break;
        default: c.type = ControlType::kOther;
      }
      c.min = q.minimum;
      c.max = q.maximum;
      c.step = q.step;
      c.default_value = q.default_value;
      c.inactive = q.flags & V4L2_CTRL_FLAG_INACTIVE;
      c.read_only = q.flags & V4L2_CTRL_FLAG_READ_ONLY;
      if (c.type == ControlType::kMenu) {
        for (int64_t m = q.minimum; m <= q.maximum; ++m) {
          v4l2_querymenu qm{};
          qm.id = id;
          qm.index = static_cast<uint32_t>(m);
          if (Ioctl(VIDIOC_QUERYMENU, &qm)) continue;
          c.menu.emplace_back(m, q.type == V4L2_CTRL_TYPE_MENU
                                     ? std::string(reinterpret_cast<const char*>(qm.name))
                                     : std::to_string(qm.value));
        }
      }
      int64_t v = 0;
      c.readable = c.type != ControlType::kButton && GetControl(id, &v);
      c.value = static_cast<double>(v);
      controls.push_back(c);
    }
    q = {};
    q.id = id | V4L2_CTRL_FLAG_NEXT_CTRL;
  }
  return controls;
}

bool V4l2Camera::GetControl(uint32_t id, int64_t* value) const {
  v4l2_control c{};
  c.id = id;
  if (Ioctl(VIDIOC_G_CTRL, &c)) return false;
  *value = c.value;
  return true;
}

int V4l2Camera::SetControlId(uint32_t id, int64_t value) const {
  v4l2_control c{};
  c.id = id;
  c.value = static_cast<int32_t>(value);
  return Ioctl(VIDIOC_S_CTRL, &c);
}

const ControlInfo* V4l2Camera::FindControl(uint32_t id,
                                           const std::vector<ControlInfo>& controls) const {
  for (const ControlInfo& c : controls)
    if (c.id == id) return &c;
  return nullptr;
}

std::vector<ControlInfo> V4l2Camera::Controls() {
  description_.controls = QueryControls();
  return description_.controls;
}

void V4l2Camera::SetControl(const std::string& name, double value) {
  const std::vector<ControlInfo> controls = Controls();
  auto it = std::find_if(controls.begin(), controls.end(),
                         [&](const ControlInfo& c) { return c.name == name; });
  Require(it != controls.end(), Where(), "no control named '" + name + "'");
  Require(!it->read_only, Where(), "control '" + name + "' is read-only");
  Require(value >= it->min && value <= it->max, Where(),
          "control '" + name + "' value " + std::to_string(value) + " is outside " +
              std::to_string(static_cast<int64_t>(it->min)) + ".." +
              std::to_string(static_cast<int64_t>(it->max)));
  if (int e = SetControlId(it->id, std::llround(value)))
    throw InputError(Where() + ": cannot set control '" + name + "': " + Errno(e));
}

LockReport V4l2Camera::LockExposureAndWhiteBalance() {
  LockReport report;
  std::vector<ControlInfo> controls = Controls();
  auto name_of = [&](uint32_t id) {
    const ControlInfo* c = FindControl(id, controls);
    return c ? c->name : std::to_string(id);
  };
  // Reads the current value of `value_id`, switches `auto_id` to `manual`, and writes the
  // value back so the camera holds it (some drivers reset it when leaving auto mode).
  auto lock = [&](uint32_t auto_id, int64_t manual, std::vector<uint32_t> value_ids) {
    const ControlInfo* a = FindControl(auto_id, controls);
    std::vector<std::pair<uint32_t, int64_t>> held;
    for (uint32_t vid : value_ids) {
      int64_t v;
      if (FindControl(vid, controls) && GetControl(vid, &v)) held.emplace_back(vid, v);
    }
    if (a) {
      if (int e = SetControlId(auto_id, manual)) {
        report.problems.push_back("cannot switch off " + a->name + ": " + Errno(e));
        return;
      }
      int64_t back = -1;
      if (!GetControl(auto_id, &back) || back != manual) {
        report.problems.push_back(a->name + " did not stay at " + std::to_string(manual));
        return;
      }
      report.held.push_back(a->name + "=" + std::to_string(manual));
    }
    for (auto [vid, v] : held) {
      if (int e = SetControlId(vid, v)) {
        report.problems.push_back("cannot hold " + name_of(vid) + "=" + std::to_string(v) + ": " +
                                  Errno(e));
        continue;
      }
      int64_t back = 0;
      if (!GetControl(vid, &back) || back != v) {
        report.problems.push_back(name_of(vid) + " reads back " + std::to_string(back) +
                                  " after setting " + std::to_string(v));
        continue;
      }
      report.held.push_back(name_of(vid) + "=" + std::to_string(v));
    }
  };
  if (const ControlInfo* ae = FindControl(V4L2_CID_EXPOSURE_AUTO, controls)) {
    int64_t manual = V4L2_EXPOSURE_MANUAL;
    const bool has_manual = std::any_of(ae->menu.begin(), ae->menu.end(), [](const auto& m) {
      return m.first == V4L2_EXPOSURE_MANUAL;
    });
    if (!has_manual) {
      manual = V4L2_EXPOSURE_SHUTTER_PRIORITY;
      report.problems.push_back(ae->name + " has no manual mode; using shutter priority");
    }
    lock(V4L2_CID_EXPOSURE_AUTO, manual, {V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CID_EXPOSURE});
  } else {
    lock(0, 0, {V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CID_EXPOSURE});
  }
  // Dynamic frame rate in low light would change the exposure period too.
  if (FindControl(V4L2_CID_EXPOSURE_AUTO_PRIORITY, controls))
    lock(V4L2_CID_EXPOSURE_AUTO_PRIORITY, 0, {});
  lock(V4L2_CID_AUTOGAIN, 0, {V4L2_CID_GAIN, V4L2_CID_ANALOGUE_GAIN});
  if (FindControl(V4L2_CID_AUTO_N_PRESET_WHITE_BALANCE, controls))
    lock(V4L2_CID_AUTO_N_PRESET_WHITE_BALANCE, V4L2_WHITE_BALANCE_MANUAL, {});
  lock(V4L2_CID_AUTO_WHITE_BALANCE, 0,
       {V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CID_RED_BALANCE, V4L2_CID_BLUE_BALANCE});
  if (!FindControl(V4L2_CID_EXPOSURE_AUTO, controls) && !FindControl(V4L2_CID_AUTOGAIN, controls) &&
      !FindControl(V4L2_CID_AUTO_WHITE_BALANCE, controls)) {
    report.problems.push_back("the device has no automatic exposure, gain or white balance "
                              "controls (nothing to lock)");
  }
  report.ok = report.problems.empty();
  description_.controls = QueryControls();
  return report;
}

std::vector<std::pair<std::string, double>> V4l2Camera::ExposureControlValues() {
  static const uint32_t kIds[] = {
      V4L2_CID_EXPOSURE_AUTO,  V4L2_CID_EXPOSURE_ABSOLUTE,  V4L2_CID_EXPOSURE,
      V4L2_CID_EXPOSURE_AUTO_PRIORITY, V4L2_CID_AUTOGAIN,  V4L2_CID_GAIN,
      V4L2_CID_ANALOGUE_GAIN,  V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CID_AUTO_N_PRESET_WHITE_BALANCE,
      V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CID_RED_BALANCE, V4L2_CID_BLUE_BALANCE};
  std::vector<std::pair<std::string, double>> out;
  for (uint32_t id : kIds) {
    const ControlInfo* c = FindControl(id, description_.controls);
    int64_t v;
    if (c && GetControl(id, &v)) out.emplace_back(c->name, static_cast<double>(v));
  }
  return out;
}

void V4l2Camera::FreeBuffers() {
  for (Buffer& b : buffers_)
    if (b.start && b.start != MAP_FAILED) ::munmap(b.start, b.length);
  if (!buffers_.empty() && fd_ >= 0 && !lost_) {
    v4l2_requestbuffers req{};
    req.count = 0;
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    Ioctl(VIDIOC_REQBUFS, &req);
  }
  buffers_.clear();
}

StreamConfig V4l2Camera::Configure(const StreamRequest& request) {
  std::string why;
  Require(request.Check(&why), Where(), why);
  Require(!streaming_, Where(), "cannot configure while streaming");
  FreeBuffers();
  StreamConfig cfg;

  v4l2_format fmt{};
  fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (int e = Ioctl(VIDIOC_G_FMT, &fmt)) throw InputError(Where() + ": VIDIOC_G_FMT: " + Errno(e));
  uint32_t want_fourcc = request.fourcc ? request.fourcc : fmt.fmt.pix.pixelformat;
  if (!request.fourcc && !IsConvertibleFourcc(want_fourcc)) {
    // The current format is one MirrorCap cannot use: ask for the first one it can.
    for (const FormatCaps& f : description_.formats)
      if (f.convertible) {
        want_fourcc = f.fourcc;
        break;
      }
  }
  const cv::Size want_size = request.size.area() > 0
                                 ? request.size
                                 : cv::Size(static_cast<int>(fmt.fmt.pix.width),
                                            static_cast<int>(fmt.fmt.pix.height));
  fmt.fmt.pix.pixelformat = want_fourcc;
  fmt.fmt.pix.width = want_size.width;
  fmt.fmt.pix.height = want_size.height;
  fmt.fmt.pix.field = V4L2_FIELD_NONE;
  fmt.fmt.pix.bytesperline = 0;
  fmt.fmt.pix.sizeimage = 0;
  if (int e = Ioctl(VIDIOC_S_FMT, &fmt))
    throw InputError(Where() + ": VIDIOC_S_FMT refused " + FourccToString(want_fourcc) + " " +
                     SizeString(want_size) + ": " + Errno(e));
  cfg.fourcc = fmt.fmt.pix.pixelformat;
  cfg.size = {static_cast<int>(fmt.fmt.pix.width), static_cast<int>(fmt.fmt.pix.height)};
  cfg.bytes_per_line = static_cast<int>(fmt.fmt.pix.bytesperline);
  cfg.image_bytes = fmt.fmt.pix.sizeimage;
  if (cfg.fourcc != want_fourcc)
    cfg.adjustments.push_back("format " + FourccToString(want_fourcc) + " -> " +
                              FourccToString(cfg.fourcc));
  if (cfg.size != want_size)
    cfg.adjustments.push_back("size " + SizeString(want_size) + " -> " + SizeString(cfg.size));
  Require(IsConvertibleFourcc(cfg.fourcc), Where(),
          "the driver gives format " + FourccToString(cfg.fourcc) +
              ", which MirrorCap cannot convert (use yuyv, mjpeg, nv12 or grey)");
  Require(fmt.fmt.pix.field == V4L2_FIELD_NONE || fmt.fmt.pix.field == V4L2_FIELD_ANY, Where(),
          "interlaced video is not supported (field " + std::to_string(fmt.fmt.pix.field) + ")");
  if (cfg.fourcc != kFourccMjpeg) {
    const int min_bpl = cfg.fourcc == kFourccYuyv ? 2 * cfg.size.width : cfg.size.width;
    if (cfg.bytes_per_line < min_bpl) cfg.bytes_per_line = min_bpl;
    const size_t need = MinimumImageBytes(cfg.fourcc, cfg.size, cfg.bytes_per_line);
    Require(cfg.image_bytes >= need, Where(),
            "driver buffer size " + std::to_string(cfg.image_bytes) + " is below the " +
                std::to_string(need) + " bytes the format needs");
  } else {
    cfg.bytes_per_line = 0;
  }

  v4l2_streamparm parm{};
  parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  const bool parm_ok = Ioctl(VIDIOC_G_PARM, &parm) == 0;
  const bool settable = parm_ok && (parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME);
  if (request.fps > 0) {
    if (settable) {
      const uint32_t den = static_cast<uint32_t>(std::llround(request.fps * 1000));
      const uint32_t g = std::gcd(1000u, den);
      parm.parm.capture.timeperframe.numerator = 1000 / g;
      parm.parm.capture.timeperframe.denominator = den / g;
      if (int e = Ioctl(VIDIOC_S_PARM, &parm))
        throw InputError(Where() + ": VIDIOC_S_PARM: " + Errno(e));
      Ioctl(VIDIOC_G_PARM, &parm);
    } else {
      cfg.adjustments.push_back("frame rate cannot be set on this device; it runs at its own rate");
    }
  }
  cfg.interval = {parm.parm.capture.timeperframe.numerator,
                  parm.parm.capture.timeperframe.denominator};
  cfg.fps = parm_ok ? cfg.interval.Fps() : 0;
  if (request.fps > 0 && settable && std::abs(cfg.fps - request.fps) > 0.005 * request.fps) {
    char line[96];
    std::snprintf(line, sizeof line, "fps %.3f -> %.3f", request.fps, cfg.fps);
    cfg.adjustments.emplace_back(line);
  }

  v4l2_requestbuffers req{};
  req.count = static_cast<uint32_t>(request.buffer_count);
  req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  req.memory = V4L2_MEMORY_MMAP;
  if (int e = Ioctl(VIDIOC_REQBUFS, &req))
    throw InputError(Where() + ": mmap streaming refused (VIDIOC_REQBUFS: " + Errno(e) + ")");
  Require(req.count >= 2, Where(), "the driver grants only " + std::to_string(req.count) +
                                       " buffer(s); at least 2 are needed");
  cfg.buffer_count = static_cast<int>(req.count);
  if (cfg.buffer_count != request.buffer_count)
    cfg.adjustments.push_back("buffers " + std::to_string(request.buffer_count) + " -> " +
                              std::to_string(cfg.buffer_count));
  buffers_.resize(req.count);
  for (uint32_t i = 0; i < req.count; ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = i;
    if (int e = Ioctl(VIDIOC_QUERYBUF, &b)) {
      FreeBuffers();
      throw InputError(Where() + ": VIDIOC_QUERYBUF: " + Errno(e));
    }
    buffers_[i].length = b.length;
    buffers_[i].start = ::mmap(nullptr, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_,
                               b.m.offset);
    if (buffers_[i].start == MAP_FAILED) {
      const int e = errno;
      buffers_[i].start = nullptr;
      FreeBuffers();
      throw InputError(Where() + ": cannot map buffer " + std::to_string(i) + ": " + Errno(e));
    }
  }
  for (const std::string& a : cfg.adjustments) spdlog::info("{}: driver adjusted {}", Where(), a);
  config_ = cfg;
  return cfg;
}

void V4l2Camera::Start() {
  Require(!buffers_.empty(), Where(), "Start() before Configure()");
  if (streaming_) return;
  for (size_t i = 0; i < buffers_.size(); ++i) {
    v4l2_buffer b{};
    b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    b.memory = V4L2_MEMORY_MMAP;
    b.index = static_cast<uint32_t>(i);
    if (int e = Ioctl(VIDIOC_QBUF, &b)) throw InputError(Where() + ": VIDIOC_QBUF: " + Errno(e));
  }
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  if (int e = Ioctl(VIDIOC_STREAMON, &type))
    throw InputError(Where() + ": VIDIOC_STREAMON: " + Errno(e));
  streaming_ = true;
}

WaitStatus V4l2Camera::WaitFrame(int timeout_ms, RawFrame* frame, std::string* why) {
  if (lost_) return WaitStatus::kDeviceLost;
  pollfd p{fd_, POLLIN, 0};
  const int r = ::poll(&p, 1, timeout_ms);
  if (r < 0) {
    if (errno == EINTR) return WaitStatus::kTimeout;
    *why = "poll: " + Errno(errno);
    return WaitStatus::kError;
  }
  if (r == 0) return WaitStatus::kTimeout;
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  if (int e = Ioctl(VIDIOC_DQBUF, &b)) {
    if (e == EAGAIN) return WaitStatus::kTimeout;
    // A vanished device answers ENODEV here or only to the next ioctl; ask once more.
    v4l2_capability cap{};
    if (e == ENODEV || Ioctl(VIDIOC_QUERYCAP, &cap) == ENODEV) {
      lost_ = true;
      *why = Where() + ": device disappeared (ENODEV)";
      return WaitStatus::kDeviceLost;
    }
    *why = Where() + ": VIDIOC_DQBUF: " + Errno(e);
    return WaitStatus::kError;
  }
  frame->buffer_index = static_cast<int>(b.index);
  frame->data = static_cast<const uint8_t*>(buffers_.at(b.index).start);
  frame->bytes = std::min<size_t>(b.bytesused, buffers_[b.index].length);
  frame->fourcc = config_.fourcc;
  frame->size = config_.size;
  frame->bytes_per_line = config_.bytes_per_line;
  frame->sequence = b.sequence;
  const uint32_t ts_type = b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK;
  frame->driver_timestamp = ts_type == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC &&
                            (b.timestamp.tv_sec != 0 || b.timestamp.tv_usec != 0);
  frame->timestamp_ns = frame->driver_timestamp
                            ? static_cast<int64_t>(b.timestamp.tv_sec) * 1000000000 +
                                  static_cast<int64_t>(b.timestamp.tv_usec) * 1000
                            : NowMonotonicNs();
  frame->corrupt = b.flags & V4L2_BUF_FLAG_ERROR;
  return WaitStatus::kFrame;
}

void V4l2Camera::Requeue(const RawFrame& frame) {
  if (!streaming_ || lost_ || frame.buffer_index < 0) return;
  v4l2_buffer b{};
  b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  b.memory = V4L2_MEMORY_MMAP;
  b.index = static_cast<uint32_t>(frame.buffer_index);
  if (int e = Ioctl(VIDIOC_QBUF, &b)) {
    if (e == ENODEV) lost_ = true;
    spdlog::warn("{}: VIDIOC_QBUF {}: {}", Where(), frame.buffer_index, Errno(e));
  }
}

void V4l2Camera::Stop() {
  if (!streaming_) return;
  streaming_ = false;
  if (lost_) return;
  int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
  Ioctl(VIDIOC_STREAMOFF, &type);  // returns every queued and done buffer to the driver
}

}  // namespace mirrorcap::live_internal
