#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE
#include "glb.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <tiny_gltf.h>

#include "drape/error.hpp"
#include "drape/io/file.hpp"

namespace drape::glb {
namespace {

constexpr std::uint32_t kMagic = 0x46546C67;  // "glTF"
constexpr std::uint32_t kJsonChunk = 0x4E4F534A;
constexpr std::uint32_t kBinChunk = 0x004E4942;
constexpr const char* kExtension = "DRAPE_avatar";
constexpr int kMaxJsonDepth = 64;

std::uint32_t u32(const unsigned char* p) {
  std::uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

[[noreturn]] void fail(const std::string& source, const std::string& msg) { throw Error(source + ": " + msg); }

// nlohmann's and tinygltf's parsers recurse; bound the nesting so a hostile file cannot exhaust
// the stack.
void check_json_depth(const unsigned char* text, std::size_t n, const std::string& source) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char c = text[i];
    if (in_string) {
      if (c == '\\') ++i;
      else if (c == '"') in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > kMaxJsonDepth) fail(source, "JSON nests deeper than " + std::to_string(kMaxJsonDepth));
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
}

void check_container(const std::vector<unsigned char>& b, const std::string& source) {
  if (b.size() < 20) fail(source, "not a glTF binary file (only " + std::to_string(b.size()) + " bytes)");
  if (u32(b.data()) != kMagic) fail(source, "not a glTF binary file (wrong magic bytes)");
  if (u32(b.data() + 4) != 2) fail(source, "glTF container version " + std::to_string(u32(b.data() + 4)) + ", expected 2");
  if (u32(b.data() + 8) != b.size())
    fail(source, "file is " + std::to_string(b.size()) + " bytes but its header declares " +
                     std::to_string(u32(b.data() + 8)) + " (truncated or padded)");
  std::size_t at = 12;
  int chunk = 0;
  while (at < b.size()) {
    if (b.size() - at < 8) fail(source, "chunk header cut short at byte " + std::to_string(at));
    const std::size_t len = u32(b.data() + at), type = u32(b.data() + at + 4);
    if (len > b.size() - at - 8) fail(source, "chunk " + std::to_string(chunk) + " runs past the end of the file");
    if (chunk == 0 && type != kJsonChunk) fail(source, "first chunk is not JSON");
    if (chunk == 1 && type != kBinChunk) fail(source, "second chunk is not BIN");
    if (chunk == 0) check_json_depth(b.data() + at + 8, len, source);
    at += 8 + len;
    ++chunk;
  }
}

tinygltf::Value to_value(const nlohmann::json& j) {
  if (j.is_boolean()) return tinygltf::Value(j.get<bool>());
  if (j.is_number_integer()) return tinygltf::Value(j.get<int>());
  if (j.is_number()) return tinygltf::Value(j.get<double>());
  if (j.is_string()) return tinygltf::Value(j.get<std::string>());
  if (j.is_array()) {
    tinygltf::Value::Array a;
    for (const auto& e : j) a.push_back(to_value(e));
    return tinygltf::Value(std::move(a));
  }
  if (j.is_object()) {
    tinygltf::Value::Object o;
    for (const auto& [k, e] : j.items()) o[k] = to_value(e);
    return tinygltf::Value(std::move(o));
  }
  return tinygltf::Value();
}

const std::string kChecksumPlaceholder = "fnv1a64:0000000000000000";

// Offset of `text` inside the JSON chunk (the first occurrence; hex digits cannot appear earlier
// as a quoted string starting "fnv1a64:" except as the checksum itself).
std::size_t find_checksum(const std::vector<unsigned char>& bytes, const std::string& text) {
  const std::string quoted = "\"" + text + "\"";
  const std::size_t json_end = std::min(bytes.size(), std::size_t(20) + u32(bytes.data() + 12));
  const auto it = std::search(bytes.begin() + 20, bytes.begin() + long(json_end), quoted.begin(), quoted.end());
  return it == bytes.begin() + long(json_end) ? std::string::npos : std::size_t(it - bytes.begin()) + 1;
}

// External buffers: only files inside the glTF's own folder, never above it, at most 2 GiB.
struct ExternalFiles {
  std::filesystem::path base;  // empty: none allowed
};

bool inside_base(const std::string& path, const ExternalFiles& files) {
  if (files.base.empty()) return false;
  std::error_code ec;
  const auto full = std::filesystem::weakly_canonical(path, ec);
  if (ec) return false;
  const auto rel = full.lexically_relative(files.base);
  return !rel.empty() && *rel.begin() != ".." && std::filesystem::is_regular_file(full, ec);
}
// Existence is answered truthfully so that the read, which refuses, says why.
bool file_exists(const std::string& path, void*) {
  std::error_code ec;
  return std::filesystem::is_regular_file(path, ec);
}
std::string keep_path(const std::string& p, void*) { return p; }
bool read_external(std::vector<unsigned char>* out, std::string* err, const std::string& path, void* user) {
  const auto& files = *static_cast<ExternalFiles*>(user);
  if (!inside_base(path, files)) {
    if (err) *err = files.base.empty() ? "external file '" + path + "' refused: this file must be self-contained"
                                       : "external file '" + path + "' refused: it lies outside the glTF's folder";
    return false;
  }
  try {
    const std::string bytes = read_file(path, std::size_t(2) << 30, "2 GiB");
    out->assign(bytes.begin(), bytes.end());
    return true;
  } catch (const Error& e) {
    if (err) *err = e.what();
    return false;
  }
}
bool refuse_write(std::string*, const std::string&, const std::vector<unsigned char>&, void*) { return false; }
// Images stay encoded (a rig's textures go to Blender as the file holds them); whatever needs
// pixels decodes them itself.
bool keep_image(tinygltf::Image* image, const int, std::string*, std::string*, int, int, const unsigned char* bytes,
                int size, void*) {
  if (bytes && size > 0) image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

}  // namespace

std::string checksum(const unsigned char* data, std::size_t n, std::size_t zero_at, std::size_t zero_len) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char byte = i >= zero_at && i - zero_at < zero_len ? '0' : data[i];
    h = (h ^ byte) * 0x100000001b3ull;
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return std::string("fnv1a64:") + hex;
}

void load_model(const std::vector<unsigned char>& bytes, const std::string& source, tinygltf::Model& model,
                const std::string& base_dir) {
  const bool binary = bytes.size() >= 4 && u32(bytes.data()) == kMagic;
  if (binary) check_container(bytes, source);
  else check_json_depth(bytes.data(), bytes.size(), source);
  ExternalFiles files;
  if (!base_dir.empty()) {
    std::error_code ec;
    files.base = std::filesystem::weakly_canonical(base_dir, ec);
    if (ec) files.base.clear();
  }
  tinygltf::TinyGLTF loader;
  loader.SetFsCallbacks({file_exists, keep_path, read_external, refuse_write, &files});
  loader.SetImageLoader(keep_image, nullptr);
  std::string err, warn;
  bool ok = false;
  try {
    if (binary) {
      ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(), unsigned(bytes.size()), base_dir);
    } else {
      const std::string text(bytes.begin(), bytes.end());
      ok = loader.LoadASCIIFromString(&model, &err, &warn, text.data(), unsigned(text.size()), base_dir);
    }
  } catch (const std::exception& e) {
    fail(source, std::string("malformed glTF: ") + e.what());
  }
  if (!ok) fail(source, "malformed glTF: " + (err.empty() ? std::string("parser gave no reason") : err));
}

