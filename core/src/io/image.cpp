#include "drape/io/image.hpp"

#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <filesystem>
#include <vector>

#include "drape/error.hpp"

namespace drape {

void write_image(const std::string& path, const RenderImage& image, ImageLayers layers) {
  std::string ext = std::filesystem::path(path).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  const bool exr = ext == ".exr";
  if (!exr && ext != ".png") throw Error(path + ": write images as .png or .exr");
  if (!exr && layers == ImageLayers::kAll) layers = ImageLayers::kColourAlpha;  // PNG holds no depth
  const std::size_t pixels = std::size_t(image.width) * image.height;
  if (image.width < 1 || image.height < 1 || image.rgb.size() != 3 * pixels ||
      (layers != ImageLayers::kColour && image.alpha.size() != pixels) ||
      (layers == ImageLayers::kAll && (image.depth.size() != pixels || image.median_depth.size() != pixels)))
    throw Error(path + ": the image's layers do not match its size");
  std::vector<std::string> names{"R", "G", "B"};
  if (layers != ImageLayers::kColour) names.push_back("A");
  if (layers == ImageLayers::kAll) names.insert(names.end(), {"depth.Z", "median_depth.Z"});
  const int channels = int(names.size());
  std::vector<float> interleaved(pixels * channels);
  for (std::size_t i = 0; i < pixels; ++i) {
    float* px = &interleaved[i * channels];
    for (int c = 0; c < 3; ++c) px[c] = image.rgb[3 * i + c];
    if (channels > 3) px[3] = image.alpha[i];
    if (channels > 4) {
      px[4] = image.depth[i];
      px[5] = image.median_depth[i];
    }
  }
  if (!exr)
    for (float& v : interleaved) v = std::clamp(v, 0.0f, 1.0f);
  OIIO::ImageSpec spec(image.width, image.height, channels, exr ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
  spec.channelnames = names;
  if (channels > 3) spec.alpha_channel = 3;
  if (channels > 4) spec.z_channel = 4;
  const std::string temporary = path + ".partial" + ext;
  auto out = OIIO::ImageOutput::create(temporary);
  if (!out) throw Error(path + ": OpenImageIO cannot write this format (" + OIIO::geterror() + ")");
  if (!out->open(temporary, spec) || !out->write_image(OIIO::TypeDesc::FLOAT, interleaved.data()) || !out->close()) {
    const std::string why = out->geterror();
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw Error(path + ": writing failed (" + why + ")");
  }
  std::error_code failed, ignored;
  std::filesystem::rename(temporary, path, failed);
  if (failed) {
    std::filesystem::remove(temporary, ignored);
    throw Error(path + ": could not move the finished image into place (" + failed.message() + ")");
  }
}

}  // namespace drape
