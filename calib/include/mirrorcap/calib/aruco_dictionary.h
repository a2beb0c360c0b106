#pragma once
// OpenCV's predefined ArUco dictionaries by name, for ChArUco targets (calibration and the
// simulated boards). Thread-safety: reentrant.

#include <string>

namespace mirrorcap {

// The cv::aruco::PREDEFINED_DICTIONARY_NAME of "DICT_5X5_100", "DICT_ARUCO_ORIGINAL",
// "DICT_APRILTAG_36h11", ...; -1 if the name is unknown.
int ArucoDictionaryId(const std::string& name);

}  // namespace mirrorcap