nlohmann::json parse(const std::vector<unsigned char>& bytes, const std::string& source, tinygltf::Model& model) {
  if (bytes.size() < 4 || u32(bytes.data()) != kMagic) check_container(bytes, source);  // names the problem
  load_model(bytes, source, model, "");
  // The extension is read from the JSON text itself: tinygltf narrows integers to int.
  const std::size_t json_len = u32(bytes.data() + 12);
  const nlohmann::json root = nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + long(json_len), nullptr, false);
  if (root.is_discarded() || !root.is_object()) fail(source, "malformed glTF: the JSON chunk does not parse");
  if (root.contains("extensionsRequired") && !root["extensionsRequired"].is_array())
    fail(source, "extensionsRequired must be an array");
  if (root.contains("extensionsRequired"))
    for (const auto& name : root["extensionsRequired"])
      if (!name.is_string() || name.get<std::string>() != kExtension)
        fail(source, "requires glTF extension " + name.dump() + ", which Drape does not support");
  if (!root.contains("extensions") || !root["extensions"].is_object() || !root["extensions"].contains(kExtension))
    fail(source, "no DRAPE_avatar extension: a glTF file, but not a Drape avatar");
  nlohmann::json ext = root["extensions"][kExtension];
  if (!ext.is_object()) fail(source, "DRAPE_avatar extension is not an object");
  if (!model.buffers.empty() && !model.buffers[0].uri.empty())
    fail(source, "buffer 0 must be the file's binary chunk, not a URI");
  // The checksum covers every byte of the file, with its own digits read as zeros, so a flipped
  // bit anywhere is caught.
  if (!ext.contains("checksum") || !ext["checksum"].is_string()) fail(source, "DRAPE_avatar has no checksum");
  const std::string stored = ext["checksum"].get<std::string>();
  if (stored.size() != kChecksumPlaceholder.size()) fail(source, "DRAPE_avatar checksum is malformed");
  const std::size_t at = find_checksum(bytes, stored);
  if (at == std::string::npos) fail(source, "DRAPE_avatar checksum is malformed");
  // The 16 hex digits after "fnv1a64:" count as the placeholder's zeros.
  const std::size_t digits = at + kChecksumPlaceholder.find(':') + 1;
  if (stored != checksum(bytes.data(), bytes.size(), digits, 16)) fail(source, "checksum mismatch: the file is corrupted");
  return ext;
}

