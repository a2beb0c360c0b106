#include "libcamera_camera.h"

#include <sys/mman.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>

#include <libcamera/libcamera.h>
#include <spdlog/spdlog.h>

#include "mirrorcap/common/errors.h"

namespace mirrorcap::live_internal {

namespace lc = libcamera;

namespace {

std::string SizeString(const lc::Size& s) {
  return std::to_string(s.width) + "x" + std::to_string(s.height);
}

// libcamera allows one CameraManager per process; it lives while anyone uses it.
std::shared_ptr<lc::CameraManager> SharedManager() {
  static std::mutex mutex;
  static std::weak_ptr<lc::CameraManager> weak;
  std::lock_guard lock(mutex);
  if (auto existing = weak.lock()) return existing;
  setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);  // quiet unless the user asks otherwise
  lc::logSetLevel("*", "ERROR");
  auto manager = std::shared_ptr<lc::CameraManager>(new lc::CameraManager, [](lc::CameraManager* m) {
    m->stop();
    delete m;
  });
  if (int r = manager->start()) {
    spdlog::debug("libcamera CameraManager::start failed: {}", std::strerror(-r));
    return nullptr;
  }
  weak = manager;
  return manager;
}

double ValueAsDouble(const lc::ControlValue& v) {
  if (v.isNone() || v.isArray()) return 0;
  switch (v.type()) {
    case lc::ControlTypeBool: return v.get<bool>() ? 1 : 0;
    case lc::ControlTypeByte: return v.get<uint8_t>();
    case lc::ControlTypeInteger32: return v.get<int32_t>();
    case lc::ControlTypeInteger64: return static_cast<double>(v.get<int64_t>());
    case lc::ControlTypeFloat: return v.get<float>();
    default: return 0;
  }
}

ControlType TypeOf(lc::ControlType t) {
  switch (t) {
    case lc::ControlTypeBool: return ControlType::kBoolean;
    case lc::ControlTypeByte:
    case lc::ControlTypeInteger32:
    case lc::ControlTypeInteger64: return ControlType::kInteger;
    case lc::ControlTypeFloat: return ControlType::kFloat;
    default: return ControlType::kOther;
  }
}

std::vector<ControlInfo> DescribeControls(const lc::ControlInfoMap& map,
                                          const lc::ControlList* current) {
  std::vector<ControlInfo> out;
  for (const auto& [id, info] : map) {
    ControlInfo c;
    c.id = id->id();
    c.name = id->name();
    c.type = TypeOf(id->type());
    c.min = ValueAsDouble(info.min());
    c.max = ValueAsDouble(info.max());
    c.default_value = ValueAsDouble(info.def());
    c.readable = current && current->contains(id->id());
    if (c.readable) c.value = ValueAsDouble(current->get(id->id()));
    out.push_back(c);
  }
  std::sort(out.begin(), out.end(),
            [](const ControlInfo& a, const ControlInfo& b) { return a.name < b.name; });
  return out;
}

CameraDescription Describe(lc::Camera& camera) {
  CameraDescription d;
  d.backend = "libcamera";
  d.id = camera.id();
  if (auto model = camera.properties().get(lc::properties::Model)) d.name = *model;
  d.driver = "libcamera " + lc::CameraManager::version();
  std::unique_ptr<lc::CameraConfiguration> config =
      camera.generateConfiguration({lc::StreamRole::VideoRecording});
  double min_fps = 0, max_fps = 0;
  const auto& ctrls = camera.controls();
  auto fdl = ctrls.find(&lc::controls::FrameDurationLimits);
  if (fdl != ctrls.end()) {
    const int64_t min_us = fdl->second.min().isNone() ? 0 : fdl->second.min().get<int64_t>();
    const int64_t max_us = fdl->second.max().isNone() ? 0 : fdl->second.max().get<int64_t>();
    if (min_us > 0) max_fps = 1e6 / min_us;
    if (max_us > 0) min_fps = 1e6 / max_us;
  }
  if (config && !config->empty()) {
    const lc::StreamFormats& formats = config->at(0).formats();
    for (const lc::PixelFormat& pf : formats.pixelformats()) {
      FormatCaps f;
      f.fourcc = V4l2FourccFor(pf.fourcc());
      f.description = pf.toString();
      f.compressed = pf == lc::formats::MJPEG;
      f.convertible = IsConvertibleFourcc(f.fourcc);
      for (const lc::Size& s : formats.sizes(pf)) {
        FrameSizeCaps sc;
        sc.size = sc.min_size = {static_cast<int>(s.width), static_cast<int>(s.height)};
        sc.min_fps = min_fps;
        sc.max_fps = max_fps;
        f.sizes.push_back(sc);
      }
      d.formats.push_back(f);
    }
  }
  d.controls = DescribeControls(ctrls, nullptr);
  return d;
}

class LibcameraCamera : public LiveCamera {
 public:
  LibcameraCamera(std::shared_ptr<lc::CameraManager> manager, std::shared_ptr<lc::Camera> camera)
      : manager_(std::move(manager)), camera_(std::move(camera)) {
    if (camera_->acquire())
      throw InputError("libcamera camera " + camera_->id() + ": in use by another process");
    acquired_ = true;
    description_ = Describe(*camera_);
    camera_->requestCompleted.connect(this, &LibcameraCamera::OnRequestCompleted);
    camera_->disconnected.connect(this, &LibcameraCamera::OnDisconnected);
  }

