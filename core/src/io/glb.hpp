#pragma once
// Format code for the avatar file: the GLB container and typed tensors as glTF accessors.
// Nothing here knows what the tensors mean (that is avatar_file.cpp).
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tinygltf {
class Model;
}

namespace drape::glb {

// A float32 tensor as stored: shape, then row-major values.
struct Tensor {
  std::vector<long> shape;
  std::vector<float> values;
};

// Checks the container (magic, version, declared lengths, chunk layout, JSON nesting) before
// any parser sees the bytes, then parses with tinygltf, refusing external files and images.
// Returns the root DRAPE_avatar extension object and fills `model`.
nlohmann::json parse(const std::vector<unsigned char>& bytes, const std::string& source, tinygltf::Model& model);

// Reads the tensor `name` listed in the extension's "tensors" table, checking the accessor, its
// buffer view and the buffer bounds, the element type, the shape and that every value is finite.
Tensor read_tensor(const tinygltf::Model& model, const nlohmann::json& tensors, const std::string& name,
                   const std::string& source);

class Writer {
 public:
  void add_tensor(const std::string& name, std::vector<long> shape, const float* values);
  // `extension` gets "tensors" and "checksum" (over the whole file) added.
  std::vector<unsigned char> finish(nlohmann::json extension, const std::string& generator);

 private:
  std::vector<unsigned char> bin_;
  nlohmann::json tensors_ = nlohmann::json::object();
  struct View {
    std::size_t offset, bytes, count;
  };
  std::vector<View> views_;
};

// "fnv1a64:<16 hex digits>" of the bytes, reading [zero_at, zero_at + zero_len) as '0'.
std::string checksum(const unsigned char* data, std::size_t n, std::size_t zero_at = 0, std::size_t zero_len = 0);

}  // namespace drape::glb
