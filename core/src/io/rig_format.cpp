#include "rig_format.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <tiny_gltf.h>

#include "drape/error.hpp"

namespace drape::glb {
namespace {

using Mat4 = Eigen::Matrix4d;

[[noreturn]] void fail(const std::string& source, const std::string& msg) { throw Error(source + ": " + msg); }

Mat4 local_matrix(const tinygltf::Node& n, const std::string& source) {
  Mat4 m = Mat4::Identity();
  if (!n.matrix.empty()) {
    if (n.matrix.size() != 16) fail(source, "node '" + n.name + "' has a matrix without 16 values");
    for (int i = 0; i < 16; ++i) m(i % 4, i / 4) = n.matrix[std::size_t(i)];  // column-major
  } else {
    Eigen::Affine3d a = Eigen::Affine3d::Identity();
    if (!n.translation.empty()) {
      if (n.translation.size() != 3) fail(source, "node '" + n.name + "' has a malformed translation");
      a.translate(Vec3(n.translation[0], n.translation[1], n.translation[2]));
    }
    if (!n.rotation.empty()) {
      if (n.rotation.size() != 4) fail(source, "node '" + n.name + "' has a malformed rotation");
      Quat q(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);  // glTF: x, y, z, w
      if (!q.coeffs().allFinite() || q.norm() < 1e-6) fail(source, "node '" + n.name + "' has an invalid rotation");
      a.rotate(q.normalized());
    }
    if (!n.scale.empty()) {
      if (n.scale.size() != 3) fail(source, "node '" + n.name + "' has a malformed scale");
      a.scale(Vec3(n.scale[0], n.scale[1], n.scale[2]));
    }
    m = a.matrix();
  }
  if (!m.allFinite()) fail(source, "node '" + n.name + "' has a non-finite transform");
  return m;
}

Quat rotation_of(const Mat4& m, const std::string& what, const std::string& source) {
  try {
    return rotation_from_matrix(m.topLeftCorner<3, 3>());
  } catch (const Error& e) {
    fail(source, what + ": " + e.what());
  }
}

}  // namespace

Hierarchy hierarchy(const tinygltf::Model& model, const std::string& source) {
  const int N = int(model.nodes.size());
  Hierarchy h;
  h.parent.assign(std::size_t(N), -1);
  for (int i = 0; i < N; ++i)
    for (int c : model.nodes[std::size_t(i)].children) {
      if (c < 0 || c >= N) fail(source, "node " + std::to_string(i) + " has child " + std::to_string(c) + ", which does not exist");
      if (h.parent[std::size_t(c)] != -1 || c == i) fail(source, "node " + std::to_string(c) + " has more than one parent");
      h.parent[std::size_t(c)] = i;
    }
  h.global.assign(std::size_t(N), Mat4::Identity());
  std::vector<int> stack;
  for (int i = N - 1; i >= 0; --i)
    if (h.parent[std::size_t(i)] < 0) stack.push_back(i);
  while (!stack.empty()) {
    const int n = stack.back();
    stack.pop_back();
    h.order.push_back(n);
    const int p = h.parent[std::size_t(n)];
    h.global[std::size_t(n)] = (p < 0 ? Mat4::Identity() : h.global[std::size_t(p)]) * local_matrix(model.nodes[std::size_t(n)], source);
    const auto& children = model.nodes[std::size_t(n)].children;
    for (auto it = children.rbegin(); it != children.rend(); ++it) stack.push_back(*it);
  }
  if (int(h.order.size()) != N) fail(source, "the node hierarchy has a cycle");
  return h;
}

namespace {

std::vector<Mat4> inverse_binds(const tinygltf::Model& model, const tinygltf::Skin& skin, const std::string& source) {
  std::vector<Mat4> out(skin.joints.size(), Mat4::Identity());
  if (skin.inverseBindMatrices < 0) return out;
  const std::vector<float> v = read_floats(model, skin.inverseBindMatrices, 16, source, "skin '" + skin.name + "' inverse bind matrices");
  if (v.size() != 16 * skin.joints.size()) fail(source, "skin '" + skin.name + "' needs one inverse bind matrix per joint");
  for (std::size_t k = 0; k < out.size(); ++k)
    for (int i = 0; i < 16; ++i) out[k](i % 4, i / 4) = v[16 * k + std::size_t(i)];
  return out;
}

void unique_names(std::vector<std::string>& names) {
  std::set<std::string> used;
  for (std::size_t j = 0; j < names.size(); ++j) {
    std::string base = names[j].empty() ? "joint_" + std::to_string(j) : names[j], name = base;
    for (int k = 2; used.count(name); ++k) name = base + "_" + std::to_string(k);
    used.insert(name);
    names[j] = name;
  }
}

// Joints in the order the skins list them (the order their author chose) when every parent
// comes before its children there; otherwise in hierarchy order.
std::vector<int> joint_order(const tinygltf::Model& model, const Hierarchy& h, const std::vector<char>& is_joint) {
  std::vector<int> order;
  std::vector<char> listed(is_joint.size(), 0);
  for (const auto& skin : model.skins)
    for (int j : skin.joints)
      if (!listed[std::size_t(j)]) listed[std::size_t(j)] = 1, order.push_back(j);
  std::vector<char> seen(is_joint.size(), 0);
  bool parents_first = true;
  for (int n : order) {
    for (int a = h.parent[std::size_t(n)]; a >= 0; a = h.parent[std::size_t(a)])
      if (is_joint[std::size_t(a)]) {
        parents_first = parents_first && seen[std::size_t(a)];
        break;
      }
    seen[std::size_t(n)] = 1;
  }
  if (!parents_first) {
    order.clear();
    for (int n : h.order)
      if (is_joint[std::size_t(n)]) order.push_back(n);
  }
  return order;
}

std::vector<char> joint_flags(const tinygltf::Model& model, const std::string& source) {
  const int N = int(model.nodes.size());
  std::vector<char> is_joint(std::size_t(N), 0);
  for (const auto& skin : model.skins)
    for (int j : skin.joints) {
      if (j < 0 || j >= N) fail(source, "skin '" + skin.name + "' lists node " + std::to_string(j) + ", which does not exist");
      is_joint[std::size_t(j)] = 1;
    }
  return is_joint;
}

}  // namespace

bool has_rig(const tinygltf::Model& model) { return !model.skins.empty(); }

std::vector<int> joint_nodes(const tinygltf::Model& model, const Hierarchy& h, const std::string& source) {
  return joint_order(model, h, joint_flags(model, source));
}

// The model's materials and the textures their base colours use, checked.
static void read_materials(const tinygltf::Model& model, const std::string& source, Rig& rig) {
  std::map<int, int> texture_of;  // glTF texture -> index in rig.textures
  for (std::size_t i = 0; i < model.materials.size(); ++i) {
    const tinygltf::Material& m = model.materials[i];
    const tinygltf::PbrMetallicRoughness& pbr = m.pbrMetallicRoughness;
    RigMaterial out;
    out.name = m.name.empty() ? "material " + std::to_string(i) : m.name;
    const std::string what = "material '" + out.name + "'";
    if (pbr.baseColorFactor.size() != 4) fail(source, what + ": its base colour factor needs 4 values");
    for (int c = 0; c < 4; ++c) {  // exporters round: a hair past [0, 1] is the bound, more is an error
      const double v = pbr.baseColorFactor[std::size_t(c)];
      out.base_color[std::size_t(c)] = float(v >= -1e-3 && v <= 1 + 1e-3 ? std::clamp(v, 0.0, 1.0) : v);
    }
    out.metallic = float(pbr.metallicFactor);
    out.roughness = float(pbr.roughnessFactor);
    out.alpha_mode = m.alphaMode;
    out.alpha_cutoff = float(m.alphaCutoff);
    out.double_sided = m.doubleSided;
    // A texture on a second UV set is left out (the rig's meshes carry one); the factor stays.
    if (const int t = pbr.baseColorTexture.index; t >= 0 && pbr.baseColorTexture.texCoord == 0) {
      if (std::size_t(t) >= model.textures.size())
        fail(source, what + " names texture " + std::to_string(t) + " of " + std::to_string(model.textures.size()));
      const int src = model.textures[std::size_t(t)].source;
      if (src < 0 || std::size_t(src) >= model.images.size())
        fail(source, what + ": its texture names image " + std::to_string(src) + " of " + std::to_string(model.images.size()));
      if (const auto it = texture_of.find(t); it != texture_of.end()) {
        out.base_color_texture = it->second;
      } else {
        const tinygltf::Image& image = model.images[std::size_t(src)];
        RigTexture tex;
        tex.name = image.name.empty() ? "texture " + std::to_string(t) : image.name;
        tex.mime_type = image.mimeType;
        tex.encoded = image.image;
        if (tex.encoded.empty()) tex.uri = image.uri;  // an image beside the file
        if (tex.encoded.empty() && (tex.uri.empty() || tex.uri.rfind("data:", 0) == 0))
          fail(source, what + ": its texture's image holds no data");
        out.base_color_texture = texture_of[t] = int(rig.textures.size());
        rig.textures.push_back(std::move(tex));
      }
    }
    rig.materials.push_back(std::move(out));
  }
}

Rig read_rig(const tinygltf::Model& model, const std::string& source) {
  if (model.skins.empty()) fail(source, "has no skin: not a rigged character");
  const Hierarchy h = hierarchy(model, source);
  const int N = int(model.nodes.size());

  const std::vector<char> is_joint = joint_flags(model, source);
  // The rest pose is the bind pose the meshes were skinned in: joint = mesh node * IBM^-1 (the
  // node hierarchy may hold an animation pose instead, as mannequiny's does). Joints of a skin
  // no mesh uses, or without inverse bind matrices, rest where the hierarchy puts them.
  std::vector<Mat4> rest = h.global;
  std::vector<char> bound(std::size_t(N), 0);
  std::vector<std::vector<Mat4>> skin_ibms;  // read once per skin, used again for the meshes
  for (const auto& skin : model.skins) skin_ibms.push_back(inverse_binds(model, skin, source));
  for (std::size_t s = 0; s < model.skins.size(); ++s) {
    const tinygltf::Skin& skin = model.skins[s];
    if (skin.inverseBindMatrices < 0) continue;
    int mesh_node = -1;
    for (int n : h.order)
      if (model.nodes[std::size_t(n)].skin == int(s) && model.nodes[std::size_t(n)].mesh >= 0) {
        mesh_node = n;
        break;
      }
    if (mesh_node < 0) continue;
    const std::vector<Mat4>& ibm = skin_ibms[s];
    for (std::size_t k = 0; k < skin.joints.size(); ++k) {
      const std::size_t j = std::size_t(skin.joints[k]);
      if (bound[j]) continue;
      if (std::abs(ibm[k].determinant()) < 1e-12 || !ibm[k].allFinite())
        fail(source, "skin '" + skin.name + "' has a singular inverse bind matrix for joint " + std::to_string(k));
      rest[j] = h.global[std::size_t(mesh_node)] * ibm[k].inverse();
      bound[j] = 1;
    }
  }
  const std::vector<int> order = joint_order(model, h, is_joint);
  Rig rig;
  std::vector<int> joint_of_node(std::size_t(N), -1);
  for (int n : order) {
    int parent = -1;
    for (int a = h.parent[std::size_t(n)]; a >= 0 && parent < 0; a = h.parent[std::size_t(a)]) parent = joint_of_node[std::size_t(a)];
    joint_of_node[std::size_t(n)] = rig.joint_count();
    rig.joint_names.push_back(model.nodes[std::size_t(n)].name);
    rig.parents.push_back(parent);
    const Mat4& g = rest[std::size_t(n)];
    rig.rest_rotations.push_back(rotation_of(g, "joint '" + model.nodes[std::size_t(n)].name + "'", source));
    rig.rest_positions.push_back(g.topRightCorner<3, 1>());
  }
  unique_names(rig.joint_names);

  read_materials(model, source, rig);

  // One budget for the whole rig: many nodes can share one mesh, many primitives one accessor.
  constexpr std::size_t kMaxVertices = std::size_t(1) << 26, kMaxIndices = std::size_t(1) << 28;
  std::size_t total_vertices = 0, total_indices = 0;
  for (int n : h.order) {
    const tinygltf::Node& node = model.nodes[std::size_t(n)];
    if (node.mesh < 0) continue;
    if (std::size_t(node.mesh) >= model.meshes.size()) fail(source, "node '" + node.name + "' names a mesh that does not exist");
    const tinygltf::Mesh& mesh = model.meshes[std::size_t(node.mesh)];
    const std::string what = "mesh '" + mesh.name + "'";
    // Per skin joint (or, unskinned, the one joint the node hangs from): the rig joint and the
    // matrix taking bind-space vertices to the rest pose.
    std::vector<int> joint_index;
    std::vector<Mat4> to_rest;
    if (node.skin >= 0) {
      if (std::size_t(node.skin) >= model.skins.size()) fail(source, "node '" + node.name + "' names a skin that does not exist");
      const tinygltf::Skin& skin = model.skins[std::size_t(node.skin)];
      const std::vector<Mat4>& ibm = skin_ibms[std::size_t(node.skin)];
      for (std::size_t k = 0; k < skin.joints.size(); ++k) {
        joint_index.push_back(joint_of_node[std::size_t(skin.joints[k])]);
        to_rest.push_back(rest[std::size_t(skin.joints[k])] * ibm[k]);
      }
    } else {
      // A rigid mesh follows the joint it hangs from, at that joint's rest.
      int joint_node = -1;
      for (int a = n; a >= 0 && joint_node < 0; a = h.parent[std::size_t(a)])
        if (joint_of_node[std::size_t(a)] >= 0) joint_node = a;
      if (joint_node < 0) continue;  // scenery outside the rig
      joint_index.push_back(joint_of_node[std::size_t(joint_node)]);
      to_rest.push_back(rest[std::size_t(joint_node)] * h.global[std::size_t(joint_node)].inverse() * h.global[std::size_t(n)]);
    }
    if (joint_index.empty()) fail(source, what + ": its skin has no joints");

    RigMesh out;
    out.name = mesh.name.empty() ? node.name : mesh.name;
    bool normals = true, uvs = true;
    std::map<std::vector<int>, std::uint32_t> shared;  // attribute accessors -> first vertex
    for (std::size_t pi = 0; pi < mesh.primitives.size(); ++pi) {
      const tinygltf::Primitive& prim = mesh.primitives[pi];
      if (prim.material < -1 || prim.material >= int(model.materials.size()))
        fail(source, what + " primitive " + std::to_string(pi) + " names material " + std::to_string(prim.material) +
                         " of " + std::to_string(model.materials.size()));
      out.part_materials.push_back(prim.material);
      if (prim.mode != -1 && prim.mode != TINYGLTF_MODE_TRIANGLES) continue;  // points and lines are not surfaces
      const auto attr = [&](const char* key) {
        const auto it = prim.attributes.find(key);
        return it == prim.attributes.end() ? -1 : it->second;
      };
      const std::string pwhat = what + " primitive " + std::to_string(pi);
      if (attr("POSITION") < 0) fail(source, pwhat + " has no POSITION");
      normals = normals && attr("NORMAL") >= 0;
      uvs = uvs && attr("TEXCOORD_0") >= 0;
      const std::vector<int> key{attr("POSITION"), attr("NORMAL"), attr("TEXCOORD_0"), attr("JOINTS_0"), attr("WEIGHTS_0")};
      std::uint32_t first;
      std::size_t count;
      if (const auto it = shared.find(key); it != shared.end()) {
        first = it->second;
        count = model.accessors[std::size_t(key[0])].count;
      } else {
        const std::vector<float> pos = read_floats(model, key[0], 3, source, pwhat + " POSITION");
        count = pos.size() / 3;
        total_vertices += count;
        if (total_vertices > kMaxVertices) fail(source, "the rig's meshes have absurdly many vertices");
        first = std::uint32_t(out.vertices());
        shared[key] = first;
        const std::vector<float> nrm = key[1] >= 0 ? read_floats(model, key[1], 3, source, pwhat + " NORMAL") : std::vector<float>();
        const std::vector<float> uv = key[2] >= 0 ? read_floats(model, key[2], 2, source, pwhat + " TEXCOORD_0") : std::vector<float>();
        std::vector<std::uint32_t> js;
        std::vector<float> ws;
        if (node.skin >= 0) {
          if (key[3] < 0 || key[4] < 0) fail(source, pwhat + " is skinned but has no JOINTS_0 / WEIGHTS_0");
          js = read_uints(model, key[3], 4, source, pwhat + " JOINTS_0");
          ws = read_floats(model, key[4], 4, source, pwhat + " WEIGHTS_0");
        } else {
          js.assign(4 * count, 0);
          ws.assign(4 * count, 0.0f);
          for (std::size_t v = 0; v < count; ++v) ws[4 * v] = 1.0f;
        }
        if ((!nrm.empty() && nrm.size() != 3 * count) || (!uv.empty() && uv.size() != 2 * count) ||
            js.size() != 4 * count || ws.size() != 4 * count)
          fail(source, pwhat + ": its attributes disagree on the vertex count");
        for (std::size_t v = 0; v < count; ++v) {
          double sum = 0;
          for (int k = 0; k < 4; ++k) {
            if (js[4 * v + std::size_t(k)] >= joint_index.size())
              fail(source, pwhat + ": vertex " + std::to_string(v) + " names skin joint " +
                               std::to_string(js[4 * v + std::size_t(k)]) + " of " + std::to_string(joint_index.size()));
            if (ws[4 * v + std::size_t(k)] < 0) fail(source, pwhat + ": vertex " + std::to_string(v) + " has a negative weight");
            sum += ws[4 * v + std::size_t(k)];
          }
          Mat4 m = Mat4::Zero();
          int joints[4];
          float weights[4];
          for (int k = 0; k < 4; ++k) {
            const std::uint32_t sj = js[4 * v + std::size_t(k)];
            weights[k] = sum > 0 ? float(ws[4 * v + std::size_t(k)] / sum) : (k == 0 ? 1.0f : 0.0f);
            joints[k] = joint_index[sj];
            m += double(weights[k]) * to_rest[sj];
          }
          const Eigen::Vector4d p = m * Eigen::Vector4d(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2], 1.0);
          for (int c = 0; c < 3; ++c) out.positions.push_back(float(p[c]));
          if (!nrm.empty()) {
            Vec3 nv = m.topLeftCorner<3, 3>().inverse().transpose() * Vec3(nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]);
            if (!nv.allFinite() || nv.norm() < 1e-12) nv = Vec3::UnitY();
            nv.normalize();
            for (int c = 0; c < 3; ++c) out.normals.push_back(float(nv[c]));
          }
          if (!uv.empty()) out.uvs.insert(out.uvs.end(), {uv[2 * v], uv[2 * v + 1]});
          else out.uvs.insert(out.uvs.end(), {0.0f, 0.0f});
          for (int k = 0; k < 4; ++k) {
            out.joints.push_back(joints[k]);
            out.weights.push_back(weights[k]);
          }
        }
      }
      std::vector<std::uint32_t> idx;
      if (prim.indices >= 0) idx = read_uints(model, prim.indices, 1, source, pwhat + " indices");
      else
        for (std::uint32_t i = 0; i < count; ++i) idx.push_back(i);
      if (idx.size() % 3) fail(source, pwhat + ": its triangle index count is not a multiple of 3");
      total_indices += idx.size();
      if (total_indices > kMaxIndices) fail(source, "the rig's meshes have absurdly many triangles");
      for (std::uint32_t i : idx) {
        if (i >= count) fail(source, pwhat + ": index " + std::to_string(i) + " is past its " + std::to_string(count) + " vertices");
        out.triangles.push_back(first + i);
      }
      out.triangle_parts.insert(out.triangle_parts.end(), idx.size() / 3, int(pi));
    }
    if (out.vertices() == 0) continue;
    if (!normals) out.normals.clear();
    if (!uvs) out.uvs.clear();
    rig.meshes.push_back(std::move(out));
  }
  try {
    rig.validate();
  } catch (const Error& e) {
    fail(source, e.what());
  }
  return rig;
}