  ~LibcameraCamera() override {
    Stop();
    camera_->requestCompleted.disconnect(this);
    camera_->disconnected.disconnect(this);
    requests_.clear();
    Unmap();
    allocator_.reset();
    if (acquired_) camera_->release();
  }

  const CameraDescription& Description() const override { return description_; }
  const StreamConfig& Config() const override { return config_; }

  StreamConfig Configure(const StreamRequest& request) override {
    std::string why;
    Require(request.Check(&why), Where(), why);
    Require(!started_, Where(), "cannot configure while streaming");
    requests_.clear();
    Unmap();
    allocator_.reset();
    configuration_ = camera_->generateConfiguration({lc::StreamRole::VideoRecording});
    Require(configuration_ && !configuration_->empty(), Where(), "no video configuration");
    lc::StreamConfiguration& sc = configuration_->at(0);
    if (request.fourcc) sc.pixelFormat = lc::PixelFormat(LibcameraFourccFor(request.fourcc));
    if (request.size.area() > 0)
      sc.size = {static_cast<unsigned>(request.size.width), static_cast<unsigned>(request.size.height)};
    sc.bufferCount = static_cast<unsigned>(request.buffer_count);
    const lc::StreamConfiguration asked = sc;
    const lc::CameraConfiguration::Status status = configuration_->validate();
    Require(status != lc::CameraConfiguration::Invalid, Where(),
            "configuration " + asked.toString() + " is invalid for this camera");
    StreamConfig cfg;
    if (status == lc::CameraConfiguration::Adjusted) cfg.adjustments = DescribeAdjustments(asked, sc);
    if (int r = camera_->configure(configuration_.get()))
      throw InputError(Where() + ": configure failed: " + std::strerror(-r));
    cfg.fourcc = V4l2FourccFor(sc.pixelFormat.fourcc());
    cfg.size = {static_cast<int>(sc.size.width), static_cast<int>(sc.size.height)};
    cfg.bytes_per_line = sc.pixelFormat == lc::formats::MJPEG ? 0 : static_cast<int>(sc.stride);
    cfg.image_bytes = sc.frameSize;
    Require(IsConvertibleFourcc(cfg.fourcc), Where(),
            "the camera gives format " + sc.pixelFormat.toString() +
                ", which MirrorCap cannot convert");
    stream_ = sc.stream();

    // Frame rate: both frame duration limits at the requested period, within the camera's.
    start_controls_ = std::make_unique<lc::ControlList>(camera_->controls());
    const auto& ctrls = camera_->controls();
    auto fdl = ctrls.find(&lc::controls::FrameDurationLimits);
    cfg.fps = 0;
    if (request.fps > 0) {
      if (fdl == ctrls.end()) {
        cfg.adjustments.push_back("frame rate cannot be set on this camera");
      } else {
        int64_t us = std::llround(1e6 / request.fps);
        const int64_t lo = fdl->second.min().isNone() ? us : fdl->second.min().get<int64_t>();
        const int64_t hi = fdl->second.max().isNone() ? us : fdl->second.max().get<int64_t>();
        const int64_t clamped = std::clamp(us, lo, hi);
        if (clamped != us) {
          char line[96];
          std::snprintf(line, sizeof line, "fps %.3f -> %.3f", request.fps, 1e6 / clamped);
          cfg.adjustments.emplace_back(line);
        }
        us = clamped;
        start_controls_->set(lc::controls::FrameDurationLimits, {us, us});
        cfg.fps = 1e6 / us;
      }
    }
    if (cfg.fps <= 0 && fdl != ctrls.end() && !fdl->second.min().isNone())
      cfg.fps = 1e6 / std::max<int64_t>(1, fdl->second.min().get<int64_t>());
    cfg.interval = {1000, static_cast<uint32_t>(std::llround(cfg.fps * 1000))};

    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) throw InputError(Where() + ": cannot allocate buffers");
    const auto& buffers = allocator_->buffers(stream_);
    cfg.buffer_count = static_cast<int>(buffers.size());
    if (cfg.buffer_count != request.buffer_count)
      cfg.adjustments.push_back("buffers " + std::to_string(request.buffer_count) + " -> " +
                                std::to_string(cfg.buffer_count));
    mapped_.clear();
    mapped_.resize(buffers.size());
    for (size_t i = 0; i < buffers.size(); ++i) {
      MapBuffer(*buffers[i], &mapped_[i]);
      std::unique_ptr<lc::Request> r = camera_->createRequest(i);
      Require(r && r->addBuffer(stream_, buffers[i].get()) == 0, Where(), "cannot create request");
      requests_.push_back(std::move(r));
    }
    config_ = cfg;
    return cfg;
  }