Tensor read_tensor(const tinygltf::Model& model, const nlohmann::json& tensors, const std::string& name,
                   const std::string& source) {
  const std::string what = "tensor '" + name + "'";
  if (!tensors.is_object() || !tensors.contains(name)) fail(source, what + " is missing");
  const auto& entry = tensors[name];
  if (!entry.is_object() || !entry.contains("accessor") || !entry["accessor"].is_number_integer() ||
      !entry.contains("shape") || !entry["shape"].is_array())
    fail(source, what + " needs an integer 'accessor' and a 'shape' array");
  Tensor t;
  std::size_t numel = 1;
  for (const auto& d : entry["shape"]) {
    if (!d.is_number_integer() || d.get<long>() < 1 || d.get<long>() > (1L << 31))
      fail(source, what + " has an invalid dimension in its shape");
    t.shape.push_back(d.get<long>());
    numel *= std::size_t(d.get<long>());
    if (numel > (std::size_t(1) << 32)) fail(source, what + " is absurdly large");
  }
  const long index = entry["accessor"].get<long>();
  if (index < 0 || std::size_t(index) >= model.accessors.size()) fail(source, what + " names accessor " + std::to_string(index) + ", which does not exist");
  const tinygltf::Accessor& acc = model.accessors[std::size_t(index)];
  // glTF has no 16-bit float type: a bfloat16 tensor is an unsigned 16-bit accessor of the
  // values' high halves, marked so in the tensor table.
  const bool bf16 = entry.contains("encoding");
  if (bf16 && entry["encoding"] != "bfloat16") fail(source, what + " has an unknown 'encoding' (Drape knows \"bfloat16\")");
  const int component = bf16 ? TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT : TINYGLTF_COMPONENT_TYPE_FLOAT;
  if (acc.componentType != component || acc.type != TINYGLTF_TYPE_SCALAR || acc.normalized)
    fail(source, what + (bf16 ? " must be an unsigned 16-bit SCALAR accessor (bfloat16 bits)"
                              : " must be a float32 SCALAR accessor"));
  if (acc.sparse.isSparse) fail(source, what + " must not be sparse");
  if (acc.count != numel)
    fail(source, what + " holds " + std::to_string(acc.count) + " values but its shape needs " + std::to_string(numel));
  if (acc.bufferView < 0 || std::size_t(acc.bufferView) >= model.bufferViews.size())
    fail(source, what + " has no valid buffer view");
  const tinygltf::BufferView& view = model.bufferViews[std::size_t(acc.bufferView)];
  if (view.buffer != 0 || model.buffers.empty()) fail(source, what + " must live in the file's binary chunk");
  const std::size_t width = bf16 ? 2 : 4;
  if (view.byteStride != 0 && std::size_t(view.byteStride) != width) fail(source, what + " must be tightly packed");
  const auto& data = model.buffers[0].data;
  const std::size_t bytes = numel * width;
  if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset)
    fail(source, what + ": its buffer view runs past the end of the buffer");
  if (acc.byteOffset > view.byteLength || bytes > view.byteLength - acc.byteOffset)
    fail(source, what + ": its accessor runs past the end of its buffer view");
  t.values.resize(numel);
  const unsigned char* at = data.data() + view.byteOffset + acc.byteOffset;
  if (bf16) {
    for (std::size_t i = 0; i < numel; ++i) {
      std::uint16_t half;
      std::memcpy(&half, at + 2 * i, 2);
      const std::uint32_t bits = std::uint32_t(half) << 16;
      std::memcpy(&t.values[i], &bits, 4);
    }
  } else {
    std::memcpy(t.values.data(), at, bytes);
  }
  for (std::size_t i = 0; i < numel; ++i)
    if (!std::isfinite(t.values[i])) fail(source, what + " holds a non-finite value at index " + std::to_string(i));
  return t;
}

