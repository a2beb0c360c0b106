// An emulated V4L2 capture device, loaded with LD_PRELOAD, so that MirrorCap's real V4L2
// backend (open/ioctl/mmap/poll) runs in CI without a camera or a kernel module.
//
// It claims the device paths in FAKE_V4L2_PATHS (':'-separated, default /dev/fake-video0) and
// answers the ioctls a capture program uses on them; every other file descriptor and path goes
// to the real libc. What it emulates, and what it does not, is listed in docs/live_capture.md.
// Behaviour is read from the environment when the device is opened:
//   FAKE_V4L2_FORMATS   fourccs offered, default MJPG,YUYV,NV12,GREY
//   FAKE_V4L2_SIZES     discrete frame sizes, default 640x480,1280x720,1920x1080
//   FAKE_V4L2_FPS       discrete frame rates (every size), default 30,15
//   FAKE_V4L2_MIN_BUFFERS / FAKE_V4L2_MAX_BUFFERS  REQBUFS clamps, default 2 / 32
//   FAKE_V4L2_PAD_BYTES extra bytes at the end of each line of raw formats, default 0
//   FAKE_V4L2_SOURCE    a video or image folder to show (OpenCV reads it); default a pattern
//   FAKE_V4L2_PATTERN_FRAMES  distinct frames rendered and cycled, default 30
//   FAKE_V4L2_SKIP_SEQ  sequence numbers the "sensor" loses (comma list): a missed frame
//   FAKE_V4L2_VANISH_AFTER  the device disappears (ENODEV) after this many frames
//   FAKE_V4L2_NO_AUTO   when set, no automatic exposure/gain/white-balance controls
//   FAKE_V4L2_DROP_WHEN_STARVED  1: a frame due when no buffer is queued is dropped (a real
//                       driver); default 0: it waits for a buffer, so results do not depend
//                       on the test machine keeping up with the wall clock
// Frames are produced on the device's own clock (one per period after STREAMON) into queued
// buffers; a frame that finds no queued buffer waits for one (or, with
// FAKE_V4L2_DROP_WHEN_STARVED=1, is lost and its sequence number skipped, as in a real
// driver). Automatic exposure and gain drift over time while enabled and scale the
// luma of the raw formats, so an exposure lock shows in the pixels.

#include <dlfcn.h>
#include <fcntl.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

