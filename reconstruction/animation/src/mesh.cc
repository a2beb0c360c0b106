// Mesh reading (OBJ: tinyobjloader, PLY: Assimp), OBJ writing, normals and tangent frames.

#include "mirrorcap/animation/mesh.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>

#include <Eigen/Geometry>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <tiny_obj_loader.h>

#include "mirrorcap/common/atomic_file.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap {

namespace fs = std::filesystem;
using Eigen::Vector2d;
using Eigen::Vector3d;
using Eigen::Vector4d;

namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Adds (file vertex, uv index) corners, splitting file vertices at UV seams.
class CornerTable {
 public:
  CornerTable(Mesh* mesh, const std::vector<Vector2d>& file_uvs) : m_(mesh), file_uvs_(file_uvs) {
    first_uv_.assign(m_->source_vertex_count, -2);
  }
  int Add(int v, int uv) {
    if (first_uv_[v] == -2 || first_uv_[v] == uv) {
      first_uv_[v] = uv;
      return v;
    }
    const auto key = std::make_pair(v, uv);
    const auto it = copies_.find(key);
    if (it != copies_.end()) return it->second;
    const int j = m_->vertex_count();
    m_->positions.push_back(m_->positions[v]);
    m_->source_index.push_back(v);
    copies_[key] = j;
    copy_uv_.push_back({j, uv});
    return j;
  }
  void Finish(bool with_uvs) {
    if (!with_uvs) return;
    m_->uvs.assign(m_->positions.size(), Vector2d::Zero());
    for (int v = 0; v < m_->source_vertex_count; ++v)
      if (first_uv_[v] >= 0) m_->uvs[v] = file_uvs_[first_uv_[v]];
    for (const auto& [j, uv] : copy_uv_) m_->uvs[j] = file_uvs_[uv];
  }

 private:
  Mesh* m_;
  const std::vector<Vector2d>& file_uvs_;
  std::vector<int> first_uv_;
  std::map<std::pair<int, int>, int> copies_;
  std::vector<std::pair<int, int>> copy_uv_;
};

Mesh LoadObj(const fs::path& path, bool require_uvs) {
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(path.string(), config)) {
    std::string why = reader.Error();
    while (!why.empty() && (why.back() == '\n' || why.back() == '\r')) why.pop_back();
    throw InputError(path.string() + ": cannot read the OBJ" + (why.empty() ? "" : ": " + why));
  }
  const tinyobj::attrib_t& a = reader.GetAttrib();
  Mesh mesh;
  mesh.source_vertex_count = static_cast<int>(a.vertices.size() / 3);
  for (int v = 0; v < mesh.source_vertex_count; ++v) {
    mesh.positions.emplace_back(a.vertices[3 * v], a.vertices[3 * v + 1], a.vertices[3 * v + 2]);
    mesh.source_index.push_back(v);
  }
  std::vector<Vector2d> file_uvs;
  for (size_t t = 0; t + 1 < a.texcoords.size(); t += 2)
    file_uvs.emplace_back(a.texcoords[t], a.texcoords[t + 1]);
  bool all_uv = true, any_corner = false;
  CornerTable table(&mesh, file_uvs);
  for (const tinyobj::shape_t& shape : reader.GetShapes()) {
    size_t offset = 0;
    for (const auto nfv : shape.mesh.num_face_vertices) {
      if (nfv != 3) throw InputError(path.string() + ": a face could not be triangulated");
      std::array<int, 3> tri;
      for (int c = 0; c < 3; ++c) {
        const tinyobj::index_t idx = shape.mesh.indices[offset + c];
        if (idx.vertex_index < 0 || idx.vertex_index >= mesh.source_vertex_count)
          throw InputError(path.string() + ": a face names vertex " +
                           std::to_string(idx.vertex_index + 1) + ", the file has " +
                           std::to_string(mesh.source_vertex_count));
        any_corner = true;
        const bool has_uv = idx.texcoord_index >= 0 &&
                            idx.texcoord_index < static_cast<int>(file_uvs.size());
        all_uv = all_uv && has_uv;
        tri[c] = table.Add(idx.vertex_index, has_uv ? idx.texcoord_index : -1);
      }
      mesh.triangles.push_back(tri);
      offset += nfv;
    }
  }
  if (!any_corner) throw InputError(path.string() + ": the mesh has no faces");
  const bool with_uvs = all_uv && !file_uvs.empty();
  if (require_uvs && !with_uvs)
    throw InputError(path.string() + ": the mesh has no texture coordinates on " +
                     (file_uvs.empty() ? "any face" : "every face") + " (UVs are required)");
  table.Finish(with_uvs);
  return mesh;
}

Mesh LoadPly(const fs::path& path, bool require_uvs) {
  Assimp::Importer importer;
  // No vertex joining: Assimp's PLY reader keeps the file's vertex order.
  const aiScene* scene = importer.ReadFile(path.string(), aiProcess_Triangulate);
  if (!scene || !scene->mRootNode)
    throw InputError(path.string() + ": cannot read the PLY: " + importer.GetErrorString());
  Mesh mesh;
  bool all_uv = true;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* am = scene->mMeshes[m];
    const int base = mesh.vertex_count();
    all_uv = all_uv && am->HasTextureCoords(0);
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      mesh.positions.emplace_back(am->mVertices[v].x, am->mVertices[v].y, am->mVertices[v].z);
      mesh.source_index.push_back(base + static_cast<int>(v));
      if (am->HasTextureCoords(0))
        mesh.uvs.emplace_back(am->mTextureCoords[0][v].x, am->mTextureCoords[0][v].y);
      else
        mesh.uvs.emplace_back(0, 0);
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines
      mesh.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                                base + static_cast<int>(face.mIndices[1]),
                                base + static_cast<int>(face.mIndices[2])});
    }
  }
  mesh.source_vertex_count = mesh.vertex_count();
  if (mesh.triangles.empty()) throw InputError(path.string() + ": the mesh has no faces");
  if (!all_uv) {
    if (require_uvs)
      throw InputError(path.string() + ": the mesh has no texture coordinates (UVs are required)");
    mesh.uvs.clear();
  }
  return mesh;
}

}  // namespace