namespace {

int type_components(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR: return 1;
    case TINYGLTF_TYPE_VEC2: return 2;
    case TINYGLTF_TYPE_VEC3: return 3;
    case TINYGLTF_TYPE_VEC4: return 4;
    case TINYGLTF_TYPE_MAT4: return 16;
    default: return 0;
  }
}

int type_of(int components) {
  switch (components) {
    case 1: return TINYGLTF_TYPE_SCALAR;
    case 2: return TINYGLTF_TYPE_VEC2;
    case 3: return TINYGLTF_TYPE_VEC3;
    case 4: return TINYGLTF_TYPE_VEC4;
    default: return TINYGLTF_TYPE_MAT4;
  }
}

// Calls visit(element, component, pointer to the component's bytes) for every value of the
// accessor after checking that every byte it touches lies inside its view and buffer.
template <class Visit>
void each_component(const tinygltf::Model& model, int index, int components, const std::string& source,
                    const std::string& what, Visit&& visit) {
  if (index < 0 || std::size_t(index) >= model.accessors.size())
    fail(source, what + ": accessor " + std::to_string(index) + " does not exist");
  const tinygltf::Accessor& acc = model.accessors[std::size_t(index)];
  if (type_components(acc.type) != components)
    fail(source, what + ": accessor " + std::to_string(index) + " has the wrong type (" +
                     std::to_string(components) + " components expected)");
  if (acc.sparse.isSparse) fail(source, what + ": sparse accessors are not supported");
  const int size = tinygltf::GetComponentSizeInBytes(std::uint32_t(acc.componentType));
  if (size <= 0) fail(source, what + ": unknown component type " + std::to_string(acc.componentType));
  if (acc.count > (std::size_t(1) << 28)) fail(source, what + ": absurdly many elements");
  if (acc.count == 0) return;
  if (acc.bufferView < 0 || std::size_t(acc.bufferView) >= model.bufferViews.size())
    fail(source, what + " has no valid buffer view");
  const tinygltf::BufferView& view = model.bufferViews[std::size_t(acc.bufferView)];
  if (view.buffer < 0 || std::size_t(view.buffer) >= model.buffers.size()) fail(source, what + ": its buffer does not exist");
  const auto& data = model.buffers[std::size_t(view.buffer)].data;
  if (view.byteOffset > data.size() || view.byteLength > data.size() - view.byteOffset)
    fail(source, what + ": its buffer view runs past the end of the buffer");
  const std::size_t element = std::size_t(size) * std::size_t(components);
  const std::size_t stride = view.byteStride ? view.byteStride : element;
  if (stride < element) fail(source, what + ": its byte stride is smaller than one element");
  const std::size_t span = acc.byteOffset + (acc.count - 1) * stride + element;
  if (acc.byteOffset > view.byteLength || span > view.byteLength)
    fail(source, what + ": its accessor runs past the end of its buffer view");
  const unsigned char* base = data.data() + view.byteOffset + acc.byteOffset;
  for (std::size_t e = 0; e < acc.count; ++e)
    for (int c = 0; c < components; ++c) visit(e, c, base + e * stride + std::size_t(c) * std::size_t(size));
}