namespace {

template <typename F>
F Real(const char* name) {
  static_assert(sizeof(F) == sizeof(void*));
  void* p = dlsym(RTLD_NEXT, name);
  F f;
  std::memcpy(&f, &p, sizeof f);
  return f;
}

using OpenFn = int (*)(const char*, int, ...);
using OpenatFn = int (*)(int, const char*, int, ...);
using CloseFn = int (*)(int);
using IoctlFn = int (*)(int, unsigned long, ...);
using MmapFn = void* (*)(void*, size_t, int, int, int, off_t);
using MunmapFn = int (*)(void*, size_t);
using PollFn = int (*)(struct pollfd*, nfds_t, int);

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= s.size()) {
    size_t end = std::min(s.find(sep, start), s.size());
    if (end > start) out.push_back(s.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

std::string Env(const char* name, const char* fallback) {
  const char* v = std::getenv(name);
  return v && *v ? v : fallback;
}

int64_t NowNs() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

uint32_t Fourcc(const std::string& s) {
  std::string f = s;
  f.resize(4, ' ');
  return v4l2_fourcc(f[0], f[1], f[2], f[3]);
}

struct Control {
  v4l2_queryctrl q{};
  int64_t value = 0;
  std::vector<std::pair<uint32_t, std::string>> menu;
};

struct Buffer {
  uint8_t* mem = nullptr;
  size_t length = 0;
  bool queued = false;
  bool done = false;
  uint32_t bytesused = 0, sequence = 0;
  int64_t timestamp_ns = 0;
};

struct Device {
  std::mutex mutex;
  std::vector<uint32_t> formats;
  std::vector<cv::Size> sizes;
  std::vector<int> fps_list;
  int min_buffers = 2, max_buffers = 32, pad = 0, pattern_frames = 30;
  std::string source;
  std::set<uint32_t> skip;
  int64_t vanish_after = -1;
  bool vanished = false;

  v4l2_pix_format pix{};
  int fps = 30;
  std::vector<Buffer> buffers;
  size_t buffer_stride = 0;  // page-aligned
  std::deque<int> queued, done;
  bool streaming = false;
  int64_t t0 = 0;
  uint32_t next_seq = 0;
  int64_t produced = 0;
  bool drop_when_starved = false;  // FAKE_V4L2_DROP_WHEN_STARVED
  std::vector<std::vector<uint8_t>> rendered;  // pattern frames in the current format
  std::vector<Control> controls;               // sorted by id
  int64_t open_ns = 0;

  Control* Find(uint32_t id) {
    for (Control& c : controls)
      if (c.q.id == id) return &c;
    return nullptr;
  }
  bool Auto(uint32_t id, int64_t auto_value) {
    Control* c = Find(id);
    return c && c->value == auto_value;
  }
  // The automatic algorithms' current values: slow drifts, as a scene would cause.
  int64_t Current(uint32_t id, int64_t t_ns) {
    Control* c = Find(id);
    if (!c) return 0;
    const double t = (t_ns - open_ns) / 1e9;
    if (id == V4L2_CID_EXPOSURE_ABSOLUTE && Auto(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY))
      return std::lround(250 + 120 * std::sin(2 * M_PI * t / 1.5));
    if (id == V4L2_CID_GAIN && Auto(V4L2_CID_AUTOGAIN, 1))
      return std::lround(100 + 30 * std::sin(2 * M_PI * t / 2.3));
    if (id == V4L2_CID_WHITE_BALANCE_TEMPERATURE && Auto(V4L2_CID_AUTO_WHITE_BALANCE, 1))
      return std::lround(4600 + 500 * std::sin(2 * M_PI * t / 3.1));
    return c->value;
  }
};

std::mutex g_mutex;
std::map<int, std::shared_ptr<Device>> g_devices;

std::shared_ptr<Device> FindDevice(int fd) {
  std::lock_guard lock(g_mutex);
  auto it = g_devices.find(fd);
  return it == g_devices.end() ? nullptr : it->second;
}

bool IsFakePath(const char* path) {
  if (!path) return false;
  for (const std::string& p : Split(Env("FAKE_V4L2_PATHS", "/dev/fake-video0"), ':'))
    if (p == path) return true;
  return false;
}

void AddControl(Device& d, uint32_t id, uint32_t type, const char* name, int64_t min, int64_t max,
                int64_t step, int64_t def, std::vector<std::pair<uint32_t, std::string>> menu = {}) {
  Control c;
  c.q.id = id;
  c.q.type = type;
  std::snprintf(reinterpret_cast<char*>(c.q.name), sizeof c.q.name, "%s", name);
  c.q.minimum = static_cast<int32_t>(min);
  c.q.maximum = static_cast<int32_t>(max);
  c.q.step = static_cast<uint32_t>(step);
  c.q.default_value = static_cast<int32_t>(def);
  c.value = def;
  c.menu = std::move(menu);
  d.controls.push_back(c);
}

std::shared_ptr<Device> MakeDevice() {
  auto d = std::make_shared<Device>();
  for (const std::string& f : Split(Env("FAKE_V4L2_FORMATS", "MJPG,YUYV,NV12,GREY"), ','))
    d->formats.push_back(Fourcc(f));
  for (const std::string& s : Split(Env("FAKE_V4L2_SIZES", "640x480,1280x720,1920x1080"), ',')) {
    int w = 0, h = 0;
    if (std::sscanf(s.c_str(), "%dx%d", &w, &h) == 2) d->sizes.push_back({w, h});
  }
  for (const std::string& f : Split(Env("FAKE_V4L2_FPS", "30,15"), ',')) d->fps_list.push_back(std::atoi(f.c_str()));
  std::sort(d->fps_list.rbegin(), d->fps_list.rend());
  d->min_buffers = std::atoi(Env("FAKE_V4L2_MIN_BUFFERS", "2").c_str());
  d->max_buffers = std::atoi(Env("FAKE_V4L2_MAX_BUFFERS", "32").c_str());
  d->pad = std::atoi(Env("FAKE_V4L2_PAD_BYTES", "0").c_str());
  d->pattern_frames = std::max(1, std::atoi(Env("FAKE_V4L2_PATTERN_FRAMES", "30").c_str()));
  d->source = Env("FAKE_V4L2_SOURCE", "");
  for (const std::string& s : Split(Env("FAKE_V4L2_SKIP_SEQ", ""), ','))
    d->skip.insert(static_cast<uint32_t>(std::atoll(s.c_str())));
  d->vanish_after = std::atoll(Env("FAKE_V4L2_VANISH_AFTER", "-1").c_str());
  d->drop_when_starved = Env("FAKE_V4L2_DROP_WHEN_STARVED", "0") == "1";
  d->open_ns = NowNs();
  AddControl(*d, V4L2_CID_BRIGHTNESS, V4L2_CTRL_TYPE_INTEGER, "Brightness", 0, 255, 1, 128);
  if (Env("FAKE_V4L2_NO_AUTO", "").empty()) {
    AddControl(*d, V4L2_CID_AUTO_WHITE_BALANCE, V4L2_CTRL_TYPE_BOOLEAN, "White Balance, Automatic", 0, 1, 1, 1);
    AddControl(*d, V4L2_CID_AUTOGAIN, V4L2_CTRL_TYPE_BOOLEAN, "Gain, Automatic", 0, 1, 1, 1);
  }
  AddControl(*d, V4L2_CID_GAIN, V4L2_CTRL_TYPE_INTEGER, "Gain", 0, 255, 1, 100);
  AddControl(*d, V4L2_CID_WHITE_BALANCE_TEMPERATURE, V4L2_CTRL_TYPE_INTEGER, "White Balance Temperature", 2800, 6500, 10, 4600);
  if (Env("FAKE_V4L2_NO_AUTO", "").empty()) {
    AddControl(*d, V4L2_CID_EXPOSURE_AUTO, V4L2_CTRL_TYPE_MENU, "Auto Exposure", 0, 3, 1,
               V4L2_EXPOSURE_APERTURE_PRIORITY,
               {{V4L2_EXPOSURE_MANUAL, "Manual Mode"}, {V4L2_EXPOSURE_APERTURE_PRIORITY, "Aperture Priority Mode"}});
  }
  AddControl(*d, V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CTRL_TYPE_INTEGER, "Exposure Time, Absolute", 3, 2047, 1, 250);
  if (Env("FAKE_V4L2_NO_AUTO", "").empty())
    AddControl(*d, V4L2_CID_EXPOSURE_AUTO_PRIORITY, V4L2_CTRL_TYPE_BOOLEAN, "Exposure, Dynamic Framerate", 0, 1, 1, 1);
  std::sort(d->controls.begin(), d->controls.end(), [](const Control& a, const Control& b) { return a.q.id < b.q.id; });
  // Current format: the first format at the first size.
  d->pix.pixelformat = d->formats.empty() ? 0 : d->formats[0];
  d->pix.width = d->sizes.empty() ? 640 : d->sizes[0].width;
  d->pix.height = d->sizes.empty() ? 480 : d->sizes[0].height;
  d->fps = d->fps_list.empty() ? 30 : d->fps_list[0];
  return d;
}

void FillFormat(Device& d, v4l2_pix_format* p) {
  // Adjust like a driver: unknown format -> the first; size -> the nearest offered.
  if (std::find(d.formats.begin(), d.formats.end(), p->pixelformat) == d.formats.end())
    p->pixelformat = d.formats.at(0);
  cv::Size best = d.sizes.at(0);
  const double want = static_cast<double>(p->width) * p->height;
  for (const cv::Size& s : d.sizes)
    if (std::abs(s.area() - want) < std::abs(best.area() - want)) best = s;
  p->width = best.width;
  p->height = best.height;
  p->field = V4L2_FIELD_NONE;
  p->colorspace = V4L2_COLORSPACE_SRGB;
  const int w = best.width, h = best.height;
  switch (p->pixelformat) {
    case v4l2_fourcc('Y', 'U', 'Y', 'V'): p->bytesperline = 2 * w + d.pad; p->sizeimage = p->bytesperline * h; break;
    case v4l2_fourcc('N', 'V', '1', '2'): p->bytesperline = w + d.pad; p->sizeimage = p->bytesperline * h * 3 / 2; break;
    case v4l2_fourcc('G', 'R', 'E', 'Y'): p->bytesperline = w + d.pad; p->sizeimage = p->bytesperline * h; break;
    default: p->bytesperline = 0; p->sizeimage = w * h * 2; break;
  }
}

cv::Mat PatternFrame(int k, cv::Size size, cv::VideoCapture* cap, const std::vector<cv::String>& files) {
  cv::Mat bgr;
  if (cap && cap->isOpened()) {
    if (!cap->read(bgr)) {
      cap->set(cv::CAP_PROP_POS_FRAMES, 0);
      cap->read(bgr);
    }
  } else if (!files.empty()) {
    bgr = cv::imread(files[k % files.size()], cv::IMREAD_COLOR);
  }
  if (!bgr.empty()) {
    cv::resize(bgr, bgr, size, 0, 0, cv::INTER_AREA);
    return bgr;
  }
  // A face-sized grey-blue gradient with coloured dots (marker-like) and a moving bar.
  bgr.create(size, CV_8UC3);
  for (int y = 0; y < size.height; ++y) {
    cv::Vec3b* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < size.width; ++x)
      row[x] = cv::Vec3b(static_cast<uint8_t>(60 + 120 * x / size.width),
                         static_cast<uint8_t>(80 + 100 * y / size.height), 140);
  }
  const int r = std::max(2, size.width / 160);
  for (int i = 0; i < 24; ++i) {
    const cv::Point c(size.width * (2 + (i * 7) % 20) / 24 + (k % 5), size.height * (3 + (i * 5) % 18) / 24);
    static const cv::Scalar kColours[] = {{0, 0, 230}, {0, 200, 0}, {230, 60, 0}, {0, 220, 230}};
    cv::circle(bgr, c, r, kColours[i % 4], cv::FILLED, cv::LINE_AA);
  }
  const int bar = (k * size.width / 30) % size.width;
  cv::rectangle(bgr, cv::Rect(bar, 0, std::max(4, size.width / 64), size.height), {250, 250, 250}, cv::FILLED);
  cv::putText(bgr, std::to_string(k), {size.width / 20, size.height - size.height / 20}, cv::FONT_HERSHEY_SIMPLEX,
              size.height / 240.0, {20, 20, 20}, std::max(1, size.height / 160));
  return bgr;
}

// Renders the pattern frames in the negotiated format (bytes exactly as the device sends).
void Render(Device& d) {
  d.rendered.clear();
  const cv::Size size(d.pix.width, d.pix.height);
  cv::VideoCapture cap;
  std::vector<cv::String> files;
  if (!d.source.empty()) {
    cv::glob(d.source + "/*.png", files, false);
    if (files.empty()) cv::glob(d.source + "/*.jpg", files, false);
    if (files.empty()) cap.open(d.source, cv::CAP_FFMPEG);
  }
  const int stride = d.pix.bytesperline;
  for (int k = 0; k < d.pattern_frames; ++k) {
    cv::Mat bgr = PatternFrame(k, size, cap.isOpened() ? &cap : nullptr, files);
    std::vector<uint8_t> out;
    const int w = size.width, h = size.height;
    if (d.pix.pixelformat == v4l2_fourcc('M', 'J', 'P', 'G')) {
      cv::imencode(".jpg", bgr, out, {cv::IMWRITE_JPEG_QUALITY, 90});
    } else if (d.pix.pixelformat == v4l2_fourcc('G', 'R', 'E', 'Y')) {
      cv::Mat g;
      cv::cvtColor(bgr, g, cv::COLOR_BGR2GRAY);
      out.assign(d.pix.sizeimage, 0);
      for (int y = 0; y < h; ++y) std::memcpy(&out[y * stride], g.ptr(y), w);
    } else if (d.pix.pixelformat == v4l2_fourcc('N', 'V', '1', '2')) {
      cv::Mat i420;
      cv::cvtColor(bgr, i420, cv::COLOR_BGR2YUV_I420);
      out.assign(d.pix.sizeimage, 0);
      for (int y = 0; y < h; ++y) std::memcpy(&out[y * stride], i420.ptr(0) + y * w, w);
      const uint8_t* u = i420.ptr(0) + w * h;
      const uint8_t* v = u + (w / 2) * (h / 2);
      for (int y = 0; y < h / 2; ++y)
        for (int x = 0; x < w / 2; ++x) {
          out[(h + y) * stride + 2 * x] = u[y * (w / 2) + x];
          out[(h + y) * stride + 2 * x + 1] = v[y * (w / 2) + x];
        }
    } else {  // YUYV, BT.601 limited range (what UVC cameras send), chroma of each pixel pair
      out.assign(d.pix.sizeimage, 0);
      auto ycc = [](const cv::Vec3b& p, double* y, double* cb, double* cr) {
        const double b = p[0], g = p[1], r = p[2];
        *y = 16 + (65.481 * r + 128.553 * g + 24.966 * b) / 255;
        *cb = 128 + (-37.797 * r - 74.203 * g + 112.0 * b) / 255;
        *cr = 128 + (112.0 * r - 93.786 * g - 18.214 * b) / 255;
      };
      auto u8 = [](double v) { return static_cast<uint8_t>(std::clamp(std::lround(v), 0L, 255L)); };
      for (int y = 0; y < h; ++y) {
        const cv::Vec3b* s = bgr.ptr<cv::Vec3b>(y);
        uint8_t* o = &out[y * stride];
        for (int x = 0; x < w; x += 2) {
          double y0, cb0, cr0, y1, cb1, cr1;
          ycc(s[x], &y0, &cb0, &cr0);
          ycc(s[x + 1], &y1, &cb1, &cr1);
          o[2 * x] = u8(y0);
          o[2 * x + 1] = u8((cb0 + cb1) / 2);
          o[2 * x + 2] = u8(y1);
          o[2 * x + 3] = u8((cr0 + cr1) / 2);
        }
      }
    }
    d.rendered.push_back(std::move(out));
  }
}

// Copies pattern frame `seq` into buffer `b`, as the sensor exposed it at time t_ns.
void Fill(Device& d, Buffer& b, uint32_t seq, int64_t t_ns) {
  const std::vector<uint8_t>& src = d.rendered[seq % d.rendered.size()];
  const uint32_t f = d.pix.pixelformat;
  if (f == v4l2_fourcc('M', 'J', 'P', 'G')) {
    // A COM segment after SOI carries the sequence number, so every frame's bitstream is
    // distinct and a test can tell frames apart byte for byte.
    char com[32];
    const int n = std::snprintf(com, sizeof com, "seq=%010u", seq);
    const size_t total = src.size() + 4 + n;
    b.bytesused = static_cast<uint32_t>(std::min(total, b.length));
    std::vector<uint8_t> tmp;
    tmp.reserve(total);
    tmp.insert(tmp.end(), src.begin(), src.begin() + 2);
    tmp.push_back(0xFF);
    tmp.push_back(0xFE);
    tmp.push_back(static_cast<uint8_t>((n + 2) >> 8));
    tmp.push_back(static_cast<uint8_t>((n + 2) & 0xFF));
    tmp.insert(tmp.end(), com, com + n);
    tmp.insert(tmp.end(), src.begin() + 2, src.end());
    std::memcpy(b.mem, tmp.data(), b.bytesused);
    return;
  }
  std::memcpy(b.mem, src.data(), std::min(src.size(), b.length));
  b.bytesused = d.pix.sizeimage;
  const double gain = d.Current(V4L2_CID_EXPOSURE_ABSOLUTE, t_ns) / 250.0 *
                      (d.Find(V4L2_CID_GAIN) ? d.Current(V4L2_CID_GAIN, t_ns) / 100.0 : 1.0);
  if (std::abs(gain - 1.0) < 1e-9) return;
  uint8_t lut[256];
  for (int i = 0; i < 256; ++i) lut[i] = static_cast<uint8_t>(std::min(255.0, std::round(i * gain)));
  const int w = d.pix.width, h = d.pix.height, stride = d.pix.bytesperline;
  for (int y = 0; y < h; ++y) {
    uint8_t* row = b.mem + static_cast<size_t>(y) * stride;
    if (f == v4l2_fourcc('Y', 'U', 'Y', 'V')) {
      for (int x = 0; x < 2 * w; x += 2) row[x] = lut[row[x]];
    } else {
      for (int x = 0; x < w; ++x) row[x] = lut[row[x]];
    }
  }
}

int64_t Period(const Device& d) { return 1000000000LL / std::max(1, d.fps); }

// Produces every frame due by `now` (called with d.mutex held).
void Advance(Device& d, int64_t now) {
  if (!d.streaming || d.vanished) return;
  while (d.t0 + static_cast<int64_t>(d.next_seq + 1) * Period(d) <= now) {
    // By default a frame due while every buffer is dequeued waits for one (the device clock
    // is virtual: timestamps stay seq x period), so a test machine under load never loses a
    // frame the test did not ask to lose. FAKE_V4L2_DROP_WHEN_STARVED=1: drop it, as a driver.
    if (d.queued.empty() && !d.drop_when_starved && !d.skip.count(d.next_seq) &&
        !(d.vanish_after >= 0 && d.produced >= d.vanish_after))
      break;
    const uint32_t seq = d.next_seq++;
    const int64_t t = d.t0 + static_cast<int64_t>(seq + 1) * Period(d);
    if (d.vanish_after >= 0 && d.produced >= d.vanish_after) {
      d.vanished = true;
      return;
    }
    if (d.skip.count(seq)) continue;  // the sensor lost it
    if (d.queued.empty()) continue;   // no buffer: the driver drops it
    const int i = d.queued.front();
    d.queued.pop_front();
    Buffer& b = d.buffers[i];
    Fill(d, b, seq, t);
    b.sequence = seq;
    b.timestamp_ns = t;
    b.queued = false;
    b.done = true;
    d.done.push_back(i);
    ++d.produced;
  }
}

void FreeBuffers(Device& d) {
  static MunmapFn real_munmap = Real<MunmapFn>("munmap");
  for (Buffer& b : d.buffers)
    if (b.mem) real_munmap(b.mem, d.buffer_stride);
  d.buffers.clear();
  d.queued.clear();
  d.done.clear();
}

int Fail(int e) {
  errno = e;
  return -1;
}

int HandleIoctl(Device& d, unsigned long request, void* arg) {
  std::lock_guard lock(d.mutex);
  if (d.vanished) return Fail(ENODEV);
  Advance(d, NowNs());
  if (d.vanished) return Fail(ENODEV);
  switch (request) {
    case VIDIOC_QUERYCAP: {
      auto* c = static_cast<v4l2_capability*>(arg);
      std::memset(c, 0, sizeof *c);
      std::snprintf(reinterpret_cast<char*>(c->driver), sizeof c->driver, "mirrorcap_fake");
      std::snprintf(reinterpret_cast<char*>(c->card), sizeof c->card, "MirrorCap emulated camera");
      std::snprintf(reinterpret_cast<char*>(c->bus_info), sizeof c->bus_info, "fake:0");
      c->version = (6 << 16) | (1 << 8);  // 6.1.0
      c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
      c->capabilities = c->device_caps | V4L2_CAP_DEVICE_CAPS;
      return 0;
    }
    case VIDIOC_ENUM_FMT: {
      auto* f = static_cast<v4l2_fmtdesc*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || f->index >= d.formats.size()) return Fail(EINVAL);
      const uint32_t fourcc = d.formats[f->index];
      const uint32_t index = f->index;
      std::memset(f, 0, sizeof *f);
      f->index = index;
      f->type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      f->pixelformat = fourcc;
      f->flags = fourcc == v4l2_fourcc('M', 'J', 'P', 'G') ? V4L2_FMT_FLAG_COMPRESSED : 0;
      char name[5] = {static_cast<char>(fourcc & 0xFF), static_cast<char>((fourcc >> 8) & 0xFF),
                      static_cast<char>((fourcc >> 16) & 0xFF), static_cast<char>(fourcc >> 24), 0};
      std::snprintf(reinterpret_cast<char*>(f->description), sizeof f->description, "Emulated %s", name);
      return 0;
    }
    case VIDIOC_ENUM_FRAMESIZES: {
      auto* s = static_cast<v4l2_frmsizeenum*>(arg);
      if (std::find(d.formats.begin(), d.formats.end(), s->pixel_format) == d.formats.end() ||
          s->index >= d.sizes.size())
        return Fail(EINVAL);
      s->type = V4L2_FRMSIZE_TYPE_DISCRETE;
      s->discrete.width = d.sizes[s->index].width;
      s->discrete.height = d.sizes[s->index].height;
      return 0;
    }
    case VIDIOC_ENUM_FRAMEINTERVALS: {
      auto* i = static_cast<v4l2_frmivalenum*>(arg);
      const bool size_ok = std::any_of(d.sizes.begin(), d.sizes.end(), [&](const cv::Size& s) {
        return s.width == static_cast<int>(i->width) && s.height == static_cast<int>(i->height);
      });
      if (!size_ok || i->index >= d.fps_list.size()) return Fail(EINVAL);
      i->type = V4L2_FRMIVAL_TYPE_DISCRETE;
      i->discrete.numerator = 1;
      i->discrete.denominator = d.fps_list[i->index];
      return 0;
    }
    case VIDIOC_G_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Fail(EINVAL);
      FillFormat(d, &d.pix);
      f->fmt.pix = d.pix;
      return 0;
    }
    case VIDIOC_TRY_FMT:
    case VIDIOC_S_FMT: {
      auto* f = static_cast<v4l2_format*>(arg);
      if (f->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Fail(EINVAL);
      if (request == VIDIOC_S_FMT && !d.buffers.empty()) return Fail(EBUSY);
      FillFormat(d, &f->fmt.pix);
      if (request == VIDIOC_S_FMT) d.pix = f->fmt.pix;
      return 0;
    }
    case VIDIOC_G_PARM:
    case VIDIOC_S_PARM: {
      auto* p = static_cast<v4l2_streamparm*>(arg);
      if (p->type != V4L2_BUF_TYPE_VIDEO_CAPTURE) return Fail(EINVAL);
      if (request == VIDIOC_S_PARM) {
        if (d.streaming) return Fail(EBUSY);
        const auto& tpf = p->parm.capture.timeperframe;
        const double want = tpf.numerator ? static_cast<double>(tpf.denominator) / tpf.numerator : d.fps;
        int best = d.fps_list.at(0);
        for (int f : d.fps_list)
          if (std::abs(f - want) < std::abs(best - want)) best = f;
        d.fps = best;
      }
      std::memset(&p->parm, 0, sizeof p->parm);
      p->parm.capture.capability = V4L2_CAP_TIMEPERFRAME;
      p->parm.capture.timeperframe.numerator = 1;
      p->parm.capture.timeperframe.denominator = d.fps;
      return 0;
    }
    case VIDIOC_QUERYCTRL: {
      auto* q = static_cast<v4l2_queryctrl*>(arg);
      const bool next = q->id & V4L2_CTRL_FLAG_NEXT_CTRL;
      const uint32_t id = q->id & ~(V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND);
      for (Control& c : d.controls) {
        if (next ? c.q.id > id : c.q.id == id) {
          *q = c.q;
          const bool inactive =
              (c.q.id == V4L2_CID_EXPOSURE_ABSOLUTE && d.Auto(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY)) ||
              (c.q.id == V4L2_CID_GAIN && d.Auto(V4L2_CID_AUTOGAIN, 1)) ||
              (c.q.id == V4L2_CID_WHITE_BALANCE_TEMPERATURE && d.Auto(V4L2_CID_AUTO_WHITE_BALANCE, 1));
          if (inactive) q->flags |= V4L2_CTRL_FLAG_INACTIVE;
          return 0;
        }
      }
      return Fail(EINVAL);
    }
    case VIDIOC_QUERYMENU: {
      auto* m = static_cast<v4l2_querymenu*>(arg);
      Control* c = d.Find(m->id);
      if (!c) return Fail(EINVAL);
      for (const auto& [value, name] : c->menu)
        if (value == m->index) {
          std::snprintf(reinterpret_cast<char*>(m->name), sizeof m->name, "%s", name.c_str());
          return 0;
        }
      return Fail(EINVAL);
    }
    case VIDIOC_G_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      if (!d.Find(c->id)) return Fail(EINVAL);
      c->value = static_cast<int32_t>(d.Current(c->id, NowNs()));
      return 0;
    }
    case VIDIOC_S_CTRL: {
      auto* c = static_cast<v4l2_control*>(arg);
      Control* ctl = d.Find(c->id);
      if (!ctl) return Fail(EINVAL);
      if (c->value < ctl->q.minimum || c->value > ctl->q.maximum) return Fail(ERANGE);
      if (ctl->q.type == V4L2_CTRL_TYPE_MENU &&
          std::none_of(ctl->menu.begin(), ctl->menu.end(), [&](const auto& m) { return m.first == static_cast<uint32_t>(c->value); }))
        return Fail(EINVAL);
      // Like UVC, a value controlled by its automatic mode cannot be written.
      if ((c->id == V4L2_CID_EXPOSURE_ABSOLUTE && d.Auto(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY)) ||
          (c->id == V4L2_CID_GAIN && d.Auto(V4L2_CID_AUTOGAIN, 1)) ||
          (c->id == V4L2_CID_WHITE_BALANCE_TEMPERATURE && d.Auto(V4L2_CID_AUTO_WHITE_BALANCE, 1)))
        return Fail(EACCES);
      // Leaving an automatic mode keeps the value the algorithm had reached.
      const int64_t now = NowNs();
      if (c->id == V4L2_CID_EXPOSURE_AUTO && c->value == V4L2_EXPOSURE_MANUAL)
        d.Find(V4L2_CID_EXPOSURE_ABSOLUTE)->value = d.Current(V4L2_CID_EXPOSURE_ABSOLUTE, now);
      if (c->id == V4L2_CID_AUTOGAIN && c->value == 0) d.Find(V4L2_CID_GAIN)->value = d.Current(V4L2_CID_GAIN, now);
      if (c->id == V4L2_CID_AUTO_WHITE_BALANCE && c->value == 0)
        d.Find(V4L2_CID_WHITE_BALANCE_TEMPERATURE)->value = d.Current(V4L2_CID_WHITE_BALANCE_TEMPERATURE, now);
      ctl->value = c->value;
      return 0;
    }
    case VIDIOC_REQBUFS: {
      auto* r = static_cast<v4l2_requestbuffers*>(arg);
      if (r->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || r->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
      if (d.streaming) return Fail(EBUSY);
      FreeBuffers(d);
      if (r->count == 0) return 0;
      static MmapFn real_mmap = Real<MmapFn>("mmap");
      r->count = std::clamp<uint32_t>(r->count, d.min_buffers, d.max_buffers);
      const size_t page = static_cast<size_t>(sysconf(_SC_PAGESIZE));
      d.buffer_stride = (d.pix.sizeimage + page - 1) / page * page;
      d.buffers.resize(r->count);
      for (Buffer& b : d.buffers) {
        b.mem = static_cast<uint8_t*>(real_mmap(nullptr, d.buffer_stride, PROT_READ | PROT_WRITE,
                                                MAP_PRIVATE | MAP_ANONYMOUS, -1, 0));
        b.length = d.pix.sizeimage;
      }
      Render(d);
      r->capabilities = V4L2_BUF_CAP_SUPPORTS_MMAP;
      return 0;
    }
    case VIDIOC_QUERYBUF:
    case VIDIOC_QBUF:
    case VIDIOC_DQBUF: {
      auto* b = static_cast<v4l2_buffer*>(arg);
      if (b->type != V4L2_BUF_TYPE_VIDEO_CAPTURE || b->memory != V4L2_MEMORY_MMAP) return Fail(EINVAL);
      if (request == VIDIOC_DQBUF) {
        if (!d.streaming) return Fail(EINVAL);
        if (d.done.empty()) return Fail(EAGAIN);  // the backend opens with O_NONBLOCK
        const int i = d.done.front();
        d.done.pop_front();
        Buffer& buf = d.buffers[i];
        buf.done = false;
        b->index = i;
        b->bytesused = buf.bytesused;
        b->sequence = buf.sequence;
        b->field = V4L2_FIELD_NONE;
        b->flags = V4L2_BUF_FLAG_MAPPED | V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
        b->timestamp.tv_sec = buf.timestamp_ns / 1000000000;
        b->timestamp.tv_usec = (buf.timestamp_ns % 1000000000) / 1000;
        b->length = static_cast<uint32_t>(buf.length);
        return 0;
      }
      if (b->index >= d.buffers.size()) return Fail(EINVAL);
      Buffer& buf = d.buffers[b->index];
      if (request == VIDIOC_QUERYBUF) {
        b->length = static_cast<uint32_t>(buf.length);
        b->m.offset = static_cast<uint32_t>(b->index * d.buffer_stride);
        b->flags = V4L2_BUF_FLAG_MAPPED | (buf.queued ? V4L2_BUF_FLAG_QUEUED : 0) | (buf.done ? V4L2_BUF_FLAG_DONE : 0);
        return 0;
      }
      if (buf.queued || buf.done) return Fail(EINVAL);
      buf.queued = true;
      d.queued.push_back(static_cast<int>(b->index));
      return 0;
    }
    case VIDIOC_STREAMON:
      if (d.buffers.empty()) return Fail(EINVAL);
      if (!d.streaming) {
        d.streaming = true;
        d.t0 = NowNs();
        d.next_seq = 0;
      }
      return 0;
    case VIDIOC_STREAMOFF:
      d.streaming = false;
      d.queued.clear();
      d.done.clear();
      for (Buffer& b : d.buffers) b.queued = b.done = false;
      return 0;
    default:
      return Fail(ENOTTY);
  }
}