  std::vector<ControlInfo> Controls() override {
    std::lock_guard lock(mutex_);
    return DescribeControls(camera_->controls(), last_metadata_ ? last_metadata_.get() : nullptr);
  }

  void SetControl(const std::string& name, double value) override {
    const auto& ctrls = camera_->controls();
    for (const auto& [id, info] : ctrls) {
      if (id->name() != name) continue;
      lc::ControlValue v;
      switch (id->type()) {
        case lc::ControlTypeBool: v.set<bool>(value != 0); break;
        case lc::ControlTypeInteger32: v.set<int32_t>(static_cast<int32_t>(std::lround(value))); break;
        case lc::ControlTypeInteger64: v.set<int64_t>(std::llround(value)); break;
        case lc::ControlTypeFloat: v.set<float>(static_cast<float>(value)); break;
        default: throw InputError(Where() + ": control '" + name + "' is not a scalar");
      }
      PendingControls().set(id->id(), v);
      return;
    }
    throw InputError(Where() + ": no control named '" + name + "'");
  }

  LockReport LockExposureAndWhiteBalance() override {
    LockReport report;
    std::unique_ptr<lc::ControlList> metadata;
    {
      std::lock_guard lock(mutex_);
      if (last_metadata_) metadata = std::make_unique<lc::ControlList>(*last_metadata_);
    }
    if (!metadata) {
      report.problems.push_back("no frame captured yet: the lock needs the values of a running "
                                "stream (lock after a few frames)");
      return report;
    }
    lc::ControlList out(camera_->controls());
    LockControlsFromMetadata(*metadata, camera_->controls(), &out, &report);
    PendingControls().merge(out);
    return report;
  }

  std::vector<std::pair<std::string, double>> ExposureControlValues() override {
    std::vector<std::pair<std::string, double>> out;
    std::lock_guard lock(mutex_);
    if (!last_metadata_) return out;
    for (const lc::ControlId* id :
         {static_cast<const lc::ControlId*>(&lc::controls::AeEnable), static_cast<const lc::ControlId*>(&lc::controls::ExposureTime),
          static_cast<const lc::ControlId*>(&lc::controls::AnalogueGain), static_cast<const lc::ControlId*>(&lc::controls::AwbEnable)}) {
      if (last_metadata_->contains(id->id()))
        out.emplace_back(id->name(), ValueAsDouble(last_metadata_->get(id->id())));
    }
    if (auto g = last_metadata_->get(lc::controls::ColourGains)) {
      out.emplace_back("ColourGainRed", (*g)[0]);
      out.emplace_back("ColourGainBlue", (*g)[1]);
    }
    return out;
  }

  void Start() override {
    Require(!requests_.empty(), Where(), "Start() before Configure()");
    if (started_) return;
    if (pending_) start_controls_->merge(*pending_);
    pending_.reset();
    if (int r = camera_->start(start_controls_.get()))
      throw InputError(Where() + ": start failed: " + std::strerror(-r));
    started_ = true;
    for (auto& r : requests_) {
      r->reuse(lc::Request::ReuseBuffers);
      camera_->queueRequest(r.get());
    }
  }