template <class T>
T load(const unsigned char* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

}  // namespace

std::vector<float> read_floats(const tinygltf::Model& model, int accessor, int components, const std::string& source,
                               const std::string& what) {
  std::vector<float> out;
  const int type = accessor >= 0 && std::size_t(accessor) < model.accessors.size()
                       ? model.accessors[std::size_t(accessor)].componentType : -1;
  const bool normalized = accessor >= 0 && std::size_t(accessor) < model.accessors.size() &&
                          model.accessors[std::size_t(accessor)].normalized;
  if (type != TINYGLTF_COMPONENT_TYPE_FLOAT && !(normalized && (type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
                                                                type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT)))
    if (type != -1) fail(source, what + " must be float32 or normalized unsigned 8/16-bit");
  each_component(model, accessor, components, source, what, [&](std::size_t e, int c, const unsigned char* p) {
    if (e == 0 && c == 0) out.reserve(model.accessors[std::size_t(accessor)].count * std::size_t(components));
    const float v = type == TINYGLTF_COMPONENT_TYPE_FLOAT ? load<float>(p)
                    : type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? float(*p) / 255.0f
                                                                    : float(load<std::uint16_t>(p)) / 65535.0f;
    if (!std::isfinite(v)) fail(source, what + " holds a non-finite value at element " + std::to_string(e));
    out.push_back(v);
  });
  return out;
}