int OpenFake(const char* path) {
  const int fd = eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK);
  if (fd < 0) return -1;
  auto d = MakeDevice();
  std::lock_guard lock(g_mutex);
  g_devices[fd] = d;
  (void)path;
  return fd;
}

}  // namespace

extern "C" {

// Lets a test check that the emulation is loaded.
__attribute__((visibility("default"))) int mirrorcap_fake_v4l2_loaded() { return 1; }

int open(const char* path, int flags, ...) {
  static OpenFn real = Real<OpenFn>("open");
  if (IsFakePath(path)) return OpenFake(path);
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = va_arg(ap, mode_t);
    va_end(ap);
  }
  return real(path, flags, mode);
}

int open64(const char* path, int flags, ...) {
  static OpenFn real = Real<OpenFn>("open64");
  if (IsFakePath(path)) return OpenFake(path);
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = va_arg(ap, mode_t);
    va_end(ap);
  }
  return real(path, flags, mode);
}

int openat(int dirfd, const char* path, int flags, ...) {
  static OpenatFn real = Real<OpenatFn>("openat");
  if (IsFakePath(path)) return OpenFake(path);
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = va_arg(ap, mode_t);
    va_end(ap);
  }
  return real(dirfd, path, flags, mode);
}

int openat64(int dirfd, const char* path, int flags, ...) {
  static OpenatFn real = Real<OpenatFn>("openat64");
  if (IsFakePath(path)) return OpenFake(path);
  mode_t mode = 0;
  if (flags & (O_CREAT | O_TMPFILE)) {
    va_list ap;
    va_start(ap, flags);
    mode = va_arg(ap, mode_t);
    va_end(ap);
  }
  return real(dirfd, path, flags, mode);
}