  WaitStatus WaitFrame(int timeout_ms, RawFrame* frame, std::string* why) override {
    lc::Request* request = nullptr;
    {
      std::unique_lock lock(mutex_);
      cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                   [&] { return !completed_.empty() || disconnected_; });
      if (disconnected_ && completed_.empty()) {
        *why = Where() + ": camera disconnected";
        return WaitStatus::kDeviceLost;
      }
      if (completed_.empty()) return WaitStatus::kTimeout;
      request = completed_.front();
      completed_.pop_front();
      // Keep the newest metadata for Controls() and the lock (a copy of a few values).
      last_metadata_ = std::make_unique<lc::ControlList>(request->metadata());
    }
    const size_t index = request->cookie();
    lc::FrameBuffer* buffer = request->findBuffer(stream_);
    const lc::FrameMetadata& md = buffer->metadata();
    Mapped& m = mapped_.at(index);
    size_t bytes = 0;
    for (const auto& p : md.planes()) bytes += p.bytesused;
    if (m.contiguous) {
      frame->data = m.planes.at(0);
    } else {
      // Planes in separate mappings: gather them (rare; single-plane formats never do this).
      m.gathered.resize(bytes);
      size_t at = 0;
      for (size_t p = 0; p < md.planes().size() && p < m.planes.size(); ++p) {
        std::memcpy(m.gathered.data() + at, m.planes[p], md.planes()[p].bytesused);
        at += md.planes()[p].bytesused;
      }
      frame->data = m.gathered.data();
    }
    frame->bytes = bytes;
    frame->fourcc = config_.fourcc;
    frame->size = config_.size;
    frame->bytes_per_line = config_.bytes_per_line;
    frame->sequence = md.sequence;
    frame->timestamp_ns = static_cast<int64_t>(md.timestamp);
    frame->driver_timestamp = md.timestamp != 0;
    frame->corrupt = md.status != lc::FrameMetadata::FrameSuccess ||
                     request->status() != lc::Request::RequestComplete;
    frame->buffer_index = static_cast<int>(index);
    return WaitStatus::kFrame;
  }

  void Requeue(const RawFrame& frame) override {
    if (!started_ || frame.buffer_index < 0) return;
    lc::Request* r = requests_.at(frame.buffer_index).get();
    r->reuse(lc::Request::ReuseBuffers);
    if (pending_) {
      r->controls().merge(*pending_);
      pending_.reset();
    }
    camera_->queueRequest(r);
  }

  void Stop() override {
    if (!started_) return;
    started_ = false;
    camera_->stop();  // completes every queued request as cancelled
    std::lock_guard lock(mutex_);
    completed_.clear();
  }

 private:
  struct Mapped {
    std::vector<std::pair<void*, size_t>> maps;  // for munmap
    std::vector<const uint8_t*> planes;
    bool contiguous = true;
    std::vector<uint8_t> gathered;
  };

  std::string Where() const { return "libcamera camera " + camera_->id(); }

  lc::ControlList& PendingControls() {
    if (!pending_) pending_ = std::make_unique<lc::ControlList>(camera_->controls());
    return *pending_;
  }

  void MapBuffer(const lc::FrameBuffer& buffer, Mapped* m) {
    // Planes often share one dmabuf at different offsets: map each fd once, whole.
    std::map<int, size_t> length_by_fd;
    for (const auto& p : buffer.planes())
      length_by_fd[p.fd.get()] = std::max(length_by_fd[p.fd.get()], size_t{p.offset} + p.length);
    std::map<int, uint8_t*> base_by_fd;
    for (auto [fd, length] : length_by_fd) {
      void* addr = ::mmap(nullptr, length, PROT_READ, MAP_SHARED, fd, 0);
      if (addr == MAP_FAILED) throw InputError(Where() + ": cannot map a frame buffer");
      m->maps.emplace_back(addr, length);
      base_by_fd[fd] = static_cast<uint8_t*>(addr);
    }
    const uint8_t* expected = nullptr;
    for (const auto& p : buffer.planes()) {
      const uint8_t* at = base_by_fd[p.fd.get()] + p.offset;
      if (expected && at != expected) m->contiguous = false;
      expected = at + p.length;
      m->planes.push_back(at);
    }
  }

  void Unmap() {
    for (Mapped& m : mapped_)
      for (auto [addr, length] : m.maps) ::munmap(addr, length);
    mapped_.clear();
  }

  // libcamera's thread: no work beyond handing the request over.
  void OnRequestCompleted(lc::Request* request) {
    if (request->status() == lc::Request::RequestCancelled) return;
    {
      std::lock_guard lock(mutex_);
      completed_.push_back(request);
    }
    cv_.notify_one();
  }

  void OnDisconnected() {
    {
      std::lock_guard lock(mutex_);
      disconnected_ = true;
    }
    cv_.notify_one();
  }

  std::shared_ptr<lc::CameraManager> manager_;
  std::shared_ptr<lc::Camera> camera_;
  bool acquired_ = false;
  CameraDescription description_;
  StreamConfig config_;
  std::unique_ptr<lc::CameraConfiguration> configuration_;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  lc::Stream* stream_ = nullptr;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::vector<Mapped> mapped_;
  std::unique_ptr<lc::ControlList> start_controls_;
  std::unique_ptr<lc::ControlList> pending_;  // applied to the next queued request
  bool started_ = false;

  std::mutex mutex_;  // guards the members below (shared with libcamera's thread)
  std::condition_variable cv_;
  std::deque<lc::Request*> completed_;
  std::unique_ptr<lc::ControlList> last_metadata_;
  bool disconnected_ = false;
};

}  // namespace

