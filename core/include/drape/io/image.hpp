#pragma once
// Rendered images to files through OpenImageIO: PNG (8-bit RGB or RGBA, clamped to [0, 1], no
// transfer curve applied) or OpenEXR (32-bit float: R, G, B, A and the layers depth.Z and
// median_depth.Z). The colour is taken as premultiplied by alpha (what the renderer gives over
// its default black background), as EXR stores it; for PNG, whose alpha is straight,
// OpenImageIO divides it by alpha.
// Written to a temporary file beside the target, then renamed.
#include <string>

#include "drape/render/splat.hpp"

namespace drape {

enum class ImageLayers { kColour, kColourAlpha, kAll };

// The format follows the extension (.png, .exr); depth layers need .exr. Throws drape::Error.
void write_image(const std::string& path, const RenderImage& image, ImageLayers layers = ImageLayers::kAll);

}  // namespace drape
