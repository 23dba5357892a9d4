#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <fstream>
#include <limits>

#include "drape/error.hpp"
#include "drape/io/image.hpp"

using namespace drape;

namespace {

RenderImage gradient(int w, int h) {
  RenderImage img;
  img.width = w;
  img.height = h;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img.rgb.insert(img.rgb.end(), {float(x) / w, float(y) / h, 1.5f});  // blue past 1: PNG clamps it
      img.alpha.push_back(0.25f);
      img.depth.push_back(2.0f + x);
      img.median_depth.push_back(x == 0 ? std::numeric_limits<float>::infinity() : 3.0f);
    }
  return img;
}

}  // namespace

TEST(Image, ExrHoldsRgbaAndBothDepthLayers) {
  const auto path = (std::filesystem::temp_directory_path() / "drape_layers.exr").string();
  write_image(path, gradient(8, 4));
  auto in = OIIO::ImageInput::open(path);
  ASSERT_TRUE(in);
  const OIIO::ImageSpec& spec = in->spec();
  EXPECT_EQ(spec.width, 8);
  EXPECT_EQ(spec.nchannels, 6);
  std::vector<std::string> names(spec.channelnames.begin(), spec.channelnames.end());
  std::sort(names.begin(), names.end());
  EXPECT_EQ(names, (std::vector<std::string>{"A", "B", "G", "R", "depth.Z", "median_depth.Z"}));
  std::vector<float> px(std::size_t(8) * 4 * 6);
  ASSERT_TRUE(in->read_image(0, 0, 0, 6, OIIO::TypeDesc::FLOAT, px.data()));
  const auto channel = [&](const std::string& name) {
    return int(std::find(spec.channelnames.begin(), spec.channelnames.end(), name) - spec.channelnames.begin());
  };
  const std::size_t at = (2 * 8 + 5) * 6;  // x 5, y 2
  EXPECT_FLOAT_EQ(px[at + channel("R")], 5.0f / 8);
  EXPECT_FLOAT_EQ(px[at + channel("B")], 1.5f);  // float: not clamped
  EXPECT_FLOAT_EQ(px[at + channel("A")], 0.25f);
  EXPECT_FLOAT_EQ(px[at + channel("depth.Z")], 7.0f);
  EXPECT_FLOAT_EQ(px[at + channel("median_depth.Z")], 3.0f);
  in->close();
  std::filesystem::remove(path);
}

TEST(Image, PngHoldsEightBitStraightRgba) {
  // The renderer's colour is premultiplied by alpha (over a black background); PNG stores it
  // divided by alpha, clamped to [0, 1].
  const auto path = (std::filesystem::temp_directory_path() / "drape_colour.png").string();
  write_image(path, gradient(8, 4));
  OIIO::ImageSpec raw;
  raw.attribute("oiio:UnassociatedAlpha", 1);  // read what the file holds
  auto in = OIIO::ImageInput::open(path, &raw);
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().nchannels, 4);
  EXPECT_EQ(in->spec().format, OIIO::TypeDesc::UINT8);
  std::vector<unsigned char> px(8 * 4 * 4);
  ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
  EXPECT_NEAR(px[(2 * 8 + 1) * 4], 127.5, 0.5);  // R = (1/8) / 0.25
  EXPECT_EQ(px[(2 * 8 + 1) * 4 + 2], 255);  // B past 1: clamped
  EXPECT_EQ(px[(2 * 8 + 1) * 4 + 3], 64);   // A = 0.25
  in->close();
  std::filesystem::remove(path);
}

TEST(Image, BadRequestsFailWithoutTouchingTheTarget) {
  const auto dir = std::filesystem::temp_directory_path();
  EXPECT_THROW(write_image((dir / "x.jpg").string(), gradient(2, 2)), Error);
  RenderImage wrong = gradient(2, 2);
  wrong.rgb.pop_back();
  EXPECT_THROW(write_image((dir / "x.png").string(), wrong), Error);
  // A target that cannot be written (its folder is missing): an error.
  EXPECT_THROW(write_image((dir / "drape_no_such_folder" / "x.exr").string(), gradient(2, 2)), Error);
  // A target that cannot be replaced (a folder holding a file): an error, the folder and its
  // file kept, and no temporary file left beside it.
  const auto folder = dir / "drape_taken.exr";
  std::filesystem::create_directories(folder);
  { std::ofstream(folder / "keep") << "data"; }
  EXPECT_THROW(write_image(folder.string(), gradient(2, 2)), Error);
  EXPECT_TRUE(std::filesystem::exists(folder / "keep"));
  EXPECT_FALSE(std::filesystem::exists(folder.string() + ".partial.exr"));
  std::filesystem::remove_all(folder);
}