uint32_t LibcameraFourccFor(uint32_t v4l2_fourcc) {
  return v4l2_fourcc == kFourccGrey ? lc::formats::R8.fourcc() : v4l2_fourcc;
}

uint32_t V4l2FourccFor(uint32_t libcamera_fourcc) {
  return libcamera_fourcc == lc::formats::R8.fourcc() ? kFourccGrey : libcamera_fourcc;
}

std::vector<std::string> DescribeAdjustments(const lc::StreamConfiguration& requested,
                                             const lc::StreamConfiguration& validated) {
  std::vector<std::string> out;
  if (requested.pixelFormat != validated.pixelFormat)
    out.push_back("format " + requested.pixelFormat.toString() + " -> " +
                  validated.pixelFormat.toString());
  if (requested.size != validated.size)
    out.push_back("size " + SizeString(requested.size) + " -> " + SizeString(validated.size));
  if (requested.bufferCount != validated.bufferCount)
    out.push_back("buffers " + std::to_string(requested.bufferCount) + " -> " +
                  std::to_string(validated.bufferCount));
  return out;
}

void LockControlsFromMetadata(const lc::ControlList& metadata, const lc::ControlInfoMap& available,
                              lc::ControlList* out, LockReport* report) {
  auto offers = [&](const lc::ControlId& id) { return available.find(&id) != available.end(); };
  bool any = false;
  if (offers(lc::controls::AeEnable)) {
    any = true;
    out->set(lc::controls::AeEnable, false);
    report->held.push_back("AeEnable=off");
    const auto exposure = metadata.get(lc::controls::ExposureTime);
    const auto gain = metadata.get(lc::controls::AnalogueGain);
    if (exposure && offers(lc::controls::ExposureTime)) {
      out->set(lc::controls::ExposureTime, *exposure);
      report->held.push_back("ExposureTime=" + std::to_string(*exposure));
    } else {
      report->problems.push_back("no ExposureTime in the frame metadata to hold");
    }
    if (gain && offers(lc::controls::AnalogueGain)) {
      out->set(lc::controls::AnalogueGain, *gain);
      report->held.push_back("AnalogueGain=" + std::to_string(*gain));
    } else {
      report->problems.push_back("no AnalogueGain in the frame metadata to hold");
    }
  }
  if (offers(lc::controls::AwbEnable)) {
    any = true;
    out->set(lc::controls::AwbEnable, false);
    report->held.push_back("AwbEnable=off");
    const auto gains = metadata.get(lc::controls::ColourGains);
    if (gains && offers(lc::controls::ColourGains)) {
      const float r = (*gains)[0], b = (*gains)[1];
      out->set(lc::controls::ColourGains, {r, b});
      report->held.push_back("ColourGains=" + std::to_string(r) + "," + std::to_string(b));
    } else {
      report->problems.push_back("no ColourGains in the frame metadata to hold");
    }
  }
  if (!any)
    report->problems.push_back("the camera offers neither AeEnable nor AwbEnable (nothing to lock)");
  report->ok = report->problems.empty();
}

std::vector<CameraDescription> EnumerateLibcameraCameras() {
  std::vector<CameraDescription> out;
  auto manager = SharedManager();
  if (!manager) return out;
  for (const auto& camera : manager->cameras()) out.push_back(Describe(*camera));
  return out;
}

std::unique_ptr<LiveCamera> OpenLibcameraCamera(const std::string& id) {
  auto manager = SharedManager();
  Require(manager != nullptr, id, "libcamera is not available (CameraManager did not start)");
  std::shared_ptr<lc::Camera> camera = manager->get(id);
  if (!camera) {
    std::string known;
    for (const auto& c : manager->cameras()) known += (known.empty() ? "" : ", ") + c->id();
    throw InputError(id + ": no such camera (a V4L2 device is a path starting with '/'; "
                          "libcamera cameras: " +
                     (known.empty() ? std::string("none") : known) + ")");
  }
  return std::make_unique<LibcameraCamera>(manager, camera);
}

}  // namespace mirrorcap::live_internal
