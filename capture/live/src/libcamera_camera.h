#pragma once
// libcamera backend. Private to mirrorcap_live; use OpenCamera()/EnumerateCameras().
//
// One CameraManager per process (libcamera allows no more), shared by every open camera and
// by enumeration. Buffers are allocated by FrameBufferAllocator and mapped once; one Request
// per buffer is created once and reused. libcamera's completion handler only moves the
// finished request into a queue (a mutex, a push, a notify) and returns.
// Thread-safety: LibcameraCamera is thread-bound like every LiveCamera; its completion queue
// is internally synchronised with libcamera's thread.

#include <memory>
#include <string>
#include <vector>

#include "mirrorcap/live/live_camera.h"

namespace libcamera {
class ControlInfoMap;
class ControlList;
struct StreamConfiguration;
}  // namespace libcamera

namespace mirrorcap::live_internal {

std::vector<CameraDescription> EnumerateLibcameraCameras();
// Throws InputError when no camera has this id or it is in use.
std::unique_ptr<LiveCamera> OpenLibcameraCamera(const std::string& id);

// Pure helpers, tested without hardware.
// libcamera pixel format (fourcc-compatible) of a MirrorCap format: GREY <-> R8, others as is.
uint32_t LibcameraFourccFor(uint32_t v4l2_fourcc);
uint32_t V4l2FourccFor(uint32_t libcamera_fourcc);
// What validate() changed between the requested and the validated stream configuration.
std::vector<std::string> DescribeAdjustments(const libcamera::StreamConfiguration& requested,
                                             const libcamera::StreamConfiguration& validated);
// The controls that lock exposure, gain and white balance at the values in `metadata` (the
// last completed request's): AeEnable=false with ExposureTime and AnalogueGain, and
// AwbEnable=false with ColourGains, each only where `available` offers it. Fills `report`.
void LockControlsFromMetadata(const libcamera::ControlList& metadata,
                              const libcamera::ControlInfoMap& available,
                              libcamera::ControlList* out, LockReport* report);

}  // namespace mirrorcap::live_internal
