#pragma once
// What a dense layer applies to each output as it writes it. Its own header, with no includes,
// because the kernels built once per instruction set read it too.

namespace drape {

enum class Activation { kNone, kGelu, kSoftplus };

}  // namespace drape
