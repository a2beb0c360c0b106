#include "image_sequence_source.h"

#include <algorithm>
#include <cctype>
#include <map>
#include <regex>

#include <opencv2/imgcodecs.hpp>

#include "mirrorcap/capture/image_numbering.h"
#include "mirrorcap/common/errors.h"
#include "mirrorcap/common/input_limits.h"

namespace mirrorcap {
namespace fs = std::filesystem;

namespace {

bool IsImageExtension(std::string ext) {
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
  return ext == ".png" || ext == ".jpg" || ext == ".jpeg" || ext == ".tif" || ext == ".tiff";
}

struct Numbered {
  long long number;
  fs::path path;
};

// The folder's frame files in number order: the one listing ImageSequenceSource and
// ScanImageFolderNumbering share, so both accept and refuse the same folders.
std::vector<Numbered> ScanNumberedImages(const fs::path& folder, bool allow_numbering_gaps,
                                         bool* has_gaps) {
  // Group image files by (prefix, extension); exactly one group may exist.
  static const std::regex kNumbered(R"(^(.*?)(\d+)$)");
  std::map<std::pair<std::string, std::string>, std::vector<Numbered>> groups;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(folder, ec)) {
    if (!entry.is_regular_file()) continue;
    const fs::path& p = entry.path();
    if (!IsImageExtension(p.extension().string())) continue;
    std::smatch m;
    const std::string stem = p.stem().string();
    // Un-numbered images (a mask, a thumbnail) are not frames; numbered ones of another
    // prefix are, and make the folder ambiguous (below).
    if (!std::regex_match(stem, m, kNumbered)) continue;
    // Leading zeros are padding; more than 15 significant digits is no frame number.
    const std::string digits = m[2].str();
    const size_t first_digit = std::min(digits.find_first_not_of('0'), digits.size() - 1);
    Require(digits.size() - first_digit <= 15, p.string(),
            "frame number " + QuoteInput(digits) + " in the file name is too long");
    groups[{m[1].str(), p.extension().string()}].push_back({std::stoll(digits.substr(first_digit)), p});
  }
  Require(!ec, folder.string(), "cannot list folder: " + ec.message());
  Require(!groups.empty(), folder.string(), "no numbered PNG, JPEG or TIFF images in the folder");
  if (groups.size() > 1) {
    auto a = groups.begin(), b = std::next(groups.begin());
    throw InputError(folder.string() + ": mixed image sequences in one folder (" +
                     QuoteInput(a->first.first + "*" + a->first.second) + " and " +
                     QuoteInput(b->first.first + "*" + b->first.second) + ")");
  }
  std::vector<Numbered>& frames = groups.begin()->second;
  std::sort(frames.begin(), frames.end(),
            [](const Numbered& x, const Numbered& y) { return x.number < y.number; });
  for (size_t i = 1; i < frames.size(); ++i) {
    Require(frames[i].number != frames[i - 1].number, frames[i].path.string(),
            "frame number " + std::to_string(frames[i].number) + " appears twice");
    if (frames[i].number != frames[i - 1].number + 1) *has_gaps = true;
    Require(allow_numbering_gaps || frames[i].number == frames[i - 1].number + 1,
            folder.string(),
            "frame " + std::to_string(frames[i - 1].number + 1) + " is missing (sequence jumps from " +
                frames[i - 1].path.filename().string() + " to " +
                frames[i].path.filename().string() + ")");
  }
  return std::move(frames);
}

}  // namespace

ImageFolderNumbering ScanImageFolderNumbering(const fs::path& folder, bool allow_numbering_gaps) {
  Require(fs::is_directory(folder), folder.string(), "is not a folder");
  bool has_gaps = false;
  const std::vector<Numbered> frames = ScanNumberedImages(folder, allow_numbering_gaps, &has_gaps);
  return {frames.front().number, static_cast<int>(frames.size()), frames.front().path.filename().string()};
}

std::optional<ImageFolderNumbering> ImageFolderNumberingOf(const FrameSource& source) {
  const auto* images = dynamic_cast<const ImageSequenceSource*>(&source);
  if (!images) return std::nullopt;
  return images->Numbering();
}

ImageSequenceSource::ImageSequenceSource(const fs::path& folder, const ReplayOptions& options)
    : folder_(folder), fps_(options.sequence_fps) {
  Require(fps_ > 0, folder.string(), "sequence frame rate must be positive");
  std::vector<Numbered> frames = ScanNumberedImages(folder, options.allow_numbering_gaps, &has_gaps_);
  // Frame index = file number - the first file's number (docs/layout.md); Describe() names
  // the first file whenever that number is not 0, so a folder that lost its first file (or is
  // numbered from 1) never shifts frame indices unseen.
  first_number_ = frames.front().number;
  for (auto& f : frames) files_.push_back(std::move(f.path));
  cv::Mat first = Load(0);
  size_ = first.size();
  depth_ = first.depth();
}

ImageFolderNumbering ImageSequenceSource::Numbering() const {
  return {first_number_, FrameCount(), files_.front().filename().string()};
}

std::string ImageSequenceSource::Describe() const {
  std::string d = folder_.string() + " (" + std::to_string(files_.size()) + " images";
  if (has_gaps_) {
    d += ", " + files_.front().filename().string() + " .. " + files_.back().filename().string() +
         " with gaps in the numbering, as frames 0.." + std::to_string(files_.size() - 1) +
         " in number order";
  } else if (first_number_ != 0) {
    d += ", " + files_.front().filename().string() + " .. " + files_.back().filename().string() +
         " as frames 0.." + std::to_string(files_.size() - 1) + ": frame index = file number - " +
         std::to_string(first_number_);
  }
  return d + ")";
}

cv::Mat ImageSequenceSource::Load(int index) const {
  const fs::path& file = files_.at(index);
  CheckImageHeaderSize(file, "frame " + std::to_string(index));
  cv::Mat image;
  try {
    image = cv::imread(file.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  } catch (const cv::Exception& e) {
    throw InputError(file.string() + ": frame " + std::to_string(index) +
                     " cannot be decoded (" + QuoteInput(e.err, 120) + ")");
  }
  if (image.empty()) {
    throw InputError(file.string() + ": frame " + std::to_string(index) +
                     " cannot be read (missing, truncated or not an image)");
  }
  if (image.depth() != CV_8U && image.depth() != CV_16U) {
    throw InputError(file.string() + ": frame " + std::to_string(index) +
                     " has an unsupported bit depth (8 or 16 bit expected)");
  }
  return image;
}

Frame ImageSequenceSource::Read(int index) {
  Require(index >= 0 && index < FrameCount(), folder_.string(),
          "frame " + std::to_string(index) + " is out of range (0.." +
              std::to_string(FrameCount() - 1) + ")");
  cv::Mat image = Load(index);
  const std::string where = files_[index].string();
  Require(image.size() == size_, where,
          "frame " + std::to_string(index) + " is " + std::to_string(image.cols) + "x" +
              std::to_string(image.rows) + ", the sequence is " + std::to_string(size_.width) +
              "x" + std::to_string(size_.height));
  Require(image.depth() == depth_, where,
          "frame " + std::to_string(index) + " has a different bit depth from frame 0");
  return {image, index, TimestampS(index)};
}

}  // namespace mirrorcap