std::vector<std::uint32_t> read_uints(const tinygltf::Model& model, int accessor, int components,
                                      const std::string& source, const std::string& what) {
  std::vector<std::uint32_t> out;
  const int type = accessor >= 0 && std::size_t(accessor) < model.accessors.size()
                       ? model.accessors[std::size_t(accessor)].componentType : -1;
  if (type != -1 && type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE && type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
      type != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
    fail(source, what + " must be unsigned 8, 16 or 32-bit integers");
  each_component(model, accessor, components, source, what, [&](std::size_t, int, const unsigned char* p) {
    out.push_back(type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ? *p
                  : type == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT ? load<std::uint16_t>(p)
                                                                   : load<std::uint32_t>(p));
  });
  return out;
}

Writer::Writer() : model_(std::make_unique<tinygltf::Model>()) {}
Writer::~Writer() = default;

int Writer::add_accessor(const void* values, std::size_t bytes, std::size_t count, int component_type, int components) {
  bin_.resize((bin_.size() + 3) & ~std::size_t(3));  // every view starts 4-byte aligned
  const std::size_t offset = bin_.size();
  bin_.resize(offset + bytes);
  if (bytes) std::memcpy(bin_.data() + offset, values, bytes);
  tinygltf::BufferView bv;
  bv.buffer = 0;
  bv.byteOffset = offset;
  bv.byteLength = bytes;
  model_->bufferViews.push_back(bv);
  tinygltf::Accessor acc;
  acc.bufferView = int(model_->bufferViews.size() - 1);
  acc.byteOffset = 0;
  acc.componentType = component_type;
  acc.type = type_of(components);
  acc.count = count;
  model_->accessors.push_back(acc);
  return int(model_->accessors.size() - 1);
}

int Writer::add_floats(const float* values, std::size_t count, int components) {
  const int index = add_accessor(values, count * std::size_t(components) * 4, count, TINYGLTF_COMPONENT_TYPE_FLOAT, components);
  // glTF wants min and max on POSITION; cheap to give for every float accessor.
  auto& acc = model_->accessors.back();
  acc.minValues.assign(std::size_t(components), 0);
  acc.maxValues.assign(std::size_t(components), 0);
  for (std::size_t e = 0; e < count; ++e)
    for (int c = 0; c < components; ++c) {
      const double v = values[e * std::size_t(components) + std::size_t(c)];
      if (e == 0 || v < acc.minValues[std::size_t(c)]) acc.minValues[std::size_t(c)] = v;
      if (e == 0 || v > acc.maxValues[std::size_t(c)]) acc.maxValues[std::size_t(c)] = v;
    }
  if (count == 0) acc.minValues.clear(), acc.maxValues.clear();
  return index;
}

int Writer::add_uints(const std::uint32_t* values, std::size_t count, int components) {
  return add_accessor(values, count * std::size_t(components) * 4, count, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, components);
}

int Writer::add_ushorts(const std::uint16_t* values, std::size_t count, int components) {
  return add_accessor(values, count * std::size_t(components) * 2, count, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, components);
}

void Writer::add_tensor(const std::string& name, std::vector<long> shape, const float* values) {
  std::size_t count = 1;
  for (long d : shape) count *= std::size_t(d);
  // Tensors whose every value is a bfloat16 value (as Drape's trainers leave weights) are
  // stored at half the size, losslessly.
  std::vector<std::uint16_t> halves(count);
  bool bf16 = count > 0;
  for (std::size_t i = 0; bf16 && i < count; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &values[i], 4);
    bf16 = (bits & 0xffffu) == 0;
    halves[i] = std::uint16_t(bits >> 16);
  }
  if (bf16) {
    const int index = add_accessor(halves.data(), count * 2, count, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, 1);
    tensors_[name] = {{"accessor", index}, {"shape", shape}, {"encoding", "bfloat16"}};
    return;
  }
  const int index = add_accessor(values, count * 4, count, TINYGLTF_COMPONENT_TYPE_FLOAT, 1);
  tensors_[name] = {{"accessor", index}, {"shape", shape}};
}

std::vector<unsigned char> Writer::finish(nlohmann::json extension, const std::string& generator) {
  tinygltf::Model& model = *model_;
  model.asset.version = "2.0";
  model.asset.generator = generator;
  tinygltf::Buffer buffer;
  buffer.data = bin_;
  model.buffers.push_back(std::move(buffer));
  extension["tensors"] = tensors_;
  extension["checksum"] = kChecksumPlaceholder;
  model.extensions[kExtension] = to_value(extension);
  model.extensionsUsed.push_back(kExtension);
  std::ostringstream out;
  tinygltf::TinyGLTF writer;
  if (!writer.WriteGltfSceneToStream(&model, out, false, true)) throw Error("could not encode the glTF file");
  const std::string s = out.str();
  std::vector<unsigned char> bytes(s.begin(), s.end());
  const std::size_t at = find_checksum(bytes, kChecksumPlaceholder);
  if (at == std::string::npos) throw Error("could not place the checksum in the glTF file");
  const std::string sum = checksum(bytes.data(), bytes.size());
  std::copy(sum.begin(), sum.end(), bytes.begin() + long(at));
  return bytes;
}

}  // namespace drape::glb