void add_rig(Writer& w, const Rig& rig) {
  rig.validate();
  tinygltf::Model& model = w.model();
  const int J = rig.joint_count(), first_node = int(model.nodes.size());
  std::vector<float> ibm(std::size_t(16 * J));
  for (int j = 0; j < J; ++j) {
    tinygltf::Node node;
    node.name = rig.joint_names[j];
    const int p = rig.parents[j];
    const Quat q = p < 0 ? rig.rest_rotations[j] : rig.rest_rotations[p].conjugate() * rig.rest_rotations[j];
    const Vec3 t = p < 0 ? rig.rest_positions[j]
                         : Vec3(rig.rest_rotations[p].conjugate() * (rig.rest_positions[j] - rig.rest_positions[p]));
    node.rotation = {q.x(), q.y(), q.z(), q.w()};
    node.translation = {t.x(), t.y(), t.z()};
    model.nodes.push_back(node);
    if (p >= 0) model.nodes[std::size_t(first_node + p)].children.push_back(first_node + j);
    Eigen::Affine3d rest = Eigen::Translation3d(rig.rest_positions[j]) * rig.rest_rotations[j];
    const Mat4 inv = rest.inverse().matrix();
    for (int i = 0; i < 16; ++i) ibm[std::size_t(16 * j + i)] = float(inv(i % 4, i / 4));
  }
  tinygltf::Skin skin;
  skin.name = "rig";
  for (int j = 0; j < J; ++j) skin.joints.push_back(first_node + j);
  skin.inverseBindMatrices = w.add_floats(ibm.data(), std::size_t(J), 16);
  model.skins.push_back(skin);
  const int skin_index = int(model.skins.size() - 1);

  if (model.scenes.empty()) model.scenes.emplace_back();
  model.defaultScene = 0;
  for (int j = 0; j < J; ++j)
    if (rig.parents[j] < 0) model.scenes[0].nodes.push_back(first_node + j);

  for (const RigMesh& m : rig.meshes) {
    if (m.triangles.empty()) continue;  // glTF has no mesh without primitives
    const std::size_t n = m.vertices();
    std::vector<std::uint16_t> joints(m.joints.begin(), m.joints.end());
    if (J > 65535) throw Error("rig has too many joints for 16-bit joint indices");
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.attributes["POSITION"] = w.add_floats(m.positions.data(), n, 3);
    if (!m.normals.empty()) prim.attributes["NORMAL"] = w.add_floats(m.normals.data(), n, 3);
    if (!m.uvs.empty()) prim.attributes["TEXCOORD_0"] = w.add_floats(m.uvs.data(), n, 2);
    prim.attributes["JOINTS_0"] = w.add_ushorts(joints.data(), n, 4);
    prim.attributes["WEIGHTS_0"] = w.add_floats(m.weights.data(), n, 4);
    tinygltf::Mesh mesh;
    mesh.name = m.name;
    std::map<int, std::vector<std::uint32_t>> parts;
    for (std::size_t t = 0; t < m.triangle_parts.size(); ++t)
      parts[m.triangle_parts[t]].insert(parts[m.triangle_parts[t]].end(), m.triangles.begin() + long(3 * t),
                                        m.triangles.begin() + long(3 * t + 3));
    for (const auto& [part, idx] : parts) {
      prim.indices = w.add_uints(idx.data(), idx.size(), 1);
      mesh.primitives.push_back(prim);
    }
    model.meshes.push_back(mesh);
    tinygltf::Node node;
    node.name = m.name;
    node.mesh = int(model.meshes.size() - 1);
    node.skin = skin_index;
    model.nodes.push_back(node);
    model.scenes[0].nodes.push_back(int(model.nodes.size() - 1));
  }
}

}  // namespace drape::glb
