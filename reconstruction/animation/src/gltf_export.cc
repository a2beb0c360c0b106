// WriteFaceGlb: the animated face as binary glTF 2.0 (tinygltf).

#include <algorithm>
#include <cstring>
#include <limits>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <tiny_gltf.h>

#include "mirrorcap/animation/render.h"
#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace {

struct Builder {
  tinygltf::Model model;
  std::vector<unsigned char>& bin() { return model.buffers[0].data; }

  int View(const void* data, size_t bytes, int target) {
    auto& b = bin();
    while (b.size() % 4) b.push_back(0);
    tinygltf::BufferView v;
    v.buffer = 0;
    v.byteOffset = b.size();
    v.byteLength = bytes;
    if (target) v.target = target;
    const auto* p = static_cast<const unsigned char*>(data);
    b.insert(b.end(), p, p + bytes);
    model.bufferViews.push_back(v);
    return static_cast<int>(model.bufferViews.size() - 1);
  }

  // A float accessor of `count` elements of `dim` components; with_bounds adds min/max.
  int Floats(const std::vector<float>& values, int dim, int type, bool with_bounds, int target) {
    tinygltf::Accessor a;
    a.bufferView = View(values.data(), values.size() * sizeof(float), target);
    a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
    a.count = values.size() / dim;
    a.type = type;
    if (with_bounds) {
      a.minValues.assign(dim, std::numeric_limits<double>::infinity());
      a.maxValues.assign(dim, -std::numeric_limits<double>::infinity());
      for (size_t i = 0; i < values.size(); ++i) {
        a.minValues[i % dim] = std::min<double>(a.minValues[i % dim], values[i]);
        a.maxValues[i % dim] = std::max<double>(a.maxValues[i % dim], values[i]);
      }
    }
    model.accessors.push_back(a);
    return static_cast<int>(model.accessors.size() - 1);
  }
};

template <typename V>
std::vector<float> Flatten(const std::vector<V>& values) {
  std::vector<float> out;
  out.reserve(values.size() * V::RowsAtCompileTime);
  for (const V& v : values)
    for (int d = 0; d < V::RowsAtCompileTime; ++d) out.push_back(static_cast<float>(v[d]));
  return out;
}

}  // namespace

