#pragma once
// Normal maps from ratio images (Tu et al. section 4.2). The ratio image is read as a pseudo
// surface S_r(u, v) = strength * ln R(u, v) (a darker pixel is deeper), and the tangent-space
// normal is N_new = normalize(N - U dS_r/du - V dS_r/dv) with N = (0, 0, 1) on the image plane,
// U = +x (image right) and V = N x U = +y (up, toward decreasing image row): the normal of the
// height field S_r. (The paper writes "+"; with its S_r read as depth the two agree.)
// Encoding: RGB = (n + 1) / 2 in 8 bits, OpenGL convention (+y up) unless `directx` (+y down,
// green flipped). Thread-safety: reentrant.

#include <string>

#include <opencv2/core/mat.hpp>

namespace mirrorcap {

struct NormalMapOptions {
  double strength = 8.0;        // height of S_r per unit of ln R, px (larger: deeper relief)
  double presmooth_sigma_px = 1.0;  // Gaussian on ln R before differentiation, px (0 = off)
  bool directx = false;         // DirectX convention (+y down) instead of OpenGL (+y up)
  bool Check(std::string* why) const;
};

// Tangent-space unit normals (CV_32FC3 holding nx, ny, nz in the chosen convention) of the
// luminance ratio `ratio_luma` (CV_32F). Pixels outside `mask` (CV_8U, optional) get (0, 0, 1).
cv::Mat NormalsFromRatio(const cv::Mat& ratio_luma, const cv::Mat& mask,
                         const NormalMapOptions& options);

// 8-bit BGR image for cv::imwrite, so the file's R, G, B = (nx, ny, nz + 1) / 2 * 255.
cv::Mat EncodeNormalMap(const cv::Mat& normals);

// EncodeNormalMap(NormalsFromRatio(...)) in one pass over the mask's bounding box (what the
// ratio job writes).
cv::Mat NormalMapImage(const cv::Mat& ratio_luma, const cv::Mat& mask, const NormalMapOptions& options);

// Mean angle (degrees) between two unit-normal images over `mask` (nonzero pixels).
double MeanAngularErrorDeg(const cv::Mat& normals_a, const cv::Mat& normals_b, const cv::Mat& mask);

}  // namespace mirrorcap
