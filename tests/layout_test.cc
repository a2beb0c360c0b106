#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>

#include "mirrorcap/capture/view_layout.h"
#include "mirrorcap/common/errors.h"

using namespace mirrorcap;
using nlohmann::json;

namespace {
json ThreeViewJson() {
  return json::parse(R"({"image_size":[640,360],"views":[
    {"name":"left","mirror":true,"polygon":[[0,0],[180,0],[180,359],[0,359]]},
    {"name":"front","mirror":false,"polygon":[[181,0],[458,0],[458,359],[181,359]]},
    {"name":"right","mirror":true,"polygon":[[459,20],[639,0],[639,359],[459,340]]}]})");
}

void ExpectLayoutError(const json& j, const std::string& needle) {
  try {
    LayoutFromJson(j, "layout.json");
    ADD_FAILURE() << "expected an error mentioning '" << needle << "'";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("layout.json"), std::string::npos) << e.what();
  }
}
}  // namespace

TEST(Layout, ParsesAndRoundTrips) {
  ViewLayout layout = LayoutFromJson(ThreeViewJson(), "t");
  ASSERT_EQ(layout.views.size(), 3u);
  EXPECT_EQ(layout.ViewIndex("front"), 1);
  EXPECT_TRUE(layout.views[2].mirror);
  ViewLayout back = LayoutFromJson(LayoutToJson(layout), "t");
  EXPECT_EQ(back.views[2].polygon[0], layout.views[2].polygon[0]);
}

TEST(Layout, FrontOnlyIsValid) {
  ViewLayout whole = WholeImageLayout({320, 240});
  std::string why;
  EXPECT_TRUE(ValidateLayout(whole, &why)) << why;
  EXPECT_NO_THROW(LayoutFromJson(LayoutToJson(whole), "t"));
}

TEST(Layout, RejectsBadLayouts) {
  json outside = ThreeViewJson();
  outside["views"][0]["polygon"][1] = {700, 0};
  ExpectLayoutError(outside, "outside");

  json bowtie = ThreeViewJson();
  bowtie["views"][1]["polygon"] = json::parse("[[181,0],[458,359],[458,0],[181,359]]");
  ExpectLayoutError(bowtie, "self-intersecting");

  json overlap = ThreeViewJson();
  overlap["views"][1]["polygon"][0] = {100, 0};
  overlap["views"][1]["polygon"][3] = {100, 359};
  ExpectLayoutError(overlap, "overlap");

  json unknown = ThreeViewJson();
  unknown["views"][0]["colour"] = "red";
  ExpectLayoutError(unknown, "unknown field 'colour'");
  json unknown_top = ThreeViewJson();
  unknown_top["rig"] = 1;
  ExpectLayoutError(unknown_top, "unknown field 'rig'");

  json dup = ThreeViewJson();
  dup["views"][2]["name"] = "left";
  ExpectLayoutError(dup, "duplicate");

  json few = ThreeViewJson();
  few["views"][0]["polygon"] = json::parse("[[0,0],[10,10]]");
  ExpectLayoutError(few, "3 vertices");

  json no_mirror = ThreeViewJson();
  no_mirror["views"][0].erase("mirror");
  ExpectLayoutError(no_mirror, "mirror");
}

TEST(Layout, ImageSizeMismatchIsReported) {
  ViewLayout layout = LayoutFromJson(ThreeViewJson(), "t");
  EXPECT_NO_THROW(CheckLayoutMatchesFrame(layout, {640, 360}, "clip"));
  try {
    CheckLayoutMatchesFrame(layout, {1280, 720}, "clip.mkv");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("1280x720"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("clip.mkv"), std::string::npos);
  }
}

TEST(Layout, CropsMapBackToFullImagePixels) {
  ViewLayout layout = LayoutFromJson(ThreeViewJson(), "t");
  cv::Mat frame(360, 640, CV_8UC3);
  cv::randu(frame, 0, 255);
  for (int v = 0; v < 3; ++v) {
    for (bool unmirror : {false, true}) {
      ViewCrop crop = ExtractView(frame, layout, v, unmirror);
      EXPECT_EQ(crop.unmirrored, unmirror && layout.views[v].mirror);
      // Every crop pixel is the full-image pixel it maps to.
      for (int y = 0; y < crop.image.rows; y += 7) {
        for (int x = 0; x < crop.image.cols; x += 5) {
          cv::Point2d full = crop.ToFull({double(x), double(y)});
          ASSERT_EQ(crop.image.at<cv::Vec3b>(y, x),
                    frame.at<cv::Vec3b>(cvRound(full.y), cvRound(full.x)));
          cv::Point2d again = crop.ToCrop(full);
          ASSERT_DOUBLE_EQ(again.x, x);
          ASSERT_DOUBLE_EQ(again.y, y);
        }
      }
      // Sub-pixel coordinates map consistently too.
      cv::Point2d p = crop.ToFull({10.25, 3.5});
      cv::Point2d q = crop.ToCrop(p);
      EXPECT_NEAR(q.x, 10.25, 1e-12);
    }
  }
  // The right view's mask follows its trapezoid: its top-left corner is outside.
  ViewCrop right = ExtractView(frame, layout, 2, false);
  EXPECT_EQ(right.mask.at<uchar>(0, 0), 0);
  EXPECT_EQ(right.mask.at<uchar>(180, 90), 255);
}