Mesh LoadMesh(const fs::path& path, bool require_uvs) {
  if (!fs::is_regular_file(path)) throw InputError(path.string() + ": no such mesh file");
  const std::string ext = Lower(path.extension().string());
  if (ext == ".obj") return LoadObj(path, require_uvs);
  if (ext == ".ply") return LoadPly(path, require_uvs);
  throw InputError(path.string() + ": unknown mesh format (expected .obj or .ply)");
}

void SaveMeshObj(const fs::path& path, const Mesh& mesh, const std::string& comment) {
  std::string out;
  out.reserve(static_cast<size_t>(mesh.vertex_count()) * 80);
  char line[160];
  if (!comment.empty()) {
    std::istringstream in(comment);
    for (std::string l; std::getline(in, l);) out += "# " + l + "\n";
  }
  for (int v = 0; v < mesh.source_vertex_count; ++v) {
    const Vector3d& p = mesh.positions[v];
    std::snprintf(line, sizeof line, "v %.6f %.6f %.6f\n", p.x(), p.y(), p.z());
    out += line;
  }
  for (const Vector2d& uv : mesh.uvs) {
    std::snprintf(line, sizeof line, "vt %.7f %.7f\n", uv.x(), uv.y());
    out += line;
  }
  for (const auto& t : mesh.triangles) {
    if (mesh.has_uvs())
      std::snprintf(line, sizeof line, "f %d/%d %d/%d %d/%d\n", mesh.source_index[t[0]] + 1, t[0] + 1,
                    mesh.source_index[t[1]] + 1, t[1] + 1, mesh.source_index[t[2]] + 1, t[2] + 1);
    else
      std::snprintf(line, sizeof line, "f %d %d %d\n", mesh.source_index[t[0]] + 1,
                    mesh.source_index[t[1]] + 1, mesh.source_index[t[2]] + 1);
    out += line;
  }
  WriteFileAtomic(path, out);
}

std::vector<Vector3d> VertexNormals(const Mesh& mesh, const std::vector<Vector3d>& positions) {
  std::vector<Vector3d> acc(mesh.source_vertex_count, Vector3d::Zero());
  for (const auto& t : mesh.triangles) {
    const Vector3d n = (positions[t[1]] - positions[t[0]]).cross(positions[t[2]] - positions[t[0]]);
    for (int c = 0; c < 3; ++c) acc[mesh.source_index[t[c]]] += n;
  }
  std::vector<Vector3d> normals(positions.size());
  for (size_t v = 0; v < positions.size(); ++v) {
    const Vector3d& a = acc[mesh.source_index[v]];
    const double len = a.norm();
    normals[v] = len > 0 ? Vector3d(a / len) : Vector3d(0, 0, 1);
  }
  return normals;
}

std::vector<Vector4d> VertexTangents(const Mesh& mesh, const std::vector<Vector3d>& positions,
                                     const std::vector<Vector3d>& normals) {
  const size_t n = positions.size();
  std::vector<Vector3d> tu(n, Vector3d::Zero()), tv(n, Vector3d::Zero());
  if (mesh.has_uvs()) {
    for (const auto& t : mesh.triangles) {
      const Vector3d e1 = positions[t[1]] - positions[t[0]], e2 = positions[t[2]] - positions[t[0]];
      const Vector2d d1 = mesh.uvs[t[1]] - mesh.uvs[t[0]], d2 = mesh.uvs[t[2]] - mesh.uvs[t[0]];
      const double det = d1.x() * d2.y() - d2.x() * d1.y();
      if (std::abs(det) < 1e-300) continue;
      // dP/du and dP/dv of the triangle; each triangle adds their directions weighted by its
      // area.
      const double area = e1.cross(e2).norm();
      const Vector3d dpdu = (e1 * d2.y() - e2 * d1.y()) / det;
      const Vector3d dpdv = (e2 * d1.x() - e1 * d2.x()) / det;
      for (int c = 0; c < 3; ++c) {
        if (dpdu.norm() > 0) tu[t[c]] += area * dpdu.normalized();
        if (dpdv.norm() > 0) tv[t[c]] += area * dpdv.normalized();
      }
    }
  }
  std::vector<Vector4d> out(n);
  for (size_t v = 0; v < n; ++v) {
    const Vector3d& N = normals[v];
    Vector3d T = tu[v] - N * N.dot(tu[v]);
    if (T.norm() < 1e-12) {  // no UV derivative: any unit vector perpendicular to N
      T = std::abs(N.x()) < 0.9 ? Vector3d::UnitX() : Vector3d::UnitY();
      T = T - N * N.dot(T);
    }
    T.normalize();
    const double w = N.cross(T).dot(tv[v]) < 0 ? -1.0 : 1.0;
    out[v] = Vector4d(T.x(), T.y(), T.z(), w);
  }
  return out;
}

}  // namespace mirrorcap