void WriteFaceGlb(const std::filesystem::path& path, const GlbContent& c) {
  const std::string ctx = path.string();
  Require(c.mesh && c.mesh->has_uvs(), ctx, "the mesh has no texture coordinates");
  const Mesh& mesh = *c.mesh;
  const size_t nv = mesh.positions.size();
  Require(c.neutral.size() == nv && c.normals.size() == nv && c.tangents.size() == nv, ctx,
          "vertex data does not match the mesh");
  Require(c.targets.size() == c.target_names.size(), ctx, "one name per morph target");
  Require(c.times_s.size() == c.weights.size(), ctx, "one weight vector per key time");

  Builder b;
  b.model.asset.version = "2.0";
  b.model.asset.generator = c.generator;
  b.model.buffers.emplace_back();

  tinygltf::Primitive prim;
  prim.mode = TINYGLTF_MODE_TRIANGLES;
  prim.attributes["POSITION"] = b.Floats(Flatten(c.neutral), 3, TINYGLTF_TYPE_VEC3, true, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["NORMAL"] = b.Floats(Flatten(c.normals), 3, TINYGLTF_TYPE_VEC3, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  prim.attributes["TANGENT"] = b.Floats(Flatten(c.tangents), 4, TINYGLTF_TYPE_VEC4, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  std::vector<float> uv;
  uv.reserve(2 * nv);
  for (const auto& t : mesh.uvs) {
    uv.push_back(static_cast<float>(t.x()));
    uv.push_back(static_cast<float>(1.0 - t.y()));  // glTF's v runs down the image
  }
  prim.attributes["TEXCOORD_0"] = b.Floats(uv, 2, TINYGLTF_TYPE_VEC2, false, TINYGLTF_TARGET_ARRAY_BUFFER);
  {
    std::vector<unsigned> idx;
    for (const auto& t : mesh.triangles)
      for (int k = 0; k < 3; ++k) idx.push_back(static_cast<unsigned>(t[k]));
    tinygltf::Accessor a;
    a.bufferView = b.View(idx.data(), idx.size() * sizeof(unsigned), TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
    a.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
    a.count = idx.size();
    a.type = TINYGLTF_TYPE_SCALAR;
    b.model.accessors.push_back(a);
    prim.indices = static_cast<int>(b.model.accessors.size() - 1);
  }
  for (const auto& target : c.targets) {
    Require(target.size() == nv, ctx, "a morph target does not match the mesh");
    std::vector<Eigen::Vector3d> delta(nv);
    for (size_t v = 0; v < nv; ++v) delta[v] = target[v] - c.neutral[v];
    std::map<std::string, int> t;
    t["POSITION"] = b.Floats(Flatten(delta), 3, TINYGLTF_TYPE_VEC3, true, TINYGLTF_TARGET_ARRAY_BUFFER);
    prim.targets.push_back(t);
  }

  // Normal maps: PNG images in the buffer, one texture each.
  tinygltf::Value::Array map_list;
  if (!c.normal_maps.empty()) {
    tinygltf::Sampler s;
    s.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    s.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    s.wrapS = s.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    b.model.samplers.push_back(s);
  }
  for (size_t i = 0; i < c.normal_maps.size(); ++i) {
    std::vector<unsigned char> png;
    Require(cv::imencode(".png", c.normal_maps[i], png), ctx, "cannot encode a normal map");
    tinygltf::Image img;
    img.mimeType = "image/png";
    img.bufferView = b.View(png.data(), png.size(), 0);
    const int frame = i < c.normal_map_frames.size() ? c.normal_map_frames[i] : static_cast<int>(i);
    char name[32];
    std::snprintf(name, sizeof name, "normal_%05d", frame);
    img.name = name;
    b.model.images.push_back(img);
    tinygltf::Texture tex;
    tex.source = static_cast<int>(b.model.images.size() - 1);
    tex.sampler = 0;
    tex.name = name;
    b.model.textures.push_back(tex);
    tinygltf::Value::Object entry;
    entry["frame"] = tinygltf::Value(frame);
    entry["texture"] = tinygltf::Value(static_cast<int>(b.model.textures.size() - 1));
    map_list.push_back(tinygltf::Value(entry));
  }
  tinygltf::Material mat;
  mat.name = "skin";
  mat.pbrMetallicRoughness.baseColorFactor = {0.80, 0.66, 0.58, 1.0};
  mat.pbrMetallicRoughness.metallicFactor = 0.0;
  mat.pbrMetallicRoughness.roughnessFactor = 0.7;
  mat.doubleSided = true;
  if (c.material_normal_map >= 0 && c.material_normal_map < static_cast<int>(c.normal_maps.size()))
    mat.normalTexture.index = c.material_normal_map;
  if (!map_list.empty()) {
    tinygltf::Value::Object extras;
    extras["mirrorcap_normal_maps"] = tinygltf::Value(map_list);
    mat.extras = tinygltf::Value(extras);
  }
  b.model.materials.push_back(mat);
  prim.material = 0;

  tinygltf::Mesh gm;
  gm.name = "face";
  gm.primitives.push_back(prim);
  gm.weights.assign(c.targets.size(), 0.0);
  tinygltf::Value::Array names;
  for (const auto& n : c.target_names) names.push_back(tinygltf::Value(n));
  if (!names.empty()) {
    tinygltf::Value::Object extras;
    extras["targetNames"] = tinygltf::Value(names);
    gm.extras = tinygltf::Value(extras);
  }
  b.model.meshes.push_back(gm);
  tinygltf::Node node;
  node.name = "face";
  node.mesh = 0;
  b.model.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.name = "MirrorCap take";
  scene.nodes.push_back(0);
  b.model.scenes.push_back(scene);
  b.model.defaultScene = 0;

  if (!c.targets.empty() && c.times_s.size() >= 1) {
    std::vector<float> t(c.times_s.begin(), c.times_s.end()), w;
    for (const auto& key : c.weights) {
      Require(key.size() == c.targets.size(), ctx, "a weight key does not match the morph targets");
      w.insert(w.end(), key.begin(), key.end());
    }
    tinygltf::AnimationSampler s;
    s.input = b.Floats(t, 1, TINYGLTF_TYPE_SCALAR, true, 0);
    s.output = b.Floats(w, 1, TINYGLTF_TYPE_SCALAR, false, 0);
    s.interpolation = "LINEAR";
    tinygltf::Animation anim;
    anim.name = "take";
    anim.samplers.push_back(s);
    tinygltf::AnimationChannel ch;
    ch.sampler = 0;
    ch.target_node = 0;
    ch.target_path = "weights";
    anim.channels.push_back(ch);
    b.model.animations.push_back(anim);
  }
  while (b.bin().size() % 4) b.bin().push_back(0);

  tinygltf::TinyGLTF writer;
  std::ostringstream os;
  Require(writer.WriteGltfSceneToStream(&b.model, os, false, true), ctx, "tinygltf could not write the file");
  WriteFileAtomic(path, os.str());
}

}  // namespace mirrorcap