int __open_2(const char* path, int flags) { return open(path, flags); }
int __open64_2(const char* path, int flags) { return open64(path, flags); }

int close(int fd) {
  static CloseFn real = Real<CloseFn>("close");
  std::shared_ptr<Device> d;
  {
    std::lock_guard lock(g_mutex);
    auto it = g_devices.find(fd);
    if (it != g_devices.end()) {
      d = it->second;
      g_devices.erase(it);
    }
  }
  if (d) {
    std::lock_guard lock(d->mutex);
    FreeBuffers(*d);
  }
  return real(fd);
}

int ioctl(int fd, unsigned long request, ...) {
  static IoctlFn real = Real<IoctlFn>("ioctl");
  va_list ap;
  va_start(ap, request);
  void* arg = va_arg(ap, void*);
  va_end(ap);
  if (std::shared_ptr<Device> d = FindDevice(fd)) return HandleIoctl(*d, request, arg);
  return real(fd, request, arg);
}

void* mmap(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  static MmapFn real = Real<MmapFn>("mmap");
  if (std::shared_ptr<Device> d = FindDevice(fd)) {
    std::lock_guard lock(d->mutex);
    if (d->vanished) {
      errno = ENODEV;
      return MAP_FAILED;
    }
    const size_t i = d->buffer_stride ? static_cast<size_t>(offset) / d->buffer_stride : 0;
    if (i >= d->buffers.size() || static_cast<size_t>(offset) % d->buffer_stride || length > d->buffer_stride) {
      errno = EINVAL;
      return MAP_FAILED;
    }
    return d->buffers[i].mem;
  }
  return real(addr, length, prot, flags, fd, offset);
}

