#pragma once
// Replay of a video file straight through libavformat/libavcodec. Private to the capture
// library; see docs/replay.md.
//
// Open reads every packet of the video stream once (av_read_frame: timestamps, keyframe flags,
// sizes; no picture is decoded) and builds the frame <-> timestamp map from it: frame i is the
// packet with the i-th smallest presentation timestamp. A frame is identified by its timestamp,
// never by counting decoder output, so B-frames and variable frame rate are exact.
//
// Reading: intra-only streams (every packet a keyframe, no reordering: FFV1 -g 1, ffvhuff,
// MJPEG) decode exactly the requested packet. Long-GOP streams seek to the keyframe at or before
// the frame (in decode order, presenting no later than the frame, so open-GOP leading pictures
// start one GOP earlier) and decode forward; every frame decoded on the way goes to the frame
// cache, so stepping backwards through a GOP costs one decode of it. A worker thread owns the
// decoder: it serves Read() and, between requests, decodes ahead in the direction of reading.

#include <filesystem>
#include <memory>

#include "mirrorcap/capture/frame_source.h"

namespace mirrorcap {

// Null when the container's packets carry no timestamps (a raw elementary stream): the caller
// falls back to OpenCV, which counts frames by decoding. Throws InputError for the rest.
std::unique_ptr<FrameSource> OpenLibavVideo(const std::filesystem::path& file,
                                            const ReplayOptions& options);

}  // namespace mirrorcap