void* mmap64(void* addr, size_t length, int prot, int flags, int fd, off_t offset) {
  return mmap(addr, length, prot, flags, fd, offset);
}

int munmap(void* addr, size_t length) {
  static MunmapFn real = Real<MunmapFn>("munmap");
  {
    std::lock_guard lock(g_mutex);
    for (auto& [fd, d] : g_devices)
      for (const Buffer& b : d->buffers)
        if (b.mem == addr) return 0;  // the emulated driver owns its buffers
  }
  return real(addr, length);
}

int poll(struct pollfd* fds, nfds_t nfds, int timeout) {
  static PollFn real = Real<PollFn>("poll");
  std::vector<std::shared_ptr<Device>> fakes(nfds);
  bool any = false;
  for (nfds_t i = 0; i < nfds; ++i) {
    fakes[i] = FindDevice(fds[i].fd);
    any = any || fakes[i];
  }
  if (!any) return real(fds, nfds, timeout);
  const int64_t deadline = timeout < 0 ? INT64_MAX : NowNs() + static_cast<int64_t>(timeout) * 1000000;
  while (true) {
    int ready = 0;
    int64_t next_due = INT64_MAX;
    for (nfds_t i = 0; i < nfds; ++i) {
      fds[i].revents = 0;
      if (!fakes[i]) {
        pollfd one = fds[i];
        if (real(&one, 1, 0) > 0) fds[i].revents = one.revents;
      } else {
        Device& d = *fakes[i];
        std::lock_guard lock(d.mutex);
        Advance(d, NowNs());
        if (d.vanished) {
          fds[i].revents = POLLERR | POLLHUP;
        } else if (!d.done.empty()) {
          fds[i].revents = fds[i].events & (POLLIN | POLLRDNORM);
        } else if (d.streaming) {
          next_due = std::min(next_due, d.t0 + static_cast<int64_t>(d.next_seq + 1) * Period(d));
        } else {
          fds[i].revents = POLLERR;  // like vb2: polling a stopped queue is an error
        }
      }
      if (fds[i].revents) ++ready;
    }
    if (ready) return ready;
    const int64_t now = NowNs();
    if (now >= deadline) return 0;
    int64_t wait = std::min(deadline, next_due) - now;
    if (std::any_of(fakes.begin(), fakes.end(), [](const auto& f) { return !f; }))
      wait = std::min<int64_t>(wait, 2000000);
    timespec ts{static_cast<time_t>(wait / 1000000000), static_cast<long>(wait % 1000000000)};
    nanosleep(&ts, nullptr);
  }
}

}  // extern "C"
